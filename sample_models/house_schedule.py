"""The house's 4D schedule: three crews working at the same time, written as an IFC work schedule.

The crews and the order each works in:

- the slab and lintel crew: the ground-floor slab, the lintels of each ground-floor facade, the
  first-floor slab, the first-floor lintels, the roof slab;
- the block crew: the inner leaf, storey by storey, lift 1 of the facades south, east, north and west,
  then lift 2 of each;
- the brick crew: the outer leaf in the same order.

Links (``IfcRelSequence``), besides FINISH_START between consecutive tasks of a crew:

- START_START with a lag of :data:`TIE_LAG_DAYS` working days (``IfcLagTime``) from each lift of a
  facade's inner leaf to the same lift of its outer leaf: the veneer is tied to the inner leaf, so
  the brick crew follows the block crew round the house;
- FINISH_START from lift 1 of both leaves of a facade to its lintels, and from the lintels to lift 2 of both;
- FINISH_START from the ground-floor slab to lift 1 of every ground-floor facade of both leaves, from
  lift 2 of every ground-floor inner leaf to the first-floor slab (it bears on the inner leaf), from
  that slab to lift 1 of every first-floor inner leaf, and from lift 2 of every first-floor leaf to the roof slab.

So while the block crew raises one facade, the brick crew can be on another and the slab and lintel
crew on a third: no chain of links joins them. Durations are whole working days from each crew's
output (:data:`BLOCKS_PER_DAY`, :data:`BRICKS_PER_DAY`); dates follow from the links and a
Monday-to-Friday calendar, computed by ``ifcopenshell.api.sequence`` as Bonsai does.

Tasks are numbered like a work breakdown structure: ``1`` the ground floor, ``1.2`` its block crew,
``1.2.3`` that crew's third task.
"""

import datetime
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import ifcopenshell
import ifcopenshell.api.control
import ifcopenshell.api.sequence
import networkx as nx

from workface.core.progress import ProgressCallback, report
from workface.ifc_tools.task_graph import natural_key
from workface.sample_models.house import FACADES, LIFTS, STOREYS, HouseLayout

SCHEDULE_NAME = "House schedule"
CREWS = ("Slab and lintel crew", "Block crew", "Brick crew")
BLOCKS_PER_DAY = 40
BRICKS_PER_DAY = 200
SLAB_DAYS = 3
LINTEL_DAYS = 1
TIE_LAG_DAYS = 2
WORKING_WEEKDAYS = (1, 2, 3, 4, 5)  # IfcRecurrencePattern counts Monday as 1
LIFT_NAMES = {1: "up to the lintels", 2: "above the lintels"}


@dataclass(frozen=True)
class HouseTask:
    """One task of the schedule; leaf tasks build ``products`` (element names) in ``days`` working days."""

    identification: str
    name: str
    parent: str | None = None
    days: int = 0
    products: tuple[str, ...] = ()


@dataclass(frozen=True)
class HouseLink:
    """A precedence link between two tasks (identifications), with a lag in working days."""

    predecessor: str
    successor: str
    sequence_type: str = "FINISH_START"
    lag_days: int = 0


def house_schedule(layout: HouseLayout) -> tuple[list[HouseTask], list[HouseLink]]:
    """The tasks (summary tasks before their children) and links of the three crews building ``layout``."""
    tasks: list[HouseTask] = []
    ids: dict[tuple, str] = {}
    crew_order: dict[str, list[str]] = {crew: [] for crew in CREWS}
    for storey, storey_name in enumerate(STOREYS):
        storey_id = str(storey + 1)
        tasks.append(HouseTask(storey_id, storey_name))
        for crew_number, (crew, packages) in enumerate(zip(CREWS, _crew_packages(layout, storey)), start=1):
            crew_id = f"{storey_id}.{crew_number}"
            tasks.append(HouseTask(crew_id, crew, storey_id))
            for number, (key, name, days, products) in enumerate(packages, start=1):
                ids[key] = f"{crew_id}.{number}"
                crew_order[crew].append(ids[key])
                tasks.append(HouseTask(ids[key], name, crew_id, days, products))
    return tasks, _links(crew_order, ids)


