"""Planners' schedules into the model as IFC 4D data, through ifc4d: MS Project XML, P6 XML, P6 XER, Powerproject.

The format is told by the file's content, not its name: an SQLite database is a Powerproject file, a text
starting with ``ERMHDR`` a P6 XER export, an XML document whose root is ``Project`` an MS Project XML
(MSPDI) file and one whose root is ``APIBusinessObjects`` a P6 XML export. ifc4d converts each into an
IfcWorkSchedule of the model (tasks, nesting, IfcTaskTime, IfcRelSequence with lags, calendars); what it
lacks for MS Project and XER is in :mod:`~workface.ifc_tools.msproject` and :mod:`~workface.ifc_tools.p6_xer`.
A link CSV (GlobalId and task id or name) then makes elements the outputs of their tasks, so that every
later step reads IFC 4D only.

ifc4d's converters print their progress on standard output and raise whatever the parser meets; both
are contained here: the printing is dropped, and a file they cannot read is a WorkfaceError.
"""

import contextlib
import io
import os
import sqlite3
import xml.etree.ElementTree as ElementTree
from collections.abc import Collection
from dataclasses import dataclass, replace
from pathlib import Path

import ifcopenshell

from workface.errors import WorkfaceError, first_line
from workface.ifc_tools.msproject import TaskMapping, import_msproject, read_task_mapping
from workface.ifc_tools.schedule_graph import read_ifc_schedule
from workface.ifc_tools.task_graph import Link, TaskSchedule

#: Format key -> what planners call it.
FORMATS = {"msp": "MS Project XML", "p6xml": "Primavera P6 XML", "xer": "Primavera P6 XER",
           "powerproject": "Asta Powerproject"}
_SQLITE_MAGIC = b"SQLite format 3\x00"
_XER_MAGIC = b"ERMHDR"
_XML_ROOTS = {"Project": "msp", "APIBusinessObjects": "p6xml"}
#: Tables of a Powerproject database that ifc4d's PP2Ifc reads.
_POWERPROJECT_TABLES = {"PROJECT_SUMMARY", "BAR", "TASK", "EXPANDED_TASK", "MILESTONE", "LINK", "CALENDAR",
                        "WORK_PATTERN", "EXCEPTIONN"}


@dataclass
class ImportedSchedule:
    """A schedule imported into ``model``: its IfcWorkSchedule and its tasks by the schedule's own ids.

    ``tasks`` maps the id planners use to link elements (MS Project task UID, P6 activity id) to the
    IfcTask; summary tasks of P6 (WBS nodes) have no such id and are reached by name only.
    """

    model: ifcopenshell.file
    work_schedule: ifcopenshell.entity_instance
    tasks: dict[str, ifcopenshell.entity_instance]
    source_format: str
    replaced: int = 0


def schedule_format(path: str | os.PathLike, formats: Collection[str] = tuple(FORMATS)) -> str:
    """The format key of the schedule at ``path`` (one of ``formats``, keys of :data:`FORMATS`), read from its content.

    Raises
    ------
    WorkfaceError
        If the file is missing or unreadable, or is none of ``formats``.
    """
    path = Path(path)
    names = " or ".join(FORMATS[key] for key in formats)
    expected = f"{'an' if names[0] in 'AM' else 'a'} {names}"
    head = _head(path)
    if head.startswith(_SQLITE_MAGIC):
        found = "powerproject"
    elif head.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(_XER_MAGIC):
        found = "xer"
    else:
        root = _xml_root_name(path, expected)
        if root not in _XML_ROOTS:
            raise WorkfaceError(f"{path}: not {expected} schedule (its XML root is {root!r})")
        found = _XML_ROOTS[root]
    if found not in formats:
        raise WorkfaceError(f"{path}: not {expected} schedule (it is {FORMATS[found]})")
    return found


