"""The plan as a task graph: tasks that each build a set of elements, and precedence links between them.

A linear plan of steps is the special case of a chain: one task per step, each linked
finish-to-start to the next (:func:`chain_of_steps`). A 4D schedule gives a general graph, read
from IFC or MS Project by ``workface.ifc_tools`` and handed here as plain tasks and links.

Links keep the schedule's sequence type, which says what one task's state implies about the
other's (see :mod:`workface.core.detection.task_states`): ``FINISH_START`` (the default, and how
``NOTDEFINED`` and ``USERDEFINED`` are read), ``START_START``, ``FINISH_FINISH``, ``START_FINISH``.
"""

import datetime
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import networkx as nx

from workface.core.planned import PlannedElement
from workface.errors import WorkfaceError, listing

FINISH_START, START_START, FINISH_FINISH, START_FINISH = "FINISH_START", "START_START", "FINISH_FINISH", "START_FINISH"
#: Sequence types read as finish-to-start: the successor needs the predecessor finished before it starts.
FINISH_START_TYPES = frozenset({FINISH_START, "NOTDEFINED", "USERDEFINED"})


@dataclass(frozen=True)
class PlanTask:
    """One task of the plan.

    Attributes
    ----------
    id : str
        Unique id: the IfcTask GlobalId, or ``step-K`` for step K of a linear plan.
    name : str
    element_ids : tuple of str
        The elements the task builds (its outputs).
    identification : str
        What the planner calls the task (IFC Identification), ``""`` if none.
    start, finish : datetime.datetime or None
        Scheduled dates, when the schedule has them.
    """

    id: str
    name: str
    element_ids: tuple[str, ...]
    identification: str = ""
    start: datetime.datetime | None = None
    finish: datetime.datetime | None = None

    def describe(self) -> str:
        """How the task is named in messages: ``'Name' (Identification)``."""
        label = self.identification or self.id
        return f"'{self.name}' ({label})" if self.name else f"({label})"


@dataclass(frozen=True)
class TaskLink:
    """A precedence link ``predecessor -> successor`` (task ids) of one sequence type, with a lag in days."""

    predecessor: str
    successor: str
    sequence_type: str = FINISH_START
    lag_days: float = 0.0


@dataclass(frozen=True, eq=False)
class TaskPlan:
    """Tasks, their links and the plan order.

    Attributes
    ----------
    graph : networkx.DiGraph
        Nodes are task ids with the attribute ``task`` (a :class:`PlanTask`); an edge ``p -> s``
        carries ``sequence_type`` and ``lag_days``.
    order : tuple of str
        The tasks in plan order, a topological order of ``graph``: the linear plan that the
        paper's method evaluates, and the tie-break wherever the graph leaves the order free.
    """

    graph: nx.DiGraph
    order: tuple[str, ...]

    @property
    def tasks(self) -> list[PlanTask]:
        """The tasks in plan order."""
        return [self.graph.nodes[task_id]["task"] for task_id in self.order]

    def task(self, task_id: str) -> PlanTask:
        return self.graph.nodes[task_id]["task"]

    def task_of_element(self) -> dict[str, str]:
        """Element id -> id of the task that builds it."""
        return {element_id: task.id for task in self.tasks for element_id in task.element_ids}

    def predecessors(self, task_id: str, sequence_types: Iterable[str]) -> list[str]:
        """Predecessors of ``task_id`` linked by one of ``sequence_types``."""
        wanted = set(sequence_types)
        return [predecessor for predecessor, _, kind in self.graph.in_edges(task_id, data="sequence_type")
                if kind in wanted]

    def is_chain(self) -> bool:
        """Whether the plan is a linear sequence: every task linked finish-to-start to the next in plan order."""
        return all(self.graph.has_edge(first, second) and self.graph.edges[first, second]["sequence_type"]
                   in FINISH_START_TYPES for first, second in zip(self.order, self.order[1:]))


def task_plan(tasks: Sequence[PlanTask], links: Iterable[TaskLink]) -> TaskPlan:
    """The plan of ``tasks`` (in plan order) and ``links``.

    Raises
    ------
    WorkfaceError
        If a task builds nothing, an element is built by two tasks, a link names an unknown task,
        the links form a cycle, or the tasks' order breaks a link.
    """
    _check_tasks(tasks)
    graph = nx.DiGraph()
    for task in tasks:
        graph.add_node(task.id, task=task)
    for link in links:
        for end in (link.predecessor, link.successor):
            if end not in graph:
                raise WorkfaceError(f"a task link names the unknown task {end!r}")
        graph.add_edge(link.predecessor, link.successor, sequence_type=link.sequence_type,
                       lag_days=float(link.lag_days))
    _check_acyclic(graph)
    position = {task.id: index for index, task in enumerate(tasks)}
    late = [(p, s) for p, s in graph.edges if position[p] > position[s]]
    if late:
        p, s = late[0]
        raise WorkfaceError(f"the plan order puts {graph.nodes[s]['task'].describe()} before its predecessor "
                            f"{graph.nodes[p]['task'].describe()}")
    return TaskPlan(graph=graph, order=tuple(task.id for task in tasks))


def chain_of_steps(elements: Sequence[PlannedElement]) -> TaskPlan:
    """The linear plan of ``elements``' steps as a chain: task ``step-K`` builds step K's elements."""
    by_step: dict[int, list[str]] = {}
    for element in elements:
        by_step.setdefault(element.step, []).append(element.id)
    steps = sorted(by_step)
    tasks = [PlanTask(id=step_task_id(step), name=f"Step {step}", element_ids=tuple(by_step[step]),
                      identification=str(step)) for step in steps]
    links = [TaskLink(step_task_id(first), step_task_id(second)) for first, second in zip(steps, steps[1:])]
    return task_plan(tasks, links)


def step_task_id(step: int) -> str:
    """Id of the task of step ``step`` in a linear plan."""
    return f"step-{step}"


def _check_tasks(tasks: Sequence[PlanTask]) -> None:
    ids = [task.id for task in tasks]
    repeated = sorted({task_id for task_id in ids if ids.count(task_id) > 1})
    if repeated:
        raise WorkfaceError(f"task ids must be unique; repeated: {listing(repeated)}")
    empty = [task.describe() for task in tasks if not task.element_ids]
    if empty:
        raise WorkfaceError(f"{len(empty)} tasks build no element of the plan: {listing(empty)}; "
                            "assign their outputs or leave them out of the schedule")
    builders: dict[str, list[PlanTask]] = {}
    for task in tasks:
        for element_id in dict.fromkeys(task.element_ids):
            builders.setdefault(element_id, []).append(task)
    shared = [f"{element_id} in {' and '.join(task.describe() for task in owners)}"
              for element_id, owners in builders.items() if len(owners) > 1]
    if shared:
        raise WorkfaceError(f"{len(shared)} elements are built by more than one task: {listing(shared)}")


def _check_acyclic(graph: nx.DiGraph) -> None:
    try:
        cycle = nx.find_cycle(graph)
    except nx.NetworkXNoCycle:
        return
    names = [graph.nodes[predecessor]["task"].describe() for predecessor, _ in cycle]
    raise WorkfaceError("the task links form a cycle: " + " -> ".join([*names, names[0]]))
