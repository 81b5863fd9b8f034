"""Primavera P6 XER files read into the programme that ifc4d's schedule generator writes as IFC.

ifc4d's own ``P6XER2Ifc`` cannot run here: it imports ``xerparser``, which ifc4d does not declare and which
is not installed, and it is written against the old ``xerparser.reader.Reader`` interface that current
releases no longer have. The XER format itself is plain: tab-separated tables, each a ``%T`` line with
its name, a ``%F`` line with the field names and ``%R`` lines of values, ending with ``%E``. This module
reads the tables ifc4d's ``P6XER2Ifc`` reads (PROJECT, CALENDAR, PROJWBS, TASK, TASKPRED) into the same
dictionaries, and ifc4d's ``ScheduleIfcGenerator`` does the rest, as for P6 XML.

Every mistake is an error naming the table row: a repeated task id, a link to a task the file does
not have or from a task to itself, an unknown link type, a lag or date that cannot be read. Calendar
exceptions (holidays) are not read: their encoding in ``clndr_data`` is undocumented, and a holiday
read wrongly would move every date computed from the calendar.
"""

import datetime
import math
import re
from pathlib import Path

from workface.errors import WorkfaceError

LINK_TYPES = {"PR_FS": "FINISH_START", "PR_SS": "START_START", "PR_FF": "FINISH_FINISH", "PR_SF": "START_FINISH"}
_STATUS = {"TK_NotStart": "Not Started", "TK_Active": "In Progress", "TK_Complete": "Completed"}
_TYPES = {"TT_Task": "Task Dependent", "TT_Rsrc": "Resource Dependent", "TT_LOE": "Level of Effort",
          "TT_Mile": "Start Milestone", "TT_FinMile": "Finish Milestone", "TT_WBS": "WBS Summary"}
_MILESTONES = {"TT_Mile", "TT_FinMile"}
# clndr_data numbers the days of the week from Sunday.
_DAY_NAMES = ("Sunday", "Monday", "Tuesday", "Wednesday", "Thursday", "Friday", "Saturday")
_DAY_PATTERN = re.compile(r"\(0\|\|([1-7])\(\)\(")
_TIME_PATTERN = re.compile(r"\(0\|\|\d+\(([^()]*)\)\(\)\)")
_DEFAULT_CALENDAR = "Workface standard"


def read_xer_tables(path: Path) -> dict[str, list[dict[str, str]]]:
    """Table name -> rows (field name -> text) of the XER file at ``path``.

    Raises
    ------
    WorkfaceError
        If the file does not start with ``ERMHDR`` or a row comes before its table's fields.
    """
    text = _decoded(path.read_bytes())
    lines = text.splitlines()
    if not lines or not lines[0].startswith("ERMHDR"):
        raise WorkfaceError(f"{path}: not a Primavera P6 XER file (no ERMHDR line)")
    tables: dict[str, list[dict[str, str]]] = {}
    table, fields = None, None
    for number, line in enumerate(lines[1:], start=2):
        kind, _, rest = line.partition("\t")
        values = rest.split("\t")
        if kind == "%T":
            table, fields = values[0].strip(), None
            tables.setdefault(table, [])
        elif kind == "%F":
            fields = [value.strip() for value in values]
        elif kind == "%R":
            if table is None or fields is None:
                raise WorkfaceError(f"{path}:{number}: a %R row before its table's %T and %F lines")
            tables[table].append(dict(zip(fields, values)))
        elif kind == "%E":
            break
    return tables


def xer_programme(path: Path) -> dict:
    """The settings ifc4d's ``ScheduleIfcGenerator`` takes, read from the XER file at ``path``.

    Activities are keyed by task_id; their Identification is the activity id (task_code) planners use.

    Raises
    ------
    WorkfaceError
        If the file is no XER file, holds no project or several, or has a mistake in a task or a link.
    """
    tables = read_xer_tables(path)
    projects = tables.get("PROJECT", [])
    if len(projects) != 1:
        raise WorkfaceError(f"{path}: the XER file holds {len(projects)} projects; Workface imports a file "
                            "with exactly one (export the project on its own)")
    calendars = _calendars(tables.get("CALENDAR", []))
    wbs = _wbs_nodes(tables.get("PROJWBS", []))
    activities, roots = _activities(path, tables.get("TASK", []), calendars, wbs)
    return {
        "work_plan": None,
        "project": {"Name": projects[0].get("proj_short_name") or "Unnamed"},
        "calendars": calendars,
        "wbs": wbs,
        "root_activities": roots,
        "activities": activities,
        "relationships": _relationships(path, tables.get("TASKPRED", []), activities),
        "resources": {},
    }


