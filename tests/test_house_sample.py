"""The house sample: a two-storey masonry house that three crews build in parallel, planned by its 4D schedule."""

import datetime
import itertools
import subprocess
import sys
from collections import Counter

import ifcopenshell
import ifcopenshell.util.element
import ifcopenshell.validate
import networkx as nx
import numpy as np
import pytest
import trimesh
from test_sample_models import overlapping_pairs

from workface.cli import main
from workface.errors import WorkfaceError
from workface.ifc_tools.elements import load_elements, physical_elements
from workface.ifc_tools.plan_from_schedule import derive_schedule_plan
from workface.ifc_tools.schedule_graph import ifc_task_graph
from workface.ifc_tools.tags import get_step
from workface.sample_models import SAMPLE_FILES
from workface.sample_models.bond import cut_opening, straight_wall
from workface.sample_models.units import BRICK, HALF_BRICK, MORTAR_JOINT

HOUSE_FILE = SAMPLE_FILES["house"]
CREWS = ("Slab and lintel crew", "Block crew", "Brick crew")
LEVEL_TOLERANCE = 1e-4
CONTACT_AREA = 1e-4


@pytest.fixture(scope="module")
def house():
    return ifcopenshell.open(str(HOUSE_FILE))


@pytest.fixture(scope="module")
def leaf_graph(house):
    return ifc_task_graph(house)


@pytest.fixture(scope="module")
def crew_of(house):
    """Leaf task GlobalId -> name of the summary task above it (its crew)."""
    return {task.GlobalId: task.Nests[0].RelatingObject.Name for task in house.by_type("IfcTask")
            if not task.IsNestedBy}


def test_house_has_at_least_1500_units_and_at_most_3000_elements(house):
    elements = physical_elements(house)
    classes = Counter(element.is_a() for element in elements)
    assert classes["IfcBuildingElementPart"] >= 1500
    assert len(elements) <= 3000
    assert classes["IfcSlab"] == 3
    lintels = [element for element in elements if element.is_a("IfcBeam")]
    assert lintels and all(lintel.PredefinedType == "LINTEL" for lintel in lintels)


def test_every_element_has_a_material_and_a_unique_global_id(house):
    elements = physical_elements(house)
    assert all(ifcopenshell.util.element.get_material(element) is not None for element in elements)
    assert len({element.GlobalId for element in elements}) == len(elements)


def test_both_storeys_hold_their_masonry_and_slabs(house):
    contained = {storey.Name: Counter(element.is_a() for rel in storey.ContainsElements
                                      for element in rel.RelatedElements)
                 for storey in house.by_type("IfcBuildingStorey")}
    assert set(contained) == {"Ground floor", "First floor"}
    for counts in contained.values():
        assert counts["IfcBuildingElementPart"] > 1000 and counts["IfcSlab"] >= 1 and counts["IfcBeam"] >= 1
    elevations = sorted(storey.Elevation for storey in house.by_type("IfcBuildingStorey"))
    assert elevations[0] == 0.0 and 2.5 <= elevations[1] <= 2.7


def test_schedule_has_at_least_24_leaf_tasks_grouped_by_storey_and_crew(house, leaf_graph, crew_of):
    (schedule,) = house.by_type("IfcWorkSchedule")
    assert schedule.Name == "House schedule"
    assert leaf_graph.number_of_nodes() >= 24
    assert set(crew_of.values()) == set(CREWS)
    storeys = {task.Nests[0].RelatingObject.Nests[0].RelatingObject.Name for task in house.by_type("IfcTask")
               if not task.IsNestedBy}
    assert storeys == {"Ground floor", "First floor"}


def test_schedule_is_acyclic(leaf_graph):
    assert nx.is_directed_acyclic_graph(leaf_graph)


def test_three_crews_work_in_parallel(leaf_graph, crew_of):
    reach = {task: nx.descendants(leaf_graph, task) for task in leaf_graph}

    def independent(first, second):
        return second not in reach[first] and first not in reach[second]

    by_crew = [[task for task in leaf_graph if crew_of[task] == crew] for crew in CREWS]
    parallel = [triple for triple in itertools.product(*by_crew)
                if all(independent(a, b) for a, b in itertools.combinations(triple, 2))]
    assert parallel


def test_each_crew_works_finish_to_start_and_the_brick_crew_starts_two_days_after_the_block_crew(
        leaf_graph, crew_of):
    tasks = leaf_graph.nodes(data="task")
    types = Counter(data["sequence_type"] for *_, data in leaf_graph.edges(data=True))
    assert types["FINISH_START"] > 0 and types["START_START"] > 0
    assert set(types) == {"FINISH_START", "START_START"}
    for predecessor, successor, data in leaf_graph.edges(data=True):
        if data["sequence_type"] == "START_START":
            assert (crew_of[predecessor], crew_of[successor]) == ("Block crew", "Brick crew")
            assert data["lag"] == datetime.timedelta(days=2)
            assert tasks[predecessor].name.replace("inner", "outer") == tasks[successor].name
    for crew in CREWS:
        own_work = leaf_graph.subgraph(task for task in leaf_graph if crew_of[task] == crew)
        assert {data["sequence_type"] for *_, data in own_work.edges(data=True)} == {"FINISH_START"}
        assert len(nx.dag_longest_path(own_work)) == own_work.number_of_nodes()


