"""The schedule-independent leaf-task graph: link inheritance, derived starts and deterministic order."""

import datetime

import pytest

from workface.errors import WorkfaceError
from workface.ifc_tools.task_graph import (
    Link,
    Task,
    TaskSchedule,
    derived_starts,
    leaf_task_graph,
    natural_key,
    order_tasks,
)

DAY = datetime.timedelta(days=1)
MONDAY = datetime.datetime(2024, 1, 1, 8)


def task(key, parent=None, start=None, duration=None, products=(), name=None):
    return Task(key=key, identification=key, name=name or key, start=start, duration=duration, parent=parent,
                products=tuple(products))


def keys(tasks):
    return [t.key for t in tasks]


def test_natural_key_sorts_numbers_by_value():
    assert sorted(["T10", "T2", "T1", "A", "T2b"], key=natural_key) == ["A", "T1", "T2", "T2b", "T10"]


def test_only_leaves_are_nodes_and_summary_links_reach_every_leaf_pair():
    schedule = TaskSchedule(
        [task("S1"), task("a", "S1"), task("b", "S1"), task("S2"), task("c", "S2"), task("d", "S2")],
        [Link("S1", "S2")],
    )
    graph = leaf_task_graph(schedule)
    assert sorted(graph.nodes) == ["a", "b", "c", "d"]
    assert sorted(graph.edges) == [("a", "c"), ("a", "d"), ("b", "c"), ("b", "d")]


def test_products_of_a_summary_go_to_its_leaves():
    schedule = TaskSchedule([task("S", products=["wall"]), task("a", "S", products=["slab"]), task("b", "S")])
    graph = leaf_task_graph(schedule)
    assert graph.nodes["a"]["task"].products == ("slab", "wall")
    assert graph.nodes["b"]["task"].products == ("wall",)


def test_finish_finish_link_starts_the_successor_so_both_end_together():
    schedule = TaskSchedule(
        [task("long", duration=5 * DAY), task("short", duration=DAY), task("free", duration=DAY)],
        [Link("long", "short", "FINISH_FINISH")],
    )
    graph = leaf_task_graph(schedule)
    starts = derived_starts(graph)
    assert starts["short"] - starts["long"] == 4 * DAY
    assert keys(order_tasks(graph)) == ["free", "long", "short"]


def test_ratio_lag_is_a_fraction_of_the_predecessor_duration():
    schedule = TaskSchedule([task("a", start=MONDAY, duration=4 * DAY), task("b")],
                            [Link("a", "b", "FINISH_START", 0.5)])
    assert derived_starts(leaf_task_graph(schedule))["b"] == MONDAY + 6 * DAY


def test_dated_tasks_keep_their_dates_even_against_a_link():
    # The link still wins in the order: a successor never comes before its predecessor.
    schedule = TaskSchedule([task("a", start=MONDAY + DAY), task("b", start=MONDAY)], [Link("a", "b")])
    graph = leaf_task_graph(schedule)
    assert derived_starts(graph)["b"] == MONDAY
    assert keys(order_tasks(graph)) == ["a", "b"]


def test_cycle_through_summaries_names_the_leaf_tasks():
    schedule = TaskSchedule(
        [task("S"), task("a", "S", name="Formwork"), task("b", name="Pour")],
        [Link("S", "b"), Link("b", "a")],
    )
    with pytest.raises(WorkfaceError, match="cycle") as error:
        order_tasks(leaf_task_graph(schedule))
    assert "'Formwork'" in str(error.value) and "'Pour'" in str(error.value)


def test_links_to_unknown_tasks_are_ignored():
    schedule = TaskSchedule([task("a"), task("b")], [Link("a", "elsewhere"), Link("a", "b")])
    assert sorted(leaf_task_graph(schedule).edges) == [("a", "b")]
