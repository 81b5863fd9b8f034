"""MS Project XML (MSPDI) schedules, checked and imported through ifc4d; and the CSV that joins tasks to elements.

ifc4d's ``MSP2Ifc`` turns the file into an IfcWorkSchedule: the OutlineLevel tree (summaries without
IfcTaskTime), PredecessorLink types 0-3 with their lags, Start/Finish, actual dates, percent complete and the
calendars. What it does not do is kept here, each for a reason:

- it reads anything: a repeated UID silently replaces the first task, a link to a missing UID is dropped, a
  link from a task to itself is written as a one-task cycle, an unreadable date becomes no date, an
  unreadable lag no lag and a non-numeric OutlineLevel a ValueError. So the file is checked first, and
  every such mistake is an error naming the task;
- it needs a calendar: a file without ``<Calendars>`` (the schema allows it) fails with a KeyError, so
  such a file gets MS Project's Standard calendar (Monday to Friday, 8:00-12:00 and 13:00-17:00);
- it treats the project summary task (OutlineLevel 0) as an ordinary summary over the whole file and a task
  without UID as a task; both are left out, with the links to them;
- it drops percentage lags (LagFormat 19/20 and their estimated forms 51/52) to none and counts elapsed
  lags (``ed``, ``eh``, ...) in working days; after the import, a percentage lag becomes an IfcRatioMeasure
  lag (a fraction of the predecessor's duration) and an elapsed one an ELAPSEDTIME duration.

A mapping CSV then says which elements (GlobalId) each task builds, by task UID or by task name.
"""

import csv
import datetime
import io
import math
import os
import xml.etree.ElementTree as ElementTree
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import ifcopenshell

from workface.errors import WorkfaceError
from workface.ifc_tools.task_graph import TaskSchedule

NAMESPACE = "http://schemas.microsoft.com/project"
# LagFormat values whose LinkLag is a percentage of the predecessor's duration (elapsed or not, estimated or not).
_PERCENT_LAG_FORMATS = {"19", "20", "51", "52"}
# LagFormat values of elapsed time (em, eh, ed, ew, emo and their estimated forms): calendar time, not working time.
_ELAPSED_LAG_FORMATS = {"4", "6", "8", "10", "12", "36", "38", "40", "42", "44"}
# LinkLag counts tenths of a minute; with a percentage format it is the percentage itself (as MPXJ reads it).
_TENTHS_PER_MINUTE = 10.0
#: MS Project's Standard calendar, for files that have none.
_STANDARD_CALENDAR = (
    "<Calendar><UID>{uid}</UID><Name>Standard</Name><IsBaseCalendar>1</IsBaseCalendar><WeekDays>"
    + "".join(f"<WeekDay><DayType>{day}</DayType><DayWorking>0</DayWorking></WeekDay>" for day in (1, 7))
    + "".join(f"<WeekDay><DayType>{day}</DayType><DayWorking>1</DayWorking><WorkingTimes>"
              "<WorkingTime><FromTime>08:00:00</FromTime><ToTime>12:00:00</ToTime></WorkingTime>"
              "<WorkingTime><FromTime>13:00:00</FromTime><ToTime>17:00:00</ToTime></WorkingTime>"
              "</WorkingTimes></WeekDay>" for day in range(2, 7))
    + "</WeekDays></Calendar>"
)

ID_COLUMNS = ("GlobalId", "ID", "GUID")
TASK_UID_COLUMNS = ("TaskID", "TaskUID", "UID")
TASK_NAME_COLUMNS = ("TaskName", "Task name", "Name")


def import_msproject(root: ElementTree.Element, path: str | os.PathLike,
                     model: ifcopenshell.file) -> dict[str, ifcopenshell.entity_instance]:
    """Import the parsed MS Project XML ``root`` (read from ``path``) into ``model`` through ifc4d.

    Returns task UID -> the new IfcTask, summaries included.

    Raises
    ------
    WorkfaceError
        If ``root`` is no MS Project schedule, repeats a task UID, has an OutlineLevel, date or LinkLag that
        cannot be read, or links a task to itself or to a UID that no task of the file has.
    """
    from ifc4d.msp2ifc import MSP2Ifc

    checked = _checked_project(root, path)
    converter = MSP2Ifc()
    converter.xml = io.BytesIO(ElementTree.tostring(checked))
    converter.file = model
    converter.execute()
    tasks = {uid: entry["ifc"] for entries in (converter.wbs, converter.activities) for uid, entry in entries.items()}
    _set_lags(model, checked, tasks)
    return tasks