def test_leaf_tasks_have_dates_that_keep_their_links(leaf_graph):
    tasks = dict(leaf_graph.nodes(data="task"))
    assert all(task.start and task.finish and task.duration for task in tasks.values())
    for predecessor, successor, data in leaf_graph.edges(data=True):
        if data["sequence_type"] == "FINISH_START":
            assert tasks[successor].start > tasks[predecessor].finish
        else:
            lag_end = np.busday_offset(np.datetime64(tasks[predecessor].start.date()), data["lag"].days)
            assert tasks[successor].start.date() >= lag_end.item()


def test_every_element_is_the_output_of_exactly_one_leaf_task(house, leaf_graph):
    outputs = Counter(product for _, task in leaf_graph.nodes(data="task") for product in task.products)
    summary_outputs = [rel for task in house.by_type("IfcTask") if task.IsNestedBy for rel in task.HasAssignments
                       if rel.is_a("IfcRelAssignsToProduct")]
    assert summary_outputs == []
    assert outputs == Counter(element.GlobalId for element in physical_elements(house))


def test_plan_steps_are_the_plan_derived_from_the_schedule(house):
    plan, _ = derive_schedule_plan(house)
    assert {element.GlobalId: get_step(element) for element in physical_elements(house)} == plan.steps
    assert plan.step_count >= 24


@pytest.mark.slow
def test_regeneration_reproduces_the_committed_file(tmp_path):
    # A fresh process, as a user runs it (see test_sample_models).
    regenerated = tmp_path / "house.ifc"
    subprocess.run([sys.executable, "-m", "workface", "sample", "house", "-o", str(regenerated)],
                   check=True, capture_output=True)
    assert regenerated.read_bytes() == HOUSE_FILE.read_bytes(), "regenerate with: workface sample house -o house.ifc"


@pytest.mark.slow
def test_committed_house_passes_ifcopenshell_validate(house):
    logger = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(house, logger, express_rules=True)
    assert logger.statements == []


@pytest.fixture(scope="module")
def house_elements():
    return load_elements(HOUSE_FILE)


@pytest.mark.slow
def test_house_stands_on_the_ground_and_keeps_its_surface_tractable(house_elements):
    assert house_elements.without_geometry == []
    assert house_elements.bbox[0] == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    assert sum(trimesh.Trimesh(element.vertices, element.faces).area for element in house_elements) < 450


@pytest.mark.slow
def test_no_two_elements_overlap(house_elements):
    assert overlapping_pairs(house_elements) == []


@pytest.mark.slow
def test_every_element_rests_on_the_ground_or_on_elements_of_the_same_or_an_earlier_step(house_elements):
    boxes = np.array([element.bbox for element in house_elements])
    steps = np.array([element.step for element in house_elements])
    unsupported = []
    for number, element in enumerate(house_elements):
        low, high = boxes[number]
        if abs(low[2]) < LEVEL_TOLERANCE:
            continue
        overlap = np.minimum(high[:2], boxes[:, 1, :2]) - np.maximum(low[:2], boxes[:, 0, :2])
        bearing = ((np.abs(low[2] - boxes[:, 1, 2] - MORTAR_JOINT) < LEVEL_TOLERANCE)
                   & np.all(overlap > 0, axis=1) & (overlap.prod(axis=1) >= CONTACT_AREA) & (steps <= element.step))
        if not bearing.any():
            unsupported.append(element.name)
    assert unsupported == []


def test_cutting_an_opening_closes_the_jambs_with_half_units():
    course = straight_wall(BRICK, HALF_BRICK, (0.0, 0.0), "x", modules=6, courses=1)[0]
    module = BRICK.nominal_length
    cut = cut_opening(course, 1.5 * module, 4.5 * module, HALF_BRICK)
    assert [placement.unit for placement in cut] == [BRICK, HALF_BRICK, HALF_BRICK, BRICK]
    assert [placement.index for placement in cut] == [1, 2, 3, 4]
    assert cut[1].bounds[1, 0] == pytest.approx(1.5 * module - MORTAR_JOINT)
    assert cut[2].bounds[0, 0] == pytest.approx(4.5 * module)


def test_an_opening_edge_off_the_middle_of_a_unit_is_refused():
    course = straight_wall(BRICK, HALF_BRICK, (0.0, 0.0), "x", modules=6, courses=1)[0]
    with pytest.raises(WorkfaceError, match="middle"):
        cut_opening(course, 1.25 * BRICK.nominal_length, 4.0 * BRICK.nominal_length, HALF_BRICK)


def test_house_has_a_fixed_size(tmp_path, capsys):
    assert main(["sample", "house", "--elements", "5", "-o", str(tmp_path / "x.ifc")]) == 2
    assert "only applies to the site sample" in capsys.readouterr().err
    assert not (tmp_path / "x.ifc").exists()
