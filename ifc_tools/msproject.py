"""MS Project XML (MSPDI) schedules, and the CSV that joins their tasks to model elements.

Most contractors' schedules arrive as MS Project files, which know nothing of the model. The
tasks are read into the same :class:`~workface.ifc_tools.task_graph.TaskSchedule` as IFC 4D
data: OutlineLevel gives the nesting, PredecessorLink the links (types 0-3 with LinkLag), and
Start/Finish the dates. A mapping CSV then says which elements (GlobalId) each task builds,
by task UID or by task name.
"""

import csv
import datetime
import os
import xml.etree.ElementTree as ElementTree
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

from workface.errors import WorkfaceError
from workface.ifc_tools.task_graph import Link, Task, TaskSchedule

# MSPDI PredecessorLink/Type.
LINK_TYPES = {"0": "FINISH_FINISH", "1": "FINISH_START", "2": "START_FINISH", "3": "START_START"}
# LagFormat values whose LinkLag is a percentage of the predecessor's duration (elapsed or not).
_PERCENT_LAG_FORMATS = {"19", "20"}
# LinkLag counts tenths of a minute; with a percentage format it is the percentage itself (as MPXJ reads it).
_TENTHS_PER_MINUTE = 10.0

ID_COLUMNS = ("GlobalId", "ID", "GUID")
TASK_UID_COLUMNS = ("TaskID", "TaskUID", "UID")
TASK_NAME_COLUMNS = ("TaskName", "Task name", "Name")


def read_msproject(path: str | os.PathLike) -> TaskSchedule:
    """The tasks and links of an MS Project XML file.

    Task keys and identifications are the task UIDs. The project summary task (OutlineLevel 0)
    and null tasks are left out; links to tasks that are not in the file are dropped.

    Raises
    ------
    WorkfaceError
        If the file is missing, is not XML, or is not an MS Project XML schedule.
    """
    root = _parse(Path(path))
    namespace = root.tag[: root.tag.index("}") + 1] if root.tag.startswith("{") else ""
    records = root.findall(f"{namespace}Tasks/{namespace}Task")
    if root.tag != f"{namespace}Project" or not records:
        raise WorkfaceError(f"{path}: not an MS Project XML schedule (no Project/Tasks/Task records)")

    def text(record: ElementTree.Element, tag: str) -> str:
        return (record.findtext(f"{namespace}{tag}") or "").strip()

    tasks: list[Task] = []
    parents: list[tuple[int, str]] = []  # (outline level, UID) of the open summary chain
    pending_links: list[tuple[str, ElementTree.Element]] = []
    for record in records:
        uid = text(record, "UID")
        level = int(text(record, "OutlineLevel") or "1")
        if not uid or text(record, "IsNull") == "1" or level < 1:
            continue
        while parents and parents[-1][0] >= level:
            parents.pop()
        tasks.append(
            Task(
                key=uid,
                identification=uid,
                name=text(record, "Name"),
                start=_datetime(text(record, "Start")),
                finish=_datetime(text(record, "Finish")),
                parent=parents[-1][1] if parents else None,
            )
        )
        parents.append((level, uid))
        pending_links.extend((uid, link) for link in record.findall(f"{namespace}PredecessorLink"))

    keys = {task.key for task in tasks}
    links = [
        _link(text(link, "PredecessorUID"), successor, text(link, "Type"), text(link, "LinkLag"),
              text(link, "LagFormat"))
        for successor, link in pending_links
        if text(link, "PredecessorUID") in keys
    ]
    return TaskSchedule(tasks, links)


@dataclass
class TaskMapping:
    """Which elements each task builds, read from a mapping CSV.

    ``products`` maps task key -> GlobalIds (in CSV order). ``unknown_tasks`` lists the task
    references of the CSV that match no task; ``ambiguous_names`` the task names shared by
    several tasks (their elements go to all of them, so the first in the order builds them).
    """

    products: dict[str, list[str]]
    unknown_tasks: list[str] = field(default_factory=list)
    ambiguous_names: dict[str, list[str]] = field(default_factory=dict)

    def report_lines(self) -> list[str]:
        lines = []
        if self.unknown_tasks:
            lines.append(f"{len(self.unknown_tasks)} task references in the mapping match no task: "
                         + ", ".join(self.unknown_tasks[:10]))
        if self.ambiguous_names:
            lines.append(
                f"{len(self.ambiguous_names)} task names in the mapping belong to several tasks "
                "(elements go to the first in the order): "
                + ", ".join(repr(name) for name in list(self.ambiguous_names)[:10])
            )
        return lines


