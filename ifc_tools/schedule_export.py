"""A work schedule of the model, with the progress a capture wrote into it, out to MS Project XML or P6 XML.

ifc4d's ``Ifc2Msp`` and ``Ifc2P6`` write the tasks, their nesting, dates, calendars and links. Detected
progress lives in IfcTaskTime (:mod:`~workface.ifc_tools.task_progress`: ActualStart, ActualFinish,
Completion, StatusTime), and neither writer carries it: Ifc2Msp leaves the actual dates and percent complete
out, Ifc2P6 writes every activity as "Not Started" with empty actual dates. The subclasses here add them,
and the status date (MS Project's StatusDate, P6's DataDate) is the latest capture, so the planner opens
the capture's result as the schedule's progress.

They also mend what the writers get wrong for Workface's schedules:

- a lag is written from its whole duration (ifc4d keeps whole days only and fails on a ratio lag, a
  fraction of the predecessor's duration); a ratio lag is an MS Project percentage lag (LagFormat 19) and,
  P6 having none, that fraction of the predecessor's duration in P6;
- a duration keeps its hours (ifc4d keeps whole days only);
- dates are full date-times (IFC allows a date alone, which MS Project and P6 refuse);
- MS Project's top-level tasks are at OutlineLevel 1 (ifc4d writes 0, the level of the project summary task);
- a P6 activity outside any WBS node has an empty WBSObjectId, as in P6's own exports (ifc4d leaves it out,
  and its P6 reader then fails on the file);
- only the chosen work schedule is written, and ifc4d's printing is dropped.

The file is written atomically.
"""

import contextlib
import datetime
import io
import os
import xml.etree.ElementTree as ElementTree
from collections.abc import Iterator

import ifcopenshell
from ifc4d.ifc2msp import Ifc2Msp
from ifc4d.ifc2p6 import Ifc2P6

from workface.core.io.atomic_files import write_text_atomic
from workface.errors import WorkfaceError
from workface.ifc_tools.schedule_graph import ifc_datetime, ifc_duration, with_nested_tasks, work_schedules

#: Format key -> what planners call it.
EXPORT_FORMATS = {"msp": "MS Project XML", "p6": "Primavera P6 XML"}
_HOURS_PER_DAY = 8
_TENTHS_OF_A_MINUTE_PER_HOUR = 600
_MSP_PERCENT_LAG, _MSP_DAYS_LAG, _MSP_ELAPSED_DAYS_LAG = "19", "7", "8"


def export_schedule(model: ifcopenshell.file, path: str | os.PathLike, export_format: str,
                    schedule_name: str | None = None) -> int:
    """Write the model's work schedule (or ``schedule_name``) to ``path`` as ``export_format``; return its tasks.

    Raises
    ------
    WorkfaceError
        If the format is unknown, the model has no work schedule, several and no ``schedule_name``, or a
        schedule ifc4d cannot write (no calendar, no dated task for P6).
    """
    if export_format not in EXPORT_FORMATS:
        raise WorkfaceError(f"unknown schedule format {export_format!r} (choose {', '.join(EXPORT_FORMATS)})")
    work_schedule = _chosen_schedule(model, schedule_name)
    writer = _ProgressMsp() if export_format == "msp" else _ProgressP6()
    writer.file, writer.work_schedule, writer.xml = model, work_schedule, io.BytesIO()
    try:
        with contextlib.redirect_stdout(io.StringIO()), _lags_set_aside(work_schedule) as writer.lags:
            writer.execute()
    except (AttributeError, IndexError, KeyError, TypeError, ValueError) as error:
        raise WorkfaceError(f"ifc4d cannot write work schedule {work_schedule.Name!r} as "
                            f"{EXPORT_FORMATS[export_format]}: {type(error).__name__}: {error}") from error
    write_text_atomic(path, writer.xml.getvalue().decode("utf-8"))
    return len(_schedule_tasks(work_schedule))


def _chosen_schedule(model: ifcopenshell.file, name: str | None) -> ifcopenshell.entity_instance:
    schedules = work_schedules(model, name)
    if not schedules:
        raise WorkfaceError("the model has no work schedule (IfcWorkSchedule) to export; import or write one first")
    if len(schedules) > 1:
        names = ", ".join(repr(schedule.Name or schedule.GlobalId) for schedule in schedules)
        raise WorkfaceError(f"the model has {len(schedules)} work schedules ({names}): choose one with --schedule")
    return schedules[0]


def _schedule_tasks(work_schedule: ifcopenshell.entity_instance) -> list[ifcopenshell.entity_instance]:
    return with_nested_tasks([obj for rel in work_schedule.Controls or [] for obj in rel.RelatedObjects
                               if obj.is_a("IfcTask")])


