"""The task-graph evaluation on the sample house: random crew states, detected from synthetic clouds."""

import json
from pathlib import Path

import numpy as np
import pytest

from workface.core.detection.pipeline import DetectionParameters
from workface.core.detection.task_states import COMPLETE, IN_PROGRESS, NOT_STARTED
from workface.evaluation.task_states import (
    evaluate,
    house_rig,
    house_workload,
    parallel_state,
    state_rng,
    stereo_twins,
    true_states,
    write_documents,
)

#: Reading the house takes about 10 s, more than a fast test may.
pytestmark = pytest.mark.slow

HOUSE = Path(__file__).resolve().parents[1] / "sample_models" / "house.ifc"
#: A state of seed 0 where the crews are at points no prefix of the plan order explains.
STATES = (3,)


@pytest.fixture(scope="module")
def house():
    return house_workload(HOUSE)


def test_parallel_state_is_a_prefix_and_ready_half_tasks(house):
    elements, plan = house
    state = parallel_state(plan, elements, state_rng(0, 3))
    truth = true_states(plan, state.built_ids)
    assert {task_id for task_id, value in truth.items() if value == COMPLETE} == set(state.complete)
    assert {task_id for task_id, value in truth.items() if value == IN_PROGRESS} == set(state.half_built)
    for task_id in state.half_built:
        height = {element.id: element.centroid[2] for element in elements}
        ids = plan.task(task_id).element_ids
        built = [height[i] for i in ids if i in state.built_ids]
        missing = [height[i] for i in ids if i not in state.built_ids]
        assert max(built) <= min(missing)
    for task_id in state.complete:
        assert all(truth[p] == COMPLETE for p in plan.graph.predecessors(task_id))
    assert NOT_STARTED in truth.values()


def test_rig_has_a_twin_for_every_camera(house):
    elements, _ = house
    rig = house_rig(elements, ring_count=4, interior_heights=(0.5,))
    twins = stereo_twins(rig, baseline=0.25)
    # Two storeys of a ring and four inside corners, and a ring at the floor between them.
    assert len(rig.viewpoints) == 2 * (4 + 4) + 4 and len(twins.viewpoints) == 2 * len(rig.viewpoints)
    left, right = twins.viewpoints[0], twins.viewpoints[1]
    assert np.linalg.norm(left.eye - right.eye) == pytest.approx(0.25)
    assert np.allclose(left.target, right.target)


def test_task_graph_makes_no_mistake_where_the_linear_method_does(house, tmp_path):
    elements, _ = house
    parameters = DetectionParameters(pixel_stride=3, nearest_surface=True)
    document = evaluate(HOUSE, len(STATES), 0, 0, tmp_path, parameters, rig=house_rig(elements, ring_count=6),
                        indices=STATES, preset="test", workload=house)
    json_path, md_path = write_documents(document, "test", tmp_path)
    written = json.loads(json_path.read_text())
    assert [state["index"] for state in written["states"]] == list(STATES)
    for state in written["states"]:
        assert set(state["truth"]) == set(state["predicted"]) == set(written["task_names"])
        assert state["counts"]["graph_mistaken"] == [] and state["counts"]["out_of_sequence"] == 0
        assert state["counts"]["frontier_right"]
    assert written["totals"]["synthetic"]["linear_mistaken"] > 0
    assert "| **total**" in md_path.read_text()