def import_schedule(path: str | os.PathLike, model: ifcopenshell.file | None = None,
                    formats: Collection[str] = tuple(FORMATS)) -> ImportedSchedule:
    """Import the schedule at ``path`` into ``model`` (a new IFC4 file when None) as an IfcWorkSchedule.

    A work schedule of the model with the same name (an earlier import of the same programme) is replaced.

    Raises
    ------
    WorkfaceError
        If the file is not one of ``formats``, cannot be read, or has a mistake the format's reader names;
        or if ``model`` is IFC2X3, whose 4D entities ifc4d does not write.
    """
    path = Path(path)
    source_format = schedule_format(path, formats)
    if model is None:
        model = _new_model()
    elif model.schema == "IFC2X3":
        raise WorkfaceError("importing a schedule needs an IFC4 or IFC4X3 model; this one is IFC2X3 (upgrade it first)")
    earlier = set(model.by_type("IfcWorkSchedule"))
    with _converter_errors(path, FORMATS[source_format]):
        tasks = _IMPORTERS[source_format](path, model)
    work_schedule = next(schedule for schedule in model.by_type("IfcWorkSchedule") if schedule not in earlier)
    return ImportedSchedule(model, work_schedule, tasks, source_format,
                            replaced=_remove_namesakes(model, work_schedule, earlier))


def read_schedule(path: str | os.PathLike, formats: Collection[str] = tuple(FORMATS)) -> TaskSchedule:
    """The tasks and links of the schedule at ``path``, imported into an IFC file of their own and read as IFC 4D.

    Tasks are known by the schedule's own ids (:attr:`ImportedSchedule.tasks`) as key and identification.
    """
    return source_task_schedule(import_schedule(path, None, formats))


def source_task_schedule(imported: ImportedSchedule) -> TaskSchedule:
    """The imported schedule read back from IFC, with the schedule's own task ids in place of GlobalIds."""
    schedule = read_ifc_schedule(imported.model, imported.work_schedule.GlobalId)
    key_of = {task.GlobalId: key for key, task in imported.tasks.items()}

    def key(global_id: str | None) -> str | None:
        return key_of.get(global_id, global_id) if global_id is not None else None

    tasks = [replace(task, key=key(task.key), parent=key(task.parent),
                     identification=key_of.get(task.key, task.identification))
             for task in schedule.tasks]
    links = [Link(key(link.predecessor), key(link.successor), link.sequence_type, link.lag) for link in schedule.links]
    return TaskSchedule(tasks, links)


def link_elements(imported: ImportedSchedule, link_path: str | os.PathLike) -> TaskMapping:
    """Make the elements of the link CSV the outputs (IfcRelAssignsToProduct) of their tasks.

    The CSV is read as for ``plan derive --msp-map``: a GlobalId column and a task id or task name column;
    every GlobalId must be an element of the model. Returns the mapping, for its report lines.
    """
    import ifcopenshell.api.sequence

    from workface.ifc_tools.elements import physical_elements

    model = imported.model
    element_ids = {element.GlobalId for element in physical_elements(model)}
    mapping = read_task_mapping(link_path, source_task_schedule(imported), element_ids)
    for key, global_ids in mapping.products.items():
        task = imported.tasks.get(key) or model.by_guid(key)
        outputs = {rel.RelatingProduct.GlobalId for rel in task.HasAssignments or []
                   if rel.is_a("IfcRelAssignsToProduct")}
        for global_id in global_ids:
            if global_id not in outputs:
                ifcopenshell.api.sequence.assign_product(model, relating_product=model.by_guid(global_id),
                                                         related_object=task)
    return mapping


def _head(path: Path) -> bytes:
    if not path.is_file():
        raise WorkfaceError(f"{path}: no such file")
    try:
        with open(path, "rb") as stream:
            return stream.read(64)
    except OSError as error:
        raise WorkfaceError(f"{path}: cannot read: {error.strerror or error}") from error


