"""MS Project XML (MSPDI) schedules, and the CSV that joins their tasks to model elements.

Most contractors' schedules arrive as MS Project files, which know nothing of the model. The
tasks are read into the same :class:`~workface.ifc_tools.task_graph.TaskSchedule` as IFC 4D
data: OutlineLevel gives the nesting, PredecessorLink the links (types 0-3 with LinkLag), and
Start/Finish the dates. A mapping CSV then says which elements (GlobalId) each task builds,
by task UID or by task name.

Nothing in either file is dropped quietly: a repeated task UID, a link to a task the file does
not have or from a task to itself, an OutlineLevel or LinkLag that is no number, and a mapping
row naming an element the model does not have are errors that name the task or the line.
"""

import csv
import datetime
import math
import os
import xml.etree.ElementTree as ElementTree
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

from workface.errors import WorkfaceError
from workface.ifc_tools.task_graph import Link, Task, TaskSchedule, describe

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
    and null tasks are left out, with the links to them.

    Raises
    ------
    WorkfaceError
        If the file is missing or unreadable, is not XML, is not an MS Project XML schedule, repeats
        a task UID, has an OutlineLevel, date or LinkLag that cannot be read, or links a task to
        itself or to a UID that no task of the file has.
    """
    root = _parse(Path(path))
    namespace = root.tag[: root.tag.index("}") + 1] if root.tag.startswith("{") else ""
    records = root.findall(f"{namespace}Tasks/{namespace}Task")
    if root.tag != f"{namespace}Project" or not records:
        raise WorkfaceError(f"{path}: not an MS Project XML schedule (no Project/Tasks/Task records)")

    def text(record: ElementTree.Element, tag: str) -> str:
        return (record.findtext(f"{namespace}{tag}") or "").strip()

    tasks: list[Task] = []
    skipped: set[str] = set()
    seen: set[str] = set()
    parents: list[tuple[int, str]] = []  # (outline level, UID) of the open summary chain
    pending_links: list[tuple[Task, ElementTree.Element]] = []
    for record in records:
        uid = text(record, "UID")
        if uid and uid in seen:
            raise WorkfaceError(f"{path}: task UID {uid} appears twice (tasks {text(record, 'Name')!r} and "
                                f"{_name_of(tasks, uid)!r}); every task needs its own UID")
        seen.add(uid)
        where = f"{path}: task {uid}"
        level = _outline_level(text(record, "OutlineLevel"), where)
        if not uid or text(record, "IsNull") == "1" or level < 1:
            skipped.add(uid)
            continue
        while parents and parents[-1][0] >= level:
            parents.pop()
        task = Task(
            key=uid,
            identification=uid,
            name=text(record, "Name"),
            start=_datetime(text(record, "Start"), where),
            finish=_datetime(text(record, "Finish"), where),
            parent=parents[-1][1] if parents else None,
        )
        tasks.append(task)
        parents.append((level, uid))
        pending_links.extend((task, link) for link in record.findall(f"{namespace}PredecessorLink"))
    return TaskSchedule(tasks, _links(pending_links, seen, skipped, text, path))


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


def read_task_mapping(path: str | os.PathLike, schedule: TaskSchedule,
                      element_ids: Collection[str] | None = None) -> TaskMapping:
    """Read a CSV with a GlobalId column (``GlobalId``, ``ID`` or ``GUID``) and a task column.

    The task column is a task UID (``TaskID``, ``TaskUID`` or ``UID``) or, failing that, a task
    name (``TaskName``, ``Task name`` or ``Name``; matched ignoring case and surrounding spaces).
    One row maps one element to one task; an element may appear in several rows. Blank rows
    are skipped. With ``element_ids`` (the model's elements) every GlobalId must be one of them.

    Raises
    ------
    WorkfaceError
        If the file cannot be read, lacks the columns, has a row with a GlobalId but no task (or
        the reverse), names a GlobalId outside ``element_ids``, or matches no task at all; the
        message names the line.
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
    for line, row in rows:
        global_id = (row.get(id_column) or "").strip()
        reference = (row.get(task_column) or "").strip()
        if not global_id and not reference:
            continue
        if not global_id or not reference:
            missing = id_column if not global_id else task_column
            raise WorkfaceError(f"{path}:{line}: the row has no {missing}")
        if element_ids is not None and global_id not in element_ids:
            raise WorkfaceError(f"{path}:{line}: {global_id} is not an element of the model "
                                "(is the mapping for another model? keep only this model's rows)")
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
    except OSError as error:
        raise WorkfaceError(f"{path}: cannot read: {error.strerror or error}") from error


def _name_of(tasks: list[Task], uid: str) -> str:
    return next((task.name for task in tasks if task.key == uid), "")


def _outline_level(value: str, where: str) -> int:
    if not value:
        return 1
    if not value.isascii() or not value.isdigit():
        raise WorkfaceError(f"{where}: OutlineLevel {value!r} is not a whole number")
    return int(value)


def _links(pending: list[tuple[Task, ElementTree.Element]], uids: set[str], skipped: set[str], text,
           path: os.PathLike) -> list[Link]:
    """The PredecessorLinks of the tasks read, checked; those from skipped tasks (null tasks, the project summary)
    are left out."""
    links = []
    for successor, link in pending:
        where = f"{path}: task {describe(successor)}"
        predecessor = text(link, "PredecessorUID")
        _check_link_end(predecessor, successor.key, uids, where)
        if predecessor not in skipped:
            links.append(_link(predecessor, successor.key, text(link, "Type"), text(link, "LinkLag"),
                               text(link, "LagFormat"), where))
    return links


def _check_link_end(predecessor: str, successor: str, uids: set[str], where: str) -> None:
    """A link must join two different tasks of the file: a task after itself is a cycle, a missing one a typo."""
    if predecessor == successor:
        raise WorkfaceError(f"{where} is its own predecessor (a cycle of one task)")
    if predecessor not in uids:
        raise WorkfaceError(f"{where} follows task UID {predecessor!r}, which the file does not have")


def _link(predecessor: str, successor: str, link_type: str, lag: str, lag_format: str, where: str) -> Link:
    try:
        amount = float(lag or 0)
    except ValueError:
        amount = math.nan
    if not math.isfinite(amount):
        raise WorkfaceError(f"{where}: LinkLag {lag!r} is not a number")
    if lag_format in _PERCENT_LAG_FORMATS:
        lag_value: datetime.timedelta | float = amount / 100.0
    else:
        lag_value = datetime.timedelta(minutes=amount / _TENTHS_PER_MINUTE)
    return Link(predecessor, successor, LINK_TYPES.get(link_type, "FINISH_START"), lag_value)


def _datetime(value: str, where: str) -> datetime.datetime | None:
    if not value:
        return None
    try:
        return datetime.datetime.fromisoformat(value).replace(tzinfo=None)
    except ValueError as error:
        raise WorkfaceError(f"{where}: date {value!r} is not an ISO date-time") from error


def _read_rows(path: Path) -> tuple[list[tuple[int, dict[str, str]]], list[str]]:
    """(line number, row) of every row, and the header."""
    if not path.is_file():
        raise WorkfaceError(f"{path}: no such file")
    try:
        with open(path, newline="", encoding="utf-8-sig") as stream:
            sample = stream.read(4096)
            stream.seek(0)
            reader = csv.DictReader(stream, dialect=_dialect(sample))
            header = [name.strip() for name in reader.fieldnames or []]
            reader.fieldnames = header
            return [(reader.line_num, row) for row in reader], header
    except (UnicodeDecodeError, csv.Error) as error:
        raise WorkfaceError(f"{path}: not a readable CSV file ({error})") from error
    except OSError as error:
        raise WorkfaceError(f"{path}: cannot read: {error.strerror or error}") from error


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