@contextlib.contextmanager
def _lags_set_aside(work_schedule: ifcopenshell.entity_instance) -> Iterator[dict]:
    """Yield IfcRelSequence -> IfcLagTime of the schedule, hidden from ifc4d while it writes, then put back.

    ifc4d reads every lag as a whole number of days and fails on a ratio; the writers write the lags they
    are given instead.
    """
    lags = {rel: rel.TimeLag for task in _schedule_tasks(work_schedule) for rel in task.IsSuccessorFrom or []
            if rel.TimeLag}
    for rel in lags:
        rel.TimeLag = None
    try:
        yield lags
    finally:
        for rel, lag in lags.items():
            rel.TimeLag = lag


class _LagWriter:
    """The lags set aside for both writers, read as durations or ratios."""

    lags: dict

    def lag_of(self, rel) -> tuple[datetime.timedelta | float | None, str]:
        """(duration, or ratio of the predecessor's duration, or None) and the lag's DurationType."""
        lag = self.lags.get(rel)
        if lag is None or lag.LagValue is None:
            return None, "WORKTIME"
        value = lag.LagValue
        if value.is_a("IfcRatioMeasure") or value.is_a("IfcNormalisedRatioMeasure"):
            return float(value.wrappedValue), lag.DurationType or "WORKTIME"
        return ifc_duration(value.wrappedValue), lag.DurationType or "WORKTIME"


def _work_hours(duration: datetime.timedelta) -> float:
    """A working-time duration in hours: its days are working days, the rest working hours."""
    return duration.days * _HOURS_PER_DAY + duration.seconds / 3600


def _datetime_text(value: str | None) -> str | None:
    """An IFC date or date-time as ``YYYY-MM-DDTHH:MM:SS``, the form both tools read."""
    parsed = ifc_datetime(value)
    return None if parsed is None else parsed.replace(microsecond=0).isoformat()


def _start_and_finish(time) -> tuple[str | None, str | None]:
    """The scheduled start and finish, or the early or late ones where a schedule has only those."""
    start = time.ScheduleStart or time.EarlyStart or time.LateStart
    finish = time.ScheduleFinish or time.EarlyFinish or time.LateFinish
    return _datetime_text(start), _datetime_text(finish)


def _set(parent: ElementTree.Element, tag: str, text: str | None) -> None:
    """Set the text of ``parent``'s child ``tag``, adding the child if missing."""
    child = parent.find(tag)
    if child is None:
        child = ElementTree.SubElement(parent, tag)
    child.text = text


def _latest_status_time(tasks) -> str | None:
    times = [_datetime_text(task.TaskTime.StatusTime) for task in tasks if task.TaskTime and task.TaskTime.StatusTime]
    return max(times, default=None)


class _ProgressMsp(Ifc2Msp, _LagWriter):
    """ifc4d's MS Project writer, with the actual dates, percent complete, whole lags and OutlineLevel from 1."""

    def create_task(self, task, level=1):
        super().create_task(task, level)
        element = self.element_map[task]
        time = task.TaskTime
        if time is not None:
            for tag in ("EarlyStart", "EarlyFinish", "LateStart", "LateFinish"):
                if element.find(tag) is not None:
                    _set(element, tag, _datetime_text(element.find(tag).text))
            start, finish = _start_and_finish(time)
            _set(element, "Start", start)
            _set(element, "Finish", finish)
            if duration := ifc_duration(time.ScheduleDuration):
                _set(element, "Duration", f"PT{_work_hours(duration):g}H0M0S")
            self._write_progress(element, time)
        for rel in task.IsSuccessorFrom or []:
            if rel in self.element_map:
                self._write_lag(self.element_map[rel], rel)

    @staticmethod
    def _write_progress(element: ElementTree.Element, time) -> None:
        if time.ActualStart or time.ActualFinish:
            _set(element, "ActualStart", _datetime_text(time.ActualStart or time.ActualFinish))
        if time.ActualFinish:
            _set(element, "ActualFinish", _datetime_text(time.ActualFinish))
        completion = 1.0 if time.ActualFinish else (time.Completion or 0.0)
        _set(element, "PercentComplete", str(round(100 * min(completion, 1.0))))

    def _write_lag(self, link: ElementTree.Element, rel) -> None:
        lag, duration_type = self.lag_of(rel)
        if lag is None:
            return
        if isinstance(lag, float):
            # With a percentage format, LinkLag is the percentage itself.
            amount, lag_format = 100 * lag, _MSP_PERCENT_LAG
        elif duration_type == "ELAPSEDTIME":
            amount, lag_format = lag.total_seconds() / 3600 * _TENTHS_OF_A_MINUTE_PER_HOUR, _MSP_ELAPSED_DAYS_LAG
        else:
            amount, lag_format = _work_hours(lag) * _TENTHS_OF_A_MINUTE_PER_HOUR, _MSP_DAYS_LAG
        _set(link, "LinkLag", f"{amount:g}")
        _set(link, "LagFormat", lag_format)

    def create_project(self):
        super().create_project()
        # ifc4d writes the project's GUID twice, which the MSPDI schema does not allow.
        self.root.remove(self.root.findall("GUID")[1])
        self.root.find("Title").text = self.work_schedule.Name or self.root.find("Title").text

    def set_base_calendar(self):
        super().set_base_calendar()
        if status := _latest_status_time(_schedule_tasks(self.work_schedule)):
            ElementTree.SubElement(self.root, "StatusDate").text = status