def _xml_root_name(path: Path, expected: str) -> str:
    """The local name of the document's root element."""
    try:
        for _, element in ElementTree.iterparse(path, events=("start",)):
            return element.tag.rpartition("}")[2]
    except ElementTree.ParseError as error:
        raise WorkfaceError(f"{path}: not {expected} schedule: not XML ({error})") from error
    except OSError as error:
        raise WorkfaceError(f"{path}: cannot read: {error.strerror or error}") from error
    raise WorkfaceError(f"{path}: an empty XML document")


def _new_model() -> ifcopenshell.file:
    import ifcopenshell.api.project
    import ifcopenshell.api.root

    model = ifcopenshell.api.project.create_file(version="IFC4")
    ifcopenshell.api.root.create_entity(model, ifc_class="IfcProject", name="Schedule")
    return model


@contextlib.contextmanager
def _converter_errors(path: Path, format_name: str):
    """Drop what ifc4d prints, and turn what it raises on a file it cannot read into one WorkfaceError."""
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            yield
    except WorkfaceError:
        raise
    except Exception as error:  # ifc4d's parsers raise whatever a malformed file makes them meet
        detail = first_line(error)
        raise WorkfaceError(f"{path}: ifc4d cannot read this {format_name} file: {detail}") from error


def _import_msp(path: Path, model: ifcopenshell.file) -> dict[str, ifcopenshell.entity_instance]:
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as error:
        raise WorkfaceError(f"{path}: not an MS Project XML file ({error})") from error
    return import_msproject(root, path, model)


def _import_p6xml(path: Path, model: ifcopenshell.file) -> dict[str, ifcopenshell.entity_instance]:
    from ifc4d.p62ifc import P62Ifc

    converter = P62Ifc()
    converter.xml = str(path)
    converter.file = model
    converter.execute()
    return _activities_by_id(converter.activities)


def _import_xer(path: Path, model: ifcopenshell.file) -> dict[str, ifcopenshell.entity_instance]:
    from ifc4d.common import ScheduleIfcGenerator

    from workface.ifc_tools.p6_xer import xer_programme

    programme = xer_programme(path)
    ScheduleIfcGenerator(model, None, programme).create_ifc()
    return _activities_by_id(programme["activities"])


def _import_powerproject(path: Path, model: ifcopenshell.file) -> dict[str, ifcopenshell.entity_instance]:
    # pp2ifc prints at import time, so it is imported inside the converter's quiet block.
    from ifc4d.pp2ifc import PP2Ifc

    _check_powerproject_tables(path)
    converter = PP2Ifc()
    converter.pp = str(path)
    converter.file = model
    converter.execute()
    return {str(key): activity["ifc"] for key, activity in converter.activities.items()}


def _check_powerproject_tables(path: Path) -> None:
    try:
        with contextlib.closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True)) as connection:
            tables = {row[0] for row in connection.execute("select name from sqlite_master where type = 'table'")}
    except sqlite3.Error as error:
        raise WorkfaceError(f"{path}: not a readable Powerproject database ({error})") from error
    missing = sorted(_POWERPROJECT_TABLES - tables)
    if missing:
        raise WorkfaceError(f"{path}: an SQLite database but not a Powerproject file (no tables {', '.join(missing)})")


def _activities_by_id(activities: dict) -> dict[str, ifcopenshell.entity_instance]:
    """Activity id (what P6 shows as Activity ID) -> IfcTask."""
    return {str(activity["Identification"]): activity["ifc"] for activity in activities.values()}


def _remove_namesakes(model: ifcopenshell.file, work_schedule: ifcopenshell.entity_instance,
                      earlier: set[ifcopenshell.entity_instance]) -> int:
    import ifcopenshell.api.sequence

    namesakes = [schedule for schedule in earlier if schedule.Name == work_schedule.Name]
    for schedule in namesakes:
        ifcopenshell.api.sequence.remove_work_schedule(model, work_schedule=schedule)
    return len(namesakes)


_IMPORTERS = {"msp": _import_msp, "p6xml": _import_p6xml, "xer": _import_xer, "powerproject": _import_powerproject}
