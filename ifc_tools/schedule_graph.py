"""Read IFC 4D data (work schedules, tasks, task times, sequences, outputs) into a task schedule.

The traversal is written here rather than taken from ``ifcopenshell.util.sequence`` because
older versions of ``get_work_schedule_tasks`` leave out the root tasks, and
``get_sequence_assignment`` returns a parent's sequences in place of a task's own. Here a
task keeps its own links; :func:`workface.ifc_tools.task_graph.leaf_task_graph` passes links
of summary tasks down to their leaves.
"""

import datetime
from dataclasses import replace

import ifcopenshell
import ifcopenshell.util.date
import networkx as nx

from workface.errors import WorkfaceError
from workface.ifc_tools.task_graph import Link, Task, TaskSchedule, describe, leaf_task_graph


def work_schedules(model: ifcopenshell.file, name: str | None = None) -> list[ifcopenshell.entity_instance]:
    """The model's ``IfcWorkSchedule`` entities, or those whose Name (or GlobalId) is ``name``.

    Raises
    ------
    WorkfaceError
        If ``name`` is given and no schedule has it; the message lists the schedules there are.
    """
    schedules = model.by_type("IfcWorkSchedule")
    if name is None:
        return schedules
    chosen = [schedule for schedule in schedules if name in (schedule.Name, schedule.GlobalId)]
    if not chosen:
        available = ", ".join(repr(schedule.Name or schedule.GlobalId) for schedule in schedules) or "none"
        raise WorkfaceError(f"no work schedule named {name!r} in the model (schedules: {available})")
    return chosen


def read_ifc_schedule(model: ifcopenshell.file, schedule_name: str | None = None) -> TaskSchedule:
    """The tasks and sequences of the chosen work schedules (all of them when ``schedule_name`` is None).

    A model with tasks but no work schedule is read as one schedule of all its tasks.

    Raises
    ------
    WorkfaceError
        If there is no such schedule, or the model has no tasks at all.
    """
    schedules = work_schedules(model, schedule_name)
    if schedules:
        roots = [obj for schedule in schedules for rel in schedule.Controls or [] for obj in rel.RelatedObjects
                 if obj.is_a("IfcTask")]
    else:
        roots = [task for task in model.by_type("IfcTask") if not _parent_task(task)]
    entities = with_nested_tasks(roots)
    if not entities:
        where = f"work schedule {schedule_name!r}" if schedule_name else "model"
        raise WorkfaceError(f"the {where} has no tasks (IfcTask); derive the plan from geometry instead")

    keys = {entity.GlobalId for entity in entities}
    tasks = [_task(entity, keys) for entity in entities]
    links = [
        _link(rel)
        for entity in entities
        for rel in entity.IsSuccessorFrom or []
        if rel.RelatingProcess.is_a("IfcTask") and rel.RelatingProcess.GlobalId in keys
    ]
    return TaskSchedule(tasks, links)


def ifc_task_graph(model: ifcopenshell.file, schedule_name: str | None = None) -> nx.DiGraph:
    """Leaf-task graph of the model's 4D data; see :func:`task_graph.leaf_task_graph`."""
    return leaf_task_graph(read_ifc_schedule(model, schedule_name))


def with_nested_tasks(roots: list[ifcopenshell.entity_instance]) -> list[ifcopenshell.entity_instance]:
    """``roots`` and every task nested under them (IfcRelNests), each once, parents before their children."""
    found: dict[int, ifcopenshell.entity_instance] = {}
    pending = list(reversed(roots))
    while pending:
        task = pending.pop()
        if task.id() in found:
            continue
        found[task.id()] = task
        pending.extend(reversed(_nested_tasks(task)))
    return list(found.values())


def _nested_tasks(task: ifcopenshell.entity_instance) -> list[ifcopenshell.entity_instance]:
    return [obj for rel in _nesting(task, "IsNestedBy", "IsDecomposedBy") for obj in rel.RelatedObjects
            if obj.is_a("IfcTask")]


def _parent_task(task: ifcopenshell.entity_instance) -> ifcopenshell.entity_instance | None:
    for rel in _nesting(task, "Nests", "Decomposes"):
        if rel.RelatingObject.is_a("IfcTask"):
            return rel.RelatingObject
    return None


def _nesting(task: ifcopenshell.entity_instance, inverse: str,
             ifc2x3_inverse: str) -> list[ifcopenshell.entity_instance]:
    """IfcRelNests of a task; IFC2X3 files reach them through the decomposition inverses."""
    if hasattr(task, inverse):
        return list(getattr(task, inverse) or [])
    return [rel for rel in getattr(task, ifc2x3_inverse) or [] if rel.is_a("IfcRelNests")]