def _decoded(data: bytes) -> str:
    """XER files are written in the exporting machine's code page, mostly Windows-1252, sometimes UTF-8."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("cp1252", errors="replace")


def _calendars(rows: list[dict[str, str]]) -> dict[str, dict]:
    calendars = {}
    for row in rows:
        hours = _number(row.get("day_hr_cnt"), 8.0)
        calendars[row.get("clndr_id", "")] = {
            "Name": row.get("clndr_name") or "Unnamed",
            "Type": row.get("clndr_type") or "NOTDEFINED",
            "HoursPerDay": hours if hours > 0 else 8.0,
            "StandardWorkWeek": _working_week(row.get("clndr_data", ""), hours if hours > 0 else 8.0),
            "HolidayOrExceptions": {},
        }
    return calendars


def _working_week(clndr_data: str, hours_per_day: float) -> list[dict]:
    """The week of ``clndr_data``'s DaysOfWeek section; Monday to Friday from 08:00 when it has none."""
    section = clndr_data.partition("DaysOfWeek()")[2].partition("Exceptions()")[0]
    matches = list(_DAY_PATTERN.finditer(section))
    if not matches:
        finish = (datetime.datetime(2000, 1, 1, 8) + datetime.timedelta(hours=min(hours_per_day, 16))).time()
        return [{"DayOfWeek": day, "WorkTimes": [{"Start": datetime.time(8), "Finish": finish}], "ifc": None}
                for day in _DAY_NAMES[1:6]]
    week = []
    for index, match in enumerate(matches):
        body = section[match.end(): matches[index + 1].start() if index + 1 < len(matches) else len(section)]
        times = [_work_time(entry) for entry in _TIME_PATTERN.findall(body)]
        week.append({"DayOfWeek": _DAY_NAMES[int(match.group(1)) - 1],
                     "WorkTimes": [time for time in times if time], "ifc": None})
    return week


def _work_time(entry: str) -> dict | None:
    """``s|08:00|f|12:00`` (in either order) as a start and finish time."""
    parts = entry.split("|")
    values = dict(zip(parts[::2], parts[1::2]))
    try:
        return {"Start": datetime.time.fromisoformat(values["s"]), "Finish": datetime.time.fromisoformat(values["f"])}
    except (KeyError, ValueError):
        return None


def _wbs_nodes(rows: list[dict[str, str]]) -> dict[str, dict]:
    """WBS nodes below the project's own node (proj_node_flag Y), which is the work schedule itself."""
    project_nodes = {row.get("wbs_id") for row in rows if row.get("proj_node_flag") == "Y"}
    return {
        row["wbs_id"]: {
            "Name": row.get("wbs_name") or "",
            "Code": row.get("wbs_short_name") or row["wbs_id"],
            "ParentObjectId": None if row.get("parent_wbs_id") in project_nodes else row.get("parent_wbs_id"),
            "SequenceNumber": _number(row.get("seq_num"), 0.0),
            "ifc": None,
            "rel": None,
            "activities": [],
        }
        for row in rows
        if row.get("wbs_id") and row.get("wbs_id") not in project_nodes
    }