def read_task_mapping(path: str | os.PathLike, schedule: TaskSchedule) -> TaskMapping:
    """Read a CSV with a GlobalId column (``GlobalId``, ``ID`` or ``GUID``) and a task column.

    The task column is a task UID (``TaskID``, ``TaskUID`` or ``UID``) or, failing that, a task
    name (``TaskName``, ``Task name`` or ``Name``; matched ignoring case and surrounding spaces).
    One row maps one element to one task; an element may appear in several rows.

    Raises
    ------
    WorkfaceError
        If the file cannot be read, lacks the columns, or matches no task at all.
    """
    path = Path(path)
    rows, header = _read_rows(path)
    id_column = _column(header, ID_COLUMNS)
    uid_column = _column(header, TASK_UID_COLUMNS)
    name_column = None if uid_column else _column(header, TASK_NAME_COLUMNS)
    if id_column is None or (uid_column is None and name_column is None):
        raise WorkfaceError(
            f"{path}: the mapping needs a GlobalId column ({', '.join(ID_COLUMNS)}) and a task column "
            f"({', '.join(TASK_UID_COLUMNS + TASK_NAME_COLUMNS)}); it has {', '.join(header)}"
        )
    task_column = uid_column or name_column
    targets = _targets_by_uid(schedule) if uid_column else _targets_by_name(schedule)

    mapping = TaskMapping(products={})
    unknown: dict[str, None] = {}
    for row in rows:
        global_id = (row.get(id_column) or "").strip()
        reference = (row.get(task_column) or "").strip()
        if not global_id or not reference:
            continue
        keys = targets.get(reference if uid_column else reference.casefold())
        if not keys:
            unknown[reference] = None
            continue
        if len(keys) > 1:
            mapping.ambiguous_names.setdefault(reference, keys)
        for key in keys:
            products = mapping.products.setdefault(key, [])
            if global_id not in products:
                products.append(global_id)
    mapping.unknown_tasks = list(unknown)
    if not mapping.products:
        raise WorkfaceError(f"{path}: no row of the mapping matches a task of the schedule (by {task_column})")
    return mapping


def with_products(schedule: TaskSchedule, products: Mapping[str, list[str]]) -> TaskSchedule:
    """``schedule`` with each task's products set from ``products`` (task key -> GlobalIds)."""
    tasks = [replace(task, products=tuple(products.get(task.key, ()))) for task in schedule.tasks]
    return TaskSchedule(tasks, list(schedule.links))


def _parse(path: Path) -> ElementTree.Element:
    if not path.is_file():
        raise WorkfaceError(f"{path}: no such file")
    try:
        return ElementTree.parse(path).getroot()
    except ElementTree.ParseError as error:
        raise WorkfaceError(f"{path}: not an MS Project XML file ({error})") from error


def _link(predecessor: str, successor: str, link_type: str, lag: str, lag_format: str) -> Link:
    amount = float(lag or 0)
    if lag_format in _PERCENT_LAG_FORMATS:
        lag_value: datetime.timedelta | float = amount / 100.0
    else:
        lag_value = datetime.timedelta(minutes=amount / _TENTHS_PER_MINUTE)
    return Link(predecessor, successor, LINK_TYPES.get(link_type, "FINISH_START"), lag_value)


def _datetime(value: str) -> datetime.datetime | None:
    if not value:
        return None
    try:
        return datetime.datetime.fromisoformat(value).replace(tzinfo=None)
    except ValueError as error:
        raise WorkfaceError(f"MS Project date {value!r} is not an ISO date-time") from error


def _read_rows(path: Path) -> tuple[list[dict[str, str]], list[str]]:
    if not path.is_file():
        raise WorkfaceError(f"{path}: no such file")
    try:
        with open(path, newline="", encoding="utf-8-sig") as stream:
            sample = stream.read(4096)
            stream.seek(0)
            reader = csv.DictReader(stream, dialect=_dialect(sample))
            header = [name.strip() for name in reader.fieldnames or []]
            reader.fieldnames = header
            return list(reader), header
    except (UnicodeDecodeError, csv.Error) as error:
        raise WorkfaceError(f"{path}: not a readable CSV file ({error})") from error


def _dialect(sample: str) -> type[csv.Dialect] | csv.Dialect:
    """Comma, semicolon (spreadsheets in many locales) or tab separated."""
    try:
        return csv.Sniffer().sniff(sample.splitlines()[0] if sample else "", delimiters=",;\t")
    except csv.Error:
        return csv.excel


def _column(header: list[str], candidates: tuple[str, ...]) -> str | None:
    folded = {name.casefold(): name for name in header}
    for candidate in candidates:
        if candidate.casefold() in folded:
            return folded[candidate.casefold()]
    return None


def _targets_by_uid(schedule: TaskSchedule) -> dict[str, list[str]]:
    return {task.key: [task.key] for task in schedule.tasks}


def _targets_by_name(schedule: TaskSchedule) -> dict[str, list[str]]:
    targets: dict[str, list[str]] = {}
    for task in schedule.tasks:
        if task.name:
            targets.setdefault(task.name.strip().casefold(), []).append(task.key)
    return targets
