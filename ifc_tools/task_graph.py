"""The schedule form shared by IFC 4D data and MS Project: a directed graph of leaf tasks.

A schedule is a tree of tasks (summary tasks group their children) plus precedence links.
Workface needs a linear order of the leaf tasks, the ones that build something. Links on a
summary task apply to every leaf below it, so they are expanded to leaf-to-leaf edges. The
leaves are then ordered with ``networkx.lexicographical_topological_sort``: no task comes
before a predecessor, and among the tasks that are free to go next the earliest start wins,
then the Identification, then the Name, so ties are deterministic.
"""

import datetime
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import networkx as nx

from workface.errors import WorkfaceError

# Where a schedule has no dates at all, derived starts are counted from this arbitrary day.
_UNDATED_ORIGIN = datetime.datetime(2000, 1, 3)
# A task without a known duration is taken to last one day, as in Workface's own schedules.
_DEFAULT_DURATION = datetime.timedelta(days=1)


@dataclass(frozen=True)
class Task:
    """One task of a schedule, summary or leaf.

    ``key`` is unique within the schedule (an IFC GlobalId, or an MS Project UID);
    ``identification`` is what a planner calls the task (IFC Identification, MS Project UID).
    ``products`` are the GlobalIds of the elements the task builds.
    """

    key: str
    identification: str
    name: str
    start: datetime.datetime | None = None
    finish: datetime.datetime | None = None
    duration: datetime.timedelta | None = None
    parent: str | None = None
    products: tuple[str, ...] = ()


@dataclass(frozen=True)
class Link:
    """A precedence link ``predecessor -> successor`` between two tasks (keys).

    ``lag`` is a duration, or a float: a fraction of the predecessor's duration (IFC ratio lags).
    """

    predecessor: str
    successor: str
    sequence_type: str = "FINISH_START"
    lag: datetime.timedelta | float = datetime.timedelta()


@dataclass
class TaskSchedule:
    """Tasks (in file order) and links, as read from IFC or MS Project."""

    tasks: list[Task]
    links: list[Link] = field(default_factory=list)

    def children(self) -> dict[str, list[str]]:
        """Task key -> keys of its direct children, in file order."""
        children: dict[str, list[str]] = {task.key: [] for task in self.tasks}
        for task in self.tasks:
            if task.parent is not None and task.parent in children:
                children[task.parent].append(task.key)
        return children


def leaf_task_graph(schedule: TaskSchedule) -> nx.DiGraph:
    """The directed graph of the leaf tasks of ``schedule``.

    Nodes are task keys with the attribute ``task`` (a :class:`Task`). An edge ``p -> s`` means
    ``p`` must come before ``s``; it carries ``sequence_type`` and ``lag``. A link whose ends
    are summary tasks becomes an edge from every leaf below the predecessor to every leaf
    below the successor. Products of a summary task are added to each leaf below it, so the
    first of those leaves in the order builds them.
    """
    children = schedule.children()
    by_key = {task.key: task for task in schedule.tasks}
    leaves_below = _leaves_below(schedule.tasks, children)

    graph = nx.DiGraph()
    for task in schedule.tasks:
        if children[task.key]:
            continue
        inherited = [product for ancestor in _ancestors(task, by_key) for product in ancestor.products]
        products = tuple(dict.fromkeys([*task.products, *inherited]))
        graph.add_node(task.key, task=replace(task, products=products))

    for link in schedule.links:
        if link.predecessor not in by_key or link.successor not in by_key:
            continue
        for predecessor in leaves_below[link.predecessor]:
            for successor in leaves_below[link.successor]:
                if predecessor != successor:
                    graph.add_edge(predecessor, successor, sequence_type=link.sequence_type, lag=link.lag)
    return graph


def order_tasks(graph: nx.DiGraph) -> list[Task]:
    """The leaf tasks of ``graph`` in plan order.

    Raises
    ------
    WorkfaceError
        If the links form a cycle; the message names the tasks in it.
    """
    raise_on_cycle(graph)
    starts = derived_starts(graph)
    tasks = nx.get_node_attributes(graph, "task")

    def sort_key(key: str):
        task = tasks[key]
        return (starts[key], natural_key(task.identification), natural_key(task.name), key)

    return [tasks[key] for key in nx.lexicographical_topological_sort(graph, key=sort_key)]