# A work package: (key the links refer to, task name, working days, names of the elements it builds).
Package = tuple[tuple, str, int, tuple[str, ...]]


def _crew_packages(layout: HouseLayout, storey: int) -> list[list[Package]]:
    """Per crew (in :data:`CREWS` order), its work on ``storey`` in working order."""
    return [_slab_and_lintel_packages(layout, storey), _leaf_packages(layout, storey, "inner", BLOCKS_PER_DAY),
            _leaf_packages(layout, storey, "outer", BRICKS_PER_DAY)]


def _slab_and_lintel_packages(layout: HouseLayout, storey: int) -> list[Package]:
    """The storey's floor slab, the lintels facade by facade, and on the top storey the roof slab."""
    slab = layout.slabs[storey]
    packages = [(("slab", storey), slab.name, SLAB_DAYS, (slab.name,))]
    for facade, side in FACADES.items():
        lintels = layout.lintels.get((storey, facade), [])
        if lintels:
            packages.append((("lintels", storey, facade), f"{STOREYS[storey]}, {side}, lintels", LINTEL_DAYS,
                             tuple(box.name for box in lintels)))
    if storey == len(STOREYS) - 1:
        roof = layout.slabs[-1]
        packages.append((("roof",), roof.name, SLAB_DAYS, (roof.name,)))
    return packages


def _leaf_packages(layout: HouseLayout, storey: int, leaf: str, units_per_day: int) -> list[Package]:
    """One leaf of the storey: lift 1 of every facade, then lift 2 of every facade."""
    packages = []
    for lift in LIFTS:
        for facade, side in FACADES.items():
            units = layout.units[(storey, leaf, facade, lift)]
            packages.append(((leaf, storey, facade, lift), f"{STOREYS[storey]}, {side}, {leaf} leaf {LIFT_NAMES[lift]}",
                             math.ceil(len(units) / units_per_day), tuple(unit.name for unit in units)))
    return packages


def _links(crew_order: Mapping[str, list[str]], ids: Mapping[tuple, str]) -> list[HouseLink]:
    """Crew order, ties, lintels and slab supports, as described in the module docstring."""
    links = [HouseLink(first, second) for order in crew_order.values() for first, second in zip(order, order[1:])]
    last = len(STOREYS) - 1
    for storey in range(len(STOREYS)):
        for facade in FACADES:
            for lift in LIFTS:
                links.append(HouseLink(ids["inner", storey, facade, lift], ids["outer", storey, facade, lift],
                                       "START_START", TIE_LAG_DAYS))
            lintels = ids.get(("lintels", storey, facade))
            if lintels:
                links += [HouseLink(ids[leaf, storey, facade, 1], lintels) for leaf in ("inner", "outer")]
                links += [HouseLink(lintels, ids[leaf, storey, facade, 2]) for leaf in ("inner", "outer")]
            if storey == 0:
                links += [HouseLink(ids["slab", 0], ids[leaf, 0, facade, 1]) for leaf in ("inner", "outer")]
            else:
                links.append(HouseLink(ids["inner", storey - 1, facade, 2], ids["slab", storey]))
                links.append(HouseLink(ids["slab", storey], ids["inner", storey, facade, 1]))
            if storey == last:
                links += [HouseLink(ids[leaf, last, facade, 2], ids["roof",]) for leaf in ("inner", "outer")]
    return links


