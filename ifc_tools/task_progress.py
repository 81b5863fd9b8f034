"""Detected progress written back into the schedule: the IfcTaskTime of every task of a capture.

A complete task gets ``ActualFinish`` (the capture date, unless it already has one) and
``Completion`` 1; a task in progress gets ``ActualStart`` (the capture date, unless set) and
``Completion`` equal to its built share; every task the capture judged gets ``StatusTime``, the
capture date. Bonsai's Gantt chart and any tool that reads IfcTaskTime then show the capture.
Tasks not started or not visible keep their times, apart from ``StatusTime``.
"""

import datetime
from collections.abc import Iterable
from dataclasses import dataclass

import ifcopenshell
import ifcopenshell.api.sequence

from workface.errors import WorkfaceError

COMPLETE, IN_PROGRESS = "complete", "in_progress"
#: Capture time of day written with the date: the end of a working day.
_CAPTURE_TIME = datetime.time(17)


@dataclass(frozen=True)
class TaskProgress:
    """What a capture says of one task: its IfcTask GlobalId, state and built share (0 to 1)."""

    global_id: str
    state: str
    built_fraction: float


def write_task_progress(model: ifcopenshell.file, progress: Iterable[TaskProgress], date: datetime.date) -> int:
    """Write ``progress`` into the tasks' IfcTaskTime (created where missing); returns the tasks written.

    Raises
    ------
    WorkfaceError
        For an IFC2X3 model (its IfcScheduleTimeControl is not supported) or a task id the model lacks.
    """
    if model.schema == "IFC2X3":
        raise WorkfaceError("writing progress into the schedule needs an IFC4 or IFC4X3 model; this one is IFC2X3")
    moment = datetime.datetime.combine(date, _CAPTURE_TIME)
    # Every task is found before any is written, so an unknown id leaves the model as it was.
    tasks = [(item, _task(model, item.global_id)) for item in progress]
    written = 0
    for item, task in tasks:
        task_time = task.TaskTime or ifcopenshell.api.sequence.add_task_time(model, task=task)
        attributes: dict = {"StatusTime": moment}
        if item.state == COMPLETE:
            attributes["Completion"] = 1.0
            if not task_time.ActualFinish:
                attributes["ActualFinish"] = moment
        elif item.state == IN_PROGRESS:
            if item.built_fraction > 0:
                attributes["Completion"] = float(min(item.built_fraction, 1.0))
            if not task_time.ActualStart:
                attributes["ActualStart"] = moment
        ifcopenshell.api.sequence.edit_task_time(model, task_time=task_time, attributes=attributes)
        written += 1
    return written


def _task(model: ifcopenshell.file, global_id: str) -> ifcopenshell.entity_instance:
    try:
        task = model.by_guid(global_id)
    except RuntimeError:
        task = None
    if task is None or not task.is_a("IfcTask"):
        raise WorkfaceError(f"the model has no IfcTask {global_id}")
    return task