def raise_on_cycle(graph: nx.DiGraph) -> None:
    """Raise a :class:`WorkfaceError` naming the tasks of a cycle, if ``graph`` has one."""
    try:
        cycle = nx.find_cycle(graph)
    except nx.NetworkXNoCycle:
        return
    tasks = nx.get_node_attributes(graph, "task")
    names = [describe(tasks[predecessor]) for predecessor, _ in cycle]
    raise WorkfaceError("the task sequences form a cycle: " + " -> ".join([*names, names[0]]))


def derived_starts(graph: nx.DiGraph) -> dict[str, datetime.datetime]:
    """Start of each leaf task: its scheduled start, or else the earliest start its links allow.

    The forward pass works in elapsed time (no calendars): FINISH_START and USERDEFINED need the
    predecessor finished, START_START started, FINISH_FINISH and START_FINISH constrain the
    successor's finish. Tasks with no date and no predecessor start at the schedule's earliest date.
    """
    tasks = nx.get_node_attributes(graph, "task")
    known = [task.start for task in tasks.values() if task.start is not None]
    origin = min(known) if known else _UNDATED_ORIGIN
    starts: dict[str, datetime.datetime] = {}
    for key in nx.topological_sort(graph):
        task = tasks[key]
        if task.start is not None:
            starts[key] = task.start
            continue
        earliest = origin
        for predecessor, _, data in graph.in_edges(key, data=True):
            earliest = max(earliest, _earliest_start(starts[predecessor], tasks[predecessor], task, data))
        starts[key] = earliest
    return starts


def task_duration(task: Task) -> datetime.timedelta:
    """Scheduled duration, or finish - start, or one day when the schedule says nothing."""
    if task.duration is not None:
        return task.duration
    if task.start is not None and task.finish is not None:
        return task.finish - task.start
    return _DEFAULT_DURATION


def describe(task: Task) -> str:
    """How a task is named in messages: ``'Name' (Identification)``."""
    return f"'{task.name}' ({task.identification})" if task.name else f"({task.identification})"


def natural_key(text: str) -> tuple:
    """Sort key that puts 'T2' before 'T10'."""
    return tuple((0, int(part), "") if part.isdigit() else (1, 0, part)
                 for part in re.split(r"(\d+)", text or "") if part)


def _earliest_start(predecessor_start, predecessor: Task, successor: Task, edge: Mapping) -> datetime.datetime:
    predecessor_duration = task_duration(predecessor)
    lag = edge["lag"]
    if isinstance(lag, float):
        lag = predecessor_duration * lag
    predecessor_finish = predecessor_start + predecessor_duration
    successor_duration = task_duration(successor)
    sequence_type = edge["sequence_type"]
    if sequence_type == "START_START":
        return predecessor_start + lag
    if sequence_type == "FINISH_FINISH":
        return predecessor_finish + lag - successor_duration
    if sequence_type == "START_FINISH":
        return predecessor_start + lag - successor_duration
    return predecessor_finish + lag


def _ancestors(task: Task, by_key: Mapping[str, Task]) -> Iterable[Task]:
    seen = {task.key}
    while task.parent is not None and task.parent in by_key and task.parent not in seen:
        task = by_key[task.parent]
        seen.add(task.key)
        yield task


def _leaves_below(tasks: Sequence[Task], children: Mapping[str, list[str]]) -> dict[str, list[str]]:
    leaves: dict[str, list[str]] = {}

    def collect(key: str, path: frozenset) -> list[str]:
        if key in leaves:
            return leaves[key]
        if not children[key]:
            leaves[key] = [key]
            return leaves[key]
        if key in path:
            raise WorkfaceError(f"task {key} is nested inside itself")
        found = [leaf for child in children[key] for leaf in collect(child, path | {key})]
        leaves[key] = found
        return found

    for task in tasks:
        collect(task.key, frozenset())
    return leaves
