"""The Plan panel's list of steps (``WORKFACE_UL_steps``): one row per step with its count and materials, and
the schedule's task and dates for the step when the IFC's work schedule has them.

A UI list shows a collection property, and a panel may not write one while it draws, so the
rows are a copy of the tags, made again by whatever changes the tags (opening, tagging, deriving
the plan, undo): :func:`refresh`.
"""

from dataclasses import dataclass

from workface.errors import WorkfaceError

from . import step_view, tagging


@dataclass(frozen=True)
class StepTask:
    """The schedule's tasks that build exactly one step: the first one's name, how many, their dates (ISO)."""

    name: str
    count: int
    start: str
    finish: str


def step_tasks(model, step_of_element: dict[str, int]) -> dict[int, StepTask]:
    """Step -> the leaf tasks of ``model``'s work schedules whose elements all have that step.

    ``step_of_element`` maps GlobalIds to steps. Empty when the model has no schedule.
    """
    from workface.ifc_tools.schedule_graph import read_ifc_schedule

    try:
        schedule = read_ifc_schedule(model)
    except WorkfaceError:
        return {}
    by_step: dict[int, list] = {}
    for task in schedule.tasks:
        steps = {step_of_element.get(global_id, 0) for global_id in task.products}
        if len(steps) == 1 and 0 not in steps:
            by_step.setdefault(steps.pop(), []).append(task)
    return {step: StepTask(name=tasks[0].name, count=len(tasks),
                           start=_iso_day(min, [t.start for t in tasks if t.start]),
                           finish=_iso_day(max, [t.finish for t in tasks if t.finish]))
            for step, tasks in by_step.items()}


def _iso_day(pick, moments: list) -> str:
    """The ISO date of ``pick(moments)`` (min or max), empty when there are none."""
    return pick(moments).date().isoformat() if moments else ""


def refresh(ifc, scene) -> int:
    """Rebuild ``scene.workface.steps`` from the element objects' tags; return the number of steps."""
    props = scene.workface
    objects = ifc.element_objects(scene)
    summary = tagging.summarize(objects)
    model = ifc.get(scene)
    tasks = step_tasks(model, {o.workface.global_id: o.workface.step for o in objects}) if model is not None else {}
    props.steps.clear()
    for step in sorted(summary.by_step):
        item = props.steps.add()
        item.step = step
        item.count = summary.by_step[step]
        item.materials = summary.materials_line(step)
        task = tasks.get(step)
        if task is not None:
            item.task_name = task.name if task.count == 1 else f"{task.name} (+{task.count - 1})"
            item.start, item.finish = task.start, task.finish
        # The list's name filter matches this: a step number or a material finds its rows.
        item.name = f"{step} {item.materials}"
    props.untagged_count = summary.untagged
    if props.active_step_index >= len(props.steps):
        props.active_step_index = max(len(props.steps) - 1, 0)
    return len(props.steps)


def select_active_step(ifc, scene, view_layer) -> int:
    """Select the elements of the step chosen in the list; return how many."""
    props = scene.workface
    if not 0 <= props.active_step_index < len(props.steps):
        return 0
    return step_view.select_step(ifc, scene, view_layer, props.steps[props.active_step_index].step)