def write_house_schedule(
    model: ifcopenshell.file,
    tasks: Sequence[HouseTask],
    links: Sequence[HouseLink],
    elements: Mapping[str, ifcopenshell.entity_instance],
    start: datetime.date,
    progress: ProgressCallback | None = None,
) -> ifcopenshell.entity_instance:
    """Write the schedule into ``model``: tasks nested by ``IfcRelNests``, outputs, sequences and task times.

    ``elements`` maps product names to the model's elements. Leaf tasks start on ``start`` or as soon
    as their links allow; summary tasks span their children. Returns the ``IfcWorkSchedule``.
    """
    schedule = ifcopenshell.api.sequence.add_work_schedule(
        model, name=SCHEDULE_NAME, predefined_type="PLANNED",
        start_time=datetime.datetime.combine(start, datetime.time(9)),
    )
    entities: dict[str, ifcopenshell.entity_instance] = {}
    for number, task in enumerate(tasks):
        parent = {"parent_task": entities[task.parent]} if task.parent else {"work_schedule": schedule}
        entities[task.identification] = ifcopenshell.api.sequence.add_task(
            model, name=task.name, identification=task.identification, predefined_type="CONSTRUCTION", **parent
        )
        for product in task.products:
            ifcopenshell.api.sequence.assign_product(model, relating_product=elements[product],
                                                     related_object=entities[task.identification])
        report(progress, 0.8 * (number + 1) / len(tasks), "writing tasks and their outputs")
    # The calendar must be in place before task times, since editing a time reschedules with it.
    ifcopenshell.api.control.assign_control(model, relating_control=_working_week(model),
                                            related_objects=list(entities.values()))
    for link in links:
        sequence = ifcopenshell.api.sequence.assign_sequence(
            model, relating_process=entities[link.predecessor], related_process=entities[link.successor],
            sequence_type=link.sequence_type,
        )
        if link.lag_days:
            ifcopenshell.api.sequence.assign_lag_time(model, rel_sequence=sequence, lag_value=f"P{link.lag_days}D")
    report(progress, 0.85, "linking tasks")
    _schedule_leaves(model, tasks, links, entities, start)
    _span_summaries(model, tasks, entities)
    report(progress, 1.0, "task times")
    return schedule


def _working_week(model: ifcopenshell.file) -> ifcopenshell.entity_instance:
    calendar = ifcopenshell.api.sequence.add_work_calendar(model, name=f"{SCHEDULE_NAME} working week",
                                                           predefined_type="FIRSTSHIFT")
    work_time = ifcopenshell.api.sequence.add_work_time(model, work_calendar=calendar, time_type="WorkingTimes")
    pattern = ifcopenshell.api.sequence.assign_recurrence_pattern(model, parent=work_time, recurrence_type="WEEKLY")
    ifcopenshell.api.sequence.edit_recurrence_pattern(
        model, recurrence_pattern=pattern, attributes={"WeekdayComponent": list(WORKING_WEEKDAYS)}
    )
    return calendar


def _schedule_leaves(model: ifcopenshell.file, tasks: Sequence[HouseTask], links: Sequence[HouseLink],
                     entities: Mapping[str, ifcopenshell.entity_instance], start: datetime.date) -> None:
    """Task times of the leaf tasks, predecessors first, so that ifcopenshell moves each to its earliest start."""
    graph = nx.DiGraph()
    graph.add_nodes_from(task.identification for task in tasks if task.days)
    graph.add_edges_from((link.predecessor, link.successor) for link in links)
    days = {task.identification: task.days for task in tasks}
    for identification in nx.lexicographical_topological_sort(graph, key=natural_key):
        task_time = ifcopenshell.api.sequence.add_task_time(model, task=entities[identification])
        ifcopenshell.api.sequence.edit_task_time(model, task_time=task_time, attributes={
            "ScheduleStart": start.isoformat(), "ScheduleDuration": f"P{days[identification]}D",
            "DurationType": "WORKTIME",
        })


def _span_summaries(model: ifcopenshell.file, tasks: Sequence[HouseTask],
                    entities: Mapping[str, ifcopenshell.entity_instance]) -> None:
    """Task times of the summary tasks, from the first start to the last finish below each (children first)."""
    for task in reversed(tasks):
        if task.days:
            continue
        children = [entities[child.identification].TaskTime for child in tasks if child.parent == task.identification]
        task_time = ifcopenshell.api.sequence.add_task_time(model, task=entities[task.identification])
        ifcopenshell.api.sequence.edit_task_time(model, task_time=task_time, attributes={
            "ScheduleStart": min(child.ScheduleStart for child in children),
            "ScheduleFinish": max(child.ScheduleFinish for child in children),
            "DurationType": "WORKTIME",
        })
