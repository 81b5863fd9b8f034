"""The task states of the last detection in the scene: one row per task, a task's elements selected.

Detection judges every task of the plan's task graph (:mod:`workface.core.detection.task_states`).
:func:`task_rows` turns that verdict into the rows of the Tasks list; :func:`store_task_states`
keeps them in the scene (``workface.tasks``) and marks each element object with its task and
whether it was built out of sequence. Both are Blender properties, so undo and a saved .blend
keep them, as they keep the elements' probabilities. Selecting works from those marks.
"""

from collections.abc import Iterable
from dataclasses import dataclass

from workface.core.detection.task_states import (
    COMPLETE,
    IMPLIED,
    IN_PROGRESS,
    NOT_STARTED,
    NOT_VISIBLE,
    TASK_STATES,
    TaskStates,
)

from . import step_view

STATE_ICONS = {COMPLETE: "CHECKMARK", IN_PROGRESS: "SORTTIME", NOT_STARTED: "RADIOBUT_OFF", NOT_VISIBLE: "HIDE_ON"}
FRONTIER_ICON = "PLAY"
#: Where the task graph came from (``DetectionResult.task_graph_source``).
SCHEDULE, STEPS = "schedule", "steps"


@dataclass(frozen=True)
class TaskRow:
    """One line of the Tasks list.

    ``built_fraction`` is the detected share of the task's visible elements (1 when complete);
    ``frontier`` says the crews can work on the task now; ``start`` and ``finish`` are the scheduled
    dates (ISO), empty when the schedule has none.
    """

    id: str
    name: str
    identification: str
    state: str
    evidence: str
    built_fraction: float
    n_elements: int
    frontier: bool
    start: str = ""
    finish: str = ""


def task_rows(task_states: TaskStates) -> list[TaskRow]:
    """The rows of ``task_states``, in plan order."""
    frontier = set(task_states.frontier)
    return [TaskRow(id=state.task.id, name=state.task.name, identification=state.task.identification,
                    state=state.state, evidence=state.evidence, built_fraction=state.built_fraction,
                    n_elements=state.n_elements, frontier=state.task.id in frontier,
                    start=_iso_date(state.task.start), finish=_iso_date(state.task.finish))
            for state in task_states.states]


def _iso_date(moment) -> str:
    return moment.date().isoformat() if moment is not None else ""


def store_task_states(scene, objects_by_global_id: dict, task_states: TaskStates, source: str) -> None:
    """Keep ``task_states`` (from the ``source`` task graph) in ``scene`` and on the element objects."""
    props = scene.workface
    props.tasks.clear()
    for row in task_rows(task_states):
        item = props.tasks.add()
        item.id, item.name, item.identification = row.id, row.name, row.identification
        item.state, item.evidence, item.built_fraction = row.state, row.evidence, row.built_fraction
        item.element_count, item.frontier = row.n_elements, row.frontier
        item.start, item.finish = row.start, row.finish
    props.task_graph_source = source
    task_of = {element_id: state.task.id for state in task_states.states for element_id in state.task.element_ids}
    early = set(task_states.out_of_sequence)
    for global_id, obj in objects_by_global_id.items():
        obj.workface.task_id = task_of.get(global_id, "")
        obj.workface.out_of_sequence = global_id in early
    props.out_of_sequence_count = len(early)


def state_counts(states: Iterable[str]) -> dict[str, int]:
    """How many of ``states`` are in each task state, in the order of ``TASK_STATES``."""
    states = list(states)
    return {state: states.count(state) for state in TASK_STATES}


def shown_by_state(states: Iterable[str], wanted: set[str]) -> list[bool]:
    """Which rows the Tasks list's state filter keeps: those whose state is in ``wanted``."""
    return [state in wanted for state in states]


def task_label(name: str, identification: str) -> str:
    """The task's name, led by its identification unless the name already ends with it ("Step 5", "5")."""
    if not identification or name.split()[-1:] == [identification]:
        return name or identification
    return f"{identification} {name}" if name else identification


def row_detail(evidence: str, built_fraction: float) -> str:
    """``"40 %"``, ``"100 % implied"``: the built share beside the task's name; its icon gives the state."""
    text = f"{round(100 * built_fraction)} %"
    return f"{text} implied" if evidence == IMPLIED else text


def active_task(props):
    """The task item selected in the Tasks list, or None."""
    index = props.active_task_index
    return props.tasks[index] if 0 <= index < len(props.tasks) else None


def states_by_task(props) -> dict[str, str]:
    """Task id -> state, of the tasks kept in the scene."""
    return {item.id: item.state for item in props.tasks}


def select_task_elements(ifc, scene, view_layer, task_id: str) -> int:
    """Select exactly the element objects of task ``task_id``, one of them active; return how many."""
    return step_view.select_only(view_layer, [o for o in ifc.element_objects(scene) if o.workface.task_id == task_id])


def select_out_of_sequence(ifc, scene, view_layer) -> int:
    """Select exactly the elements detected ahead of their task's predecessors; return how many."""
    return step_view.select_only(view_layer, [o for o in ifc.element_objects(scene) if o.workface.out_of_sequence])