def _checked_project(root: ElementTree.Element, path) -> ElementTree.Element:
    """``root`` checked, without the tasks ifc4d must not see and with a calendar if it has none.

    A file without the MSPDI namespace is put in it, and a task without OutlineLevel given level 1, which is what
    MS Project means by them; ifc4d reads the namespace from the root tag and counts a missing level as 0.
    """
    if not root.tag.startswith("{"):
        for element in root.iter():
            element.tag = f"{{{NAMESPACE}}}{element.tag}"
    namespace = root.tag[: root.tag.index("}") + 1]
    tasks_element = root.find(f"{namespace}Tasks")
    records = [] if tasks_element is None else tasks_element.findall(f"{namespace}Task")
    if root.tag != f"{namespace}Project" or not records:
        raise WorkfaceError(f"{path}: not an MS Project XML schedule (no Project/Tasks/Task records)")

    def text(record: ElementTree.Element, tag: str) -> str:
        return (record.findtext(f"{namespace}{tag}") or "").strip()

    names: dict[str, str] = {}
    left_out: set[str] = set()
    for record in records:
        uid = text(record, "UID")
        if uid and uid in names:
            raise WorkfaceError(f"{path}: task UID {uid} appears twice (tasks {text(record, 'Name')!r} and "
                                f"{names[uid]!r}); every task needs its own UID")
        names[uid] = text(record, "Name")
        where = f"{path}: task {uid}"
        level = _outline_level(text(record, "OutlineLevel"), where)
        level_element = record.find(f"{namespace}OutlineLevel")
        if level_element is None:
            level_element = ElementTree.SubElement(record, f"{namespace}OutlineLevel")
        level_element.text = str(level)
        for tag in ("Start", "Finish", "ActualStart", "ActualFinish"):
            _check_datetime(text(record, tag), where)
        if not uid or text(record, "IsNull") == "1" or level < 1:
            left_out.add(uid)
            tasks_element.remove(record)
    for record in tasks_element.findall(f"{namespace}Task"):
        _check_links(record, namespace, names, left_out, text, path)
    if root.find(f"{namespace}Calendars/{namespace}Calendar") is None:
        _add_standard_calendar(root, namespace, text(root, "CalendarUID") or "1")
    return root


def _outline_level(value: str, where: str) -> int:
    if not value:
        return 1
    if not value.isascii() or not value.isdigit():
        raise WorkfaceError(f"{where}: OutlineLevel {value!r} is not a whole number")
    return int(value)


def _check_datetime(value: str, where: str) -> None:
    if not value or value == "NA":
        return
    try:
        datetime.datetime.fromisoformat(value)
    except ValueError as error:
        raise WorkfaceError(f"{where}: date {value!r} is not an ISO date-time") from error


def _check_links(record: ElementTree.Element, namespace: str, names: dict[str, str], left_out: set[str], text,
                 path) -> None:
    """Every link must join two different tasks of the file: a task after itself is a cycle, a missing one a typo.

    Links from left-out tasks (null tasks, the project summary) are removed, as ifc4d would otherwise drop
    them without a word, and their tasks with them.
    """
    uid = text(record, "UID")
    where = f"{path}: task {names[uid]!r} ({uid})" if names[uid] else f"{path}: task {uid}"
    for link in record.findall(f"{namespace}PredecessorLink"):
        predecessor = text(link, "PredecessorUID")
        if predecessor == uid:
            raise WorkfaceError(f"{where} is its own predecessor (a cycle of one task)")
        if predecessor not in names:
            raise WorkfaceError(f"{where} follows task UID {predecessor!r}, which the file does not have")
        _link_lag(text(link, "LinkLag"), where)
        if predecessor in left_out:
            record.remove(link)


def _link_lag(value: str, where: str) -> float:
    try:
        amount = float(value or 0)
    except ValueError:
        amount = math.nan
    if not math.isfinite(amount):
        raise WorkfaceError(f"{where}: LinkLag {value!r} is not a number")
    return amount


def _add_standard_calendar(root: ElementTree.Element, namespace: str, uid: str) -> None:
    calendars = root.find(f"{namespace}Calendars")
    if calendars is None:
        calendars = ElementTree.SubElement(root, f"{namespace}Calendars")
    calendar = ElementTree.fromstring(_STANDARD_CALENDAR.format(uid=uid))
    for element in calendar.iter():
        element.tag = f"{namespace}{element.tag}"
    calendars.append(calendar)


def _set_lags(model: ifcopenshell.file, root: ElementTree.Element,
              tasks: Mapping[str, ifcopenshell.entity_instance]) -> None:
    """Percentage lags as ratios and elapsed lags as elapsed durations, where ifc4d wrote none or working days."""
    from ifc4d.msp2ifc import SEQUENCE_TYPES

    namespace = root.tag[: root.tag.index("}") + 1]
    for record in root.iter(f"{namespace}Task"):
        successor = tasks.get((record.findtext(f"{namespace}UID") or "").strip())
        for link in record.findall(f"{namespace}PredecessorLink"):
            lag_format = (link.findtext(f"{namespace}LagFormat") or "").strip()
            amount = float(link.findtext(f"{namespace}LinkLag") or 0)
            if not amount or lag_format not in _PERCENT_LAG_FORMATS | _ELAPSED_LAG_FORMATS:
                continue
            predecessor = tasks[(link.findtext(f"{namespace}PredecessorUID") or "").strip()]
            sequence_type = SEQUENCE_TYPES.get((link.findtext(f"{namespace}Type") or "").strip(), "FINISH_START")
            rel = next(rel for rel in successor.IsSuccessorFrom or []
                       if rel.RelatingProcess == predecessor and rel.SequenceType == sequence_type)
            working_days_lag = rel.TimeLag
            rel.TimeLag = _lag_time(model, amount, lag_format)
            if working_days_lag is not None:
                model.remove(working_days_lag)


def _lag_time(model: ifcopenshell.file, amount: float, lag_format: str) -> ifcopenshell.entity_instance:
    import ifcopenshell.util.date

    if lag_format in _PERCENT_LAG_FORMATS:
        return model.createIfcLagTime(LagValue=model.createIfcRatioMeasure(amount / 100.0), DurationType="WORKTIME")
    elapsed = datetime.timedelta(minutes=amount / _TENTHS_PER_MINUTE)
    value = model.createIfcDuration(ifcopenshell.util.date.datetime2ifc(elapsed, "IfcDuration"))
    return model.createIfcLagTime(LagValue=value, DurationType="ELAPSEDTIME")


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