def _activities(path: Path, rows: list[dict[str, str]], calendars: dict[str, dict],
                wbs: dict[str, dict]) -> tuple[dict[str, dict], list[str]]:
    if not rows:
        raise WorkfaceError(f"{path}: the XER file has no TASK rows")
    activities: dict[str, dict] = {}
    roots = []
    for row in rows:
        task_id = row.get("task_id", "").strip()
        where = f"{path}: TASK {row.get('task_code') or task_id!r}"
        if not task_id:
            raise WorkfaceError(f"{where} has no task_id")
        if task_id in activities:
            raise WorkfaceError(f"{where}: task_id {task_id} appears twice; every task needs its own id")
        calendar = _calendar_of(row.get("clndr_id", ""), calendars, where)
        start = _date(row, where, "act_start_date", "early_start_date", "target_start_date")
        finish = _date(row, where, "act_end_date", "early_end_date", "target_end_date")
        percent = _number(row.get("phys_complete_pct"), 0.0)
        activities[task_id] = {
            "Name": row.get("task_name") or "",
            "Identification": row.get("task_code") or task_id,
            "StartDate": start,
            "FinishDate": finish,
            "PlannedDuration": _number(row.get("target_drtn_hr_cnt"), 0.0),
            "Status": _STATUS.get(row.get("status_code", ""), "Not Started"),
            "CalendarObjectId": calendar,
            "Type": _TYPES.get(row.get("task_type", ""), "Task Dependent"),
            "IsMilestone": row.get("task_type") in _MILESTONES,
            "ActualStartDate": _date(row, where, "act_start_date"),
            "ActualFinishDate": _date(row, where, "act_end_date"),
            "PercentComplete": percent / 100.0 if 0 < percent <= 100 else None,
            "ifc": None,
        }
        if row.get("wbs_id") in wbs:
            wbs[row["wbs_id"]]["activities"].append(task_id)
        else:
            roots.append(task_id)
    return activities, roots


def _calendar_of(calendar_id: str, calendars: dict[str, dict], where: str) -> str:
    """The task's calendar; a file without a CALENDAR table works Monday to Friday, 8 hours a day."""
    if calendar_id in calendars:
        return calendar_id
    if calendars:
        raise WorkfaceError(f"{where}: calendar {calendar_id!r} is not in the CALENDAR table")
    calendars[calendar_id] = {"Name": _DEFAULT_CALENDAR, "Type": "NOTDEFINED", "HoursPerDay": 8.0,
                              "StandardWorkWeek": _working_week("", 8.0), "HolidayOrExceptions": {}}
    return calendar_id


def _relationships(path: Path, rows: list[dict[str, str]], activities: dict[str, dict]) -> dict[str, dict]:
    relationships = {}
    for number, row in enumerate(rows, start=1):
        successor, predecessor = row.get("task_id", "").strip(), row.get("pred_task_id", "").strip()
        where = f"{path}: TASKPRED {row.get('task_pred_id') or number}"
        if predecessor == successor:
            raise WorkfaceError(f"{where}: task {successor} is its own predecessor (a cycle of one task)")
        for end in (predecessor, successor):
            if end not in activities:
                raise WorkfaceError(f"{where} links task_id {end!r}, which the TASK table does not have")
        if row.get("pred_type") not in LINK_TYPES:
            raise WorkfaceError(f"{where}: link type {row.get('pred_type')!r} is none of {', '.join(LINK_TYPES)}")
        lag = _number(row.get("lag_hr_cnt"), 0.0, where, "lag_hr_cnt")
        relationships[row.get("task_pred_id") or str(number)] = {
            "PredecessorActivity": predecessor, "SuccessorActivity": successor,
            "Type": LINK_TYPES[row["pred_type"]], "Lag": lag,
        }
    return relationships


def _date(row: dict[str, str], where: str, *fields: str) -> datetime.datetime | None:
    """The first of ``fields`` that is set, as a date-time (XER writes ``2024-01-08 08:00``)."""
    for name in fields:
        value = (row.get(name) or "").strip()
        if value:
            try:
                return datetime.datetime.fromisoformat(value)
            except ValueError:
                raise WorkfaceError(f"{where}: {name} {value!r} is not a date") from None
    return None


def _number(value: str | None, default: float, where: str | None = None, name: str = "") -> float:
    """``value`` as a finite number, ``default`` when empty; a bad value is an error with ``where``, else default."""
    if value is None or not value.strip():
        return default
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if math.isfinite(number):
        return number
    if where is not None:
        raise WorkfaceError(f"{where}: {name} {value!r} is not a number")
    return default
