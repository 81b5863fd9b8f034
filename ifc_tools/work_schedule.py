"""Write a linear plan into the model as an IFC work schedule (4D data).

Bonsai's sequencing panel and Gantt chart, and any other IFC 4D tool, then show the same
plan that Workface uses: one ``IfcTask`` per step, ``FINISH_START`` sequences between
consecutive steps, the step's elements as task outputs (``IfcRelAssignsToProduct``) and
one working day (Monday to Friday) per step from a start date.
"""

import datetime
from collections.abc import Iterable, Mapping

import ifcopenshell
import ifcopenshell.api.control
import ifcopenshell.api.sequence
import numpy as np

from workface.core.progress import ProgressCallback, report
from workface.errors import WorkfaceError

DEFAULT_SCHEDULE_NAME = "Workface plan"
WORKING_WEEKDAYS = (1, 2, 3, 4, 5)  # IfcRecurrencePattern counts Monday as 1


def write_work_schedule(
    model: ifcopenshell.file,
    steps: Mapping[int, Iterable[ifcopenshell.entity_instance]],
    name: str = DEFAULT_SCHEDULE_NAME,
    start: datetime.date | None = None,
    progress: ProgressCallback | None = None,
) -> ifcopenshell.entity_instance:
    """Write ``steps`` as the work schedule ``name``, replacing a schedule of that name.

    Parameters
    ----------
    model
        The IFC model; it is edited in place (save it with ``model_io.save_ifc_atomic``).
    steps
        Step number -> the elements placed in that step. Steps are written in ascending order.
    name
        Name of the ``IfcWorkSchedule``. An existing schedule with this name, its tasks and its
        calendar are removed first, so writing twice does not stack duplicates.
    start
        Day of the first step; weekends roll forward to Monday. ``None`` means today.

    Returns
    -------
    The new ``IfcWorkSchedule``.

    Raises
    ------
    WorkfaceError
        For an IFC2X3 model, whose 4D entities (no IfcTaskTime, no IfcWorkCalendar) Bonsai does not use,
        or when the steps' working days run past the year 9999; the model is then unchanged.
    """
    if model.schema == "IFC2X3":
        raise WorkfaceError("writing a work schedule needs an IFC4 or IFC4X3 model; "
                            "this one is IFC2X3 (upgrade it first)")
    step_numbers = sorted(steps)
    days = working_days(start or datetime.date.today(), len(step_numbers))
    remove_work_schedules(model, name)

    schedule = ifcopenshell.api.sequence.add_work_schedule(
        model, name=name, predefined_type="PLANNED",
        start_time=datetime.datetime.combine(days[0], datetime.time(9)) if days else None,
    )
    calendar = _add_working_week(model, _calendar_name(name))

    tasks = []
    for index, step in enumerate(step_numbers):
        task = ifcopenshell.api.sequence.add_task(
            model, work_schedule=schedule, name=f"Step {step}", identification=str(step), predefined_type="CONSTRUCTION"
        )
        for element in steps[step]:
            ifcopenshell.api.sequence.assign_product(model, relating_product=element, related_object=task)
        tasks.append(task)
        report(progress, 0.5 * (index + 1) / max(len(step_numbers), 1), "writing tasks")
    if tasks:
        # The calendar must be in place before task times, since editing a time reschedules with it.
        ifcopenshell.api.control.assign_control(model, relating_control=calendar, related_objects=tasks)

    for index, (task, day) in enumerate(zip(tasks, days)):
        task_time = ifcopenshell.api.sequence.add_task_time(model, task=task)
        ifcopenshell.api.sequence.edit_task_time(
            model,
            task_time=task_time,
            attributes={"ScheduleStart": day.isoformat(), "ScheduleDuration": "P1D", "DurationType": "WORKTIME"},
        )
        if index:
            ifcopenshell.api.sequence.assign_sequence(
                model, relating_process=tasks[index - 1], related_process=task, sequence_type="FINISH_START"
            )
        report(progress, 0.5 + 0.5 * (index + 1) / len(tasks), "writing task times")
    return schedule


def remove_work_schedules(model: ifcopenshell.file, name: str) -> int:
    """Remove every work schedule called ``name`` with its tasks and Workface calendar; return how many."""
    schedules = [schedule for schedule in model.by_type("IfcWorkSchedule") if schedule.Name == name]
    for schedule in schedules:
        ifcopenshell.api.sequence.remove_work_schedule(model, work_schedule=schedule)
    for calendar in model.by_type("IfcWorkCalendar"):
        if calendar.Name == _calendar_name(name):
            ifcopenshell.api.sequence.remove_work_calendar(model, work_calendar=calendar)
    return len(schedules)


def working_days(first: datetime.date, count: int) -> list[datetime.date]:
    """``count`` consecutive Monday-to-Friday days, starting at ``first`` or the Monday after it.

    Raises WorkfaceError when they run past 9999-12-31, the last day a date (and an IFC date) can hold.
    """
    offsets = np.busday_offset(np.datetime64(first, "D"), np.arange(count), roll="forward")
    if count and offsets[-1] > np.datetime64(datetime.date.max):
        raise WorkfaceError(f"{count} working days from {first.isoformat()} run past the year 9999: "
                            "start the schedule earlier")
    return [day.item() for day in offsets]


def _calendar_name(schedule_name: str) -> str:
    return f"{schedule_name} working week"


def _add_working_week(model: ifcopenshell.file, name: str) -> ifcopenshell.entity_instance:
    calendar = ifcopenshell.api.sequence.add_work_calendar(model, name=name, predefined_type="FIRSTSHIFT")
    work_time = ifcopenshell.api.sequence.add_work_time(model, work_calendar=calendar, time_type="WorkingTimes")
    pattern = ifcopenshell.api.sequence.assign_recurrence_pattern(model, parent=work_time, recurrence_type="WEEKLY")
    ifcopenshell.api.sequence.edit_recurrence_pattern(
        model, recurrence_pattern=pattern, attributes={"WeekdayComponent": list(WORKING_WEEKDAYS)}
    )
    return calendar