class _ProgressP6(Ifc2P6, _LagWriter):
    """ifc4d's P6 writer, for the one chosen schedule, with the actual dates, status, percent complete and lags."""

    def execute(self):
        spans = [_start_and_finish(task.TaskTime) for task in _schedule_tasks(self.work_schedule) if task.TaskTime]
        days = [start for start, _ in spans if start]
        finishes = [finish for _, finish in spans if finish]
        # The holidays P6 lists day by day are those between the schedule's first and last day.
        first = datetime.datetime.fromisoformat(min(days)) if days else datetime.datetime.now()
        self.holiday_start_date = first
        self.holiday_finish_date = datetime.datetime.fromisoformat(max(finishes)) if finishes else first
        super().execute()

    def create_projects(self):
        self.create_project(self.work_schedule)
        if status := _latest_status_time(_schedule_tasks(self.work_schedule)):
            self.element_map[self.work_schedule].find("DataDate").text = status

    def create_activity(self, task, work_schedule, parent=None):
        super().create_activity(task, work_schedule, parent)
        element = self.element_map[task]
        time = task.TaskTime
        # An activity outside any WBS node has an empty WBSObjectId in P6's own exports; ifc4d leaves it out.
        _set(element, "WBSObjectId", element.findtext("WBSObjectId"))
        for tag in ("RemainingEarlyStartDate", "RemainingEarlyFinishDate", "RemainingLateStartDate",
                    "RemainingLateFinishDate"):
            if element.find(tag).text:
                _set(element, tag, _datetime_text(element.find(tag).text))
        start, finish = _start_and_finish(time)
        for tag, value in (("PlannedStartDate", start), ("StartDate", start), ("PlannedFinishDate", finish),
                           ("FinishDate", finish)):
            _set(element, tag, value)
        if start and not time.ScheduleStart:
            self.starts.append(start)
        if duration := ifc_duration(time.ScheduleDuration):
            hours = f"{_work_hours(duration):g}"
            _set(element, "PlannedDuration", hours)
            _set(element, "RemainingDuration", "0" if time.ActualFinish else hours)
        self._write_progress(element, time)

    @staticmethod
    def _write_progress(element: ElementTree.Element, time) -> None:
        started = time.ActualStart or time.ActualFinish
        _set(element, "ActualStartDate", _datetime_text(started))
        _set(element, "ActualFinishDate", _datetime_text(time.ActualFinish))
        completion = 1.0 if time.ActualFinish else (time.Completion or 0.0)
        _set(element, "Status", "Completed" if time.ActualFinish else "In Progress" if started else "Not Started")
        # P6 XML states percentages as fractions of 1, as ifc4d's P6 reader takes them.
        _set(element, "PercentCompleteType", "Physical")
        _set(element, "PhysicalPercentComplete", f"{min(completion, 1.0):g}")
        _set(element, "PercentComplete", f"{min(completion, 1.0):g}")

    def create_relationships(self, tasks, work_schedule):
        super().create_relationships(tasks, work_schedule)
        for task in tasks:
            for rel in task.IsSuccessorFrom or []:
                lag, _ = self.lag_of(rel)
                if lag is None:
                    continue
                if isinstance(lag, float):
                    # P6 has no percentage lag: the fraction of the predecessor's planned duration, in hours.
                    predecessor_time = rel.RelatingProcess.TaskTime
                    span = ifc_duration(predecessor_time.ScheduleDuration if predecessor_time else None)
                    hours = lag * _work_hours(span or datetime.timedelta())
                else:
                    hours = _work_hours(lag)
                _set(self.element_map[rel], "Lag", f"{hours:g}")