def _task(entity: ifcopenshell.entity_instance, keys: set[str]) -> Task:
    parent = _parent_task(entity)
    task = Task(
        key=entity.GlobalId,
        identification=_identification(entity),
        name=entity.Name or "",
        parent=parent.GlobalId if parent is not None and parent.GlobalId in keys else None,
        products=tuple(dict.fromkeys(product.GlobalId for product in _products(entity))),
    )
    time = getattr(entity, "TaskTime", None)
    if time is None:
        return task
    try:
        return replace(
            task,
            start=_first_datetime(time, "ScheduleStart", "EarlyStart", "LateStart"),
            finish=_first_datetime(time, "ScheduleFinish", "EarlyFinish", "LateFinish"),
            duration=ifc_duration(time.ScheduleDuration),
        )
    except ValueError as error:
        raise WorkfaceError(f"task {describe(task)}: {error}") from None


def _identification(task: ifcopenshell.entity_instance) -> str:
    """Identification (IFC4 and later) or TaskId (IFC2X3); the GlobalId when neither is set."""
    return getattr(task, "Identification", None) or getattr(task, "TaskId", None) or task.GlobalId


def _products(task: ifcopenshell.entity_instance) -> list[ifcopenshell.entity_instance]:
    """Outputs (IfcRelAssignsToProduct) first, then products the task operates on (IfcRelAssignsToProcess)."""
    outputs = [rel.RelatingProduct for rel in task.HasAssignments or [] if rel.is_a("IfcRelAssignsToProduct")]
    operated = [obj for rel in task.OperatesOn or [] for obj in rel.RelatedObjects]
    return [product for product in outputs + operated if product.is_a("IfcProduct")]


def _link(rel: ifcopenshell.entity_instance) -> Link:
    try:
        lag = _lag(rel.TimeLag)
    except ValueError as error:
        raise WorkfaceError(f"sequence {rel.GlobalId}: time lag {error}") from None
    return Link(
        predecessor=rel.RelatingProcess.GlobalId,
        successor=rel.RelatedProcess.GlobalId,
        sequence_type=rel.SequenceType or "NOTDEFINED",
        lag=lag,
    )


def _lag(lag_time: ifcopenshell.entity_instance | None) -> datetime.timedelta | float:
    if isinstance(lag_time, (int, float)):
        # IFC2X3 stores the lag as an IfcTimeMeasure in seconds.
        return datetime.timedelta(seconds=lag_time)
    if lag_time is None or lag_time.LagValue is None:
        return datetime.timedelta()
    value = lag_time.LagValue
    if value.is_a("IfcRatioMeasure") or value.is_a("IfcNormalisedRatioMeasure"):
        return float(value.wrappedValue)
    return ifc_duration(value.wrappedValue) or datetime.timedelta()


def _first_datetime(task_time: ifcopenshell.entity_instance, *attributes: str) -> datetime.datetime | None:
    """The first of ``attributes`` that is set: schedules fill in either the scheduled or the early dates.

    Raises ValueError naming the attribute when its value is no ISO 8601 date-time.
    """
    for attribute in attributes:
        if value := getattr(task_time, attribute):
            try:
                return ifc_datetime(value)
            except ValueError:
                raise ValueError(f"{attribute} {value!r} is not an ISO 8601 date-time") from None
    return None


def ifc_datetime(value: str | None) -> datetime.datetime | None:
    """An IfcDateTime text as a datetime, or None when empty."""
    if not value:
        return None
    parsed = ifcopenshell.util.date.ifc2datetime(value)
    if not isinstance(parsed, datetime.datetime):
        parsed = datetime.datetime.combine(parsed, datetime.time())
    # Schedules mix zoned and local times; ordering compares wall-clock times.
    return parsed.replace(tzinfo=None)


def ifc_duration(value: str | None) -> datetime.timedelta | None:
    """An IfcDuration text (ISO 8601, ``P2DT4H``) as a timedelta, or None when empty."""
    if not value:
        return None
    try:
        parsed = ifcopenshell.util.date.ifc2datetime(value)
    except ValueError:
        raise ValueError(f"duration {value!r} is not an ISO 8601 duration") from None
    if isinstance(parsed, datetime.timedelta):
        return parsed
    # isodate.Duration keeps years and months apart; a month counts as 30 days here.
    return parsed.tdelta + datetime.timedelta(days=30 * float(parsed.months) + 365 * float(parsed.years))
