"""The fast engine fills the same board as the paper's per-step transcription, and finds the current step."""

import dataclasses

import numpy as np
import pytest
from detection_scenes import box, random_scene, wall_courses, work_face_scene
from paper_transcription import transcribe_board

from workface.core.cameras.camera import Camera, cam_from_world_look_at
from workface.core.detection.pipeline import BLOCKED, EMPTY, NOT_IN_GRID, OCCUPIED, DetectionParameters, detect_progress
from workface.core.detection.plan_traversal import complete_columns, implied_columns, plan_order_fit, traverse_plan
from workface.core.detection.surface_sampling import sample_meshes
from workface.core.planned import PlannedElement
from workface.errors import WorkfaceError


@pytest.mark.parametrize("seed", range(5))
def test_fast_board_equals_the_per_step_transcription(seed):
    elements, cameras, cloud, parameters = random_scene(seed)
    board = detect_progress(elements, cameras, cloud, parameters)
    literal = transcribe_board(elements, cameras, cloud, parameters)
    assert literal.differences(board) == []


def test_the_random_scenes_exercise_every_label_and_shared_voxels():
    labels, shared = set(), 0
    for seed in range(5):
        elements, cameras, cloud, parameters = random_scene(seed)
        board = detect_progress(elements, cameras, cloud, parameters)
        labels |= {int(label) for step in board.steps for label in np.unique(board.labels_at_step(int(step)))}
        shared += len(board.owner_voxel) - len(board.voxel_centres)
    assert labels == {NOT_IN_GRID, EMPTY, BLOCKED, OCCUPIED}
    assert shared > 0


def test_a_point_in_a_face_neighbour_outside_v_k_makes_a_voxel_occupied():
    size = 0.1
    first = box("first", (0.02, 0.02, 0.02), (0.08, 0.08, 0.08), 1)
    second = box("second", (0.12, 0.02, 0.02), (0.18, 0.08, 0.08), 2)
    cam_from_world = cam_from_world_look_at(np.array([0.1, -1.0, 0.05]), np.array([0.1, 0.05, 0.05]))
    camera = Camera("i", "PINHOLE", 200, 100, np.array([150.0, 150.0, 100.0, 50.0]), cam_from_world)
    cloud = np.array([[0.15, 0.05, 0.05]])  # inside the second element's cell only
    parameters = DetectionParameters(voxel_size=size, density=2000.0, bounds=np.array([[0, 0, 0], [0.3, 0.3, 0.3]]))
    board = detect_progress([first, second], [camera], cloud, parameters)
    first_voxel = int(np.argmin(np.linalg.norm(board.voxel_centres - [0.05, 0.05, 0.05], axis=1)))
    assert board.labels_at_step(1)[first_voxel] == OCCUPIED  # the neighbour is not in V_1
    assert board.labels_at_step(2)[first_voxel] == EMPTY  # now it is part of V_2
    assert board.probability[0].tolist() == [1.0, 0.0]


def test_fast_board_equals_the_transcription_with_a_pixel_stride():
    elements, cameras, cloud, parameters = random_scene(2)
    parameters = DetectionParameters(voxel_size=0.04, density=1500.0, max_distance=2.6, pixel_stride=2)
    board = detect_progress(elements, cameras, cloud, parameters)
    assert transcribe_board(elements, cameras, cloud, parameters).differences(board) == []


def test_fast_board_equals_the_transcription_within_bounds():
    elements, cameras, cloud, parameters = random_scene(7)
    parameters = DetectionParameters(voxel_size=0.04, density=1500.0, max_distance=3.0,
                                     bounds=np.array([[0.05, -0.1, 0.0], [0.7, 0.6, 0.2]]))
    board = detect_progress(elements, cameras, cloud, parameters)
    literal = transcribe_board(elements, cameras, cloud, parameters)
    assert literal.differences(board) == []
    assert "occluder" in board.excluded_ids


def brick_ring_scene(built_through):
    """Two facing walls seen by two cameras; the as-built cloud is the elements up to a step."""
    elements = wall_courses((0.0, 0.0, 0.0), 1.0, 6) + wall_courses((0.0, 0.9, 0.0), 1.0, 6, first_step=7, prefix="b")
    cameras = []
    for eye in ((0.5, -1.6, 1.2), (0.5, 2.5, 1.2)):
        cam_from_world = cam_from_world_look_at(np.array(eye), np.array([0.5, 0.45, 0.15]))
        cameras.append(Camera("i", "PINHOLE", 160, 120, np.array([120.0, 120.0, 80.0, 60.0]), cam_from_world))
    built = [(e.vertices, e.faces) for e in elements if e.step <= built_through]
    cloud = sample_meshes(built, 8000.0)[0] if built else np.zeros((0, 3))
    return elements, cameras, cloud


@pytest.mark.parametrize("built_through", [0, 3, 6, 9, 12])
def test_current_step_follows_the_built_steps(built_through):
    elements, cameras, cloud = brick_ring_scene(built_through)
    board = detect_progress(elements, cameras, cloud, DetectionParameters(voxel_size=0.03, density=3000.0))
    assert board.last_completed_step == built_through
    assert board.current_step == built_through + 1


def test_probability_is_nan_before_an_element_is_placed_and_detection_follows_the_threshold():
    elements, cameras, cloud = brick_ring_scene(4)
    board = detect_progress(elements, cameras, cloud, DetectionParameters(voxel_size=0.03, density=3000.0))
    column = np.searchsorted(board.steps, board.element_steps)
    not_placed = column[:, None] > np.arange(len(board.steps))[None, :]
    assert np.all(np.isnan(board.probability[not_placed]))
    assert np.array_equal(board.detected, np.nan_to_num(board.probability, nan=-1.0) > 0.25)
    total = board.occupied + board.empty
    seen = total > 0
    assert np.allclose(board.probability[seen], board.occupied[seen] / total[seen])


def test_voxels_beyond_the_distance_threshold_are_blocked():
    elements, cameras, cloud = brick_ring_scene(12)
    board = detect_progress(elements, cameras, cloud, DetectionParameters(voxel_size=0.03, density=3000.0,
                                                                          max_distance=0.5))
    labels = board.labels_at_step(12)
    assert set(np.unique(labels).tolist()) == {BLOCKED}
    assert np.all(np.isnan(board.probability))
    assert board.last_completed_step == 0 and board.current_step == 1


def test_a_plan_without_elements_is_an_error():
    with pytest.raises(WorkfaceError, match="no elements"):
        detect_progress([], [], np.zeros((0, 3)))


def test_nan_points_in_the_cloud_are_an_error():
    elements, cameras, cloud = brick_ring_scene(3)
    cloud[0] = np.nan
    with pytest.raises(WorkfaceError, match="NaN"):
        detect_progress(elements, cameras, cloud, DetectionParameters(voxel_size=0.03, density=3000.0))


def test_parameters_reject_nonsense_and_round_trip_to_a_dict():
    with pytest.raises(WorkfaceError):
        DetectionParameters(voxel_size=0.0)
    with pytest.raises(WorkfaceError):
        DetectionParameters(min_distance=5.0, max_distance=4.0)
    with pytest.raises(WorkfaceError):
        DetectionParameters(bounds=np.array([[0, 0, 0], [1, -1, 1]]))
    parameters = DetectionParameters(bounds=[[0, 0, 0], [1, 2, 3]])
    assert parameters.to_dict() == {"voxel_size": 0.0254, "density": 15500.0, "threshold": 0.25,
                                    "max_distance": 4.0, "min_distance": 0.0,
                                    "bounds": [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]], "pixel_stride": 1,
                                    "occlusion_aware": False, "nearest_surface": False,
                                    "implied_unseen_steps": True, "max_distance_from_cameras": False}


def test_the_board_reports_progress_and_owners_per_step():
    elements, cameras, cloud = brick_ring_scene(6)
    calls = []
    board = detect_progress(elements, cameras, cloud, DetectionParameters(voxel_size=0.03, density=3000.0),
                            progress=lambda fraction, stage: calls.append(fraction))
    assert calls[0] == 0.0 and calls[-1] == 1.0 and calls == sorted(calls)
    assert np.all(board.labels_at_step(0) == NOT_IN_GRID)
    assert np.array_equal(board.labels_at_step(99), board.labels_at_step(12))
    owners = board.owners_at_step(1)
    assert set(np.unique(owners[owners >= 0]).tolist()) <= set(np.flatnonzero(board.element_steps == 1).tolist())
    assert np.array_equal(owners >= 0, board.labels_at_step(1) != NOT_IN_GRID)


def test_a_planned_element_checks_its_mesh_and_has_a_workface_point():
    element = box("e", (0.0, 0.0, 0.0), (0.2, 0.1, 0.06), 3)
    assert np.allclose(element.centroid, [0.1, 0.05, 0.03])
    with pytest.raises(WorkfaceError, match="out of range"):
        PlannedElement("e", "e", "brick", 1, element.vertices, element.faces + 8)


def test_the_traversal_goes_back_from_the_last_step_and_skips_not_visible_elements():
    steps = np.array([1, 2, 5])
    element_column = np.array([0, 0, 1, 1, 2])
    nan = np.nan
    probability = np.array([[0.9, 0.9, 0.9],
                            [0.3, 0.3, 0.2],
                            [nan, 0.8, 0.1],
                            [nan, nan, nan],  # hidden: left out of step 2's test
                            [nan, nan, 0.1]])
    complete = complete_columns(element_column, probability, 0.25)
    assert complete.tolist() == [True, True, False]
    assert traverse_plan(steps, complete) == (2, 5)
    assert traverse_plan(steps, np.array([True, True, True])) == (5, 6)
    assert traverse_plan(steps, np.array([False, False, False])) == (0, 1)
    # A step whose elements are all not visible gives no evidence that it was built.
    assert not complete_columns(np.array([0]), np.array([[nan]]), 0.25)[0]


def test_plan_order_fit_sums_the_margins_a_built_prefix_explains():
    element_column = np.array([0, 1, 2, 3, 3])

    def fit(own_step_p):
        # Only the diagonal matters: each element's P at its own step column.
        probability = np.full((5, 4), np.nan)
        probability[np.arange(5), element_column] = own_step_p
        return plan_order_fit(element_column, probability, 0.25)

    nan = np.nan
    # Built through column 1 in order, the rest seen empty: every margin counts for it.
    assert fit([0.9, 0.8, 0.1, 0.0, 0.0]) == pytest.approx(0.65 + 0.55 + 0.15 + 0.25 + 0.25)
    # A hole under a detection costs whichever prefix is taken.
    assert fit([0.1, 0.8, 0.1, 0.0, 0.0]) < fit([0.9, 0.8, 0.1, 0.0, 0.0])
    # Detections near the threshold explain less than clear ones, even when there are more of them.
    assert fit([0.3, 0.35, 0.3, 0.3, 0.3]) < fit([0.95, 0.0, 0.0, 0.0, 0.0])
    # Hidden elements are no evidence either way.
    assert fit([0.9, nan, 0.9, nan, nan]) == pytest.approx(0.65 + 0.65)
    assert fit([nan] * 5) == 0.0


def test_unseen_steps_before_a_step_seen_begun_are_implied_and_before_a_step_seen_empty_are_not():
    nan = np.nan
    element_column = np.array([0, 1, 2, 3, 3, 4, 5])
    # Step 1 seen complete, 2 and 3 unseen, 4 seen begun, 5 unseen, 6 seen not begun.
    probability = np.array([[0.9] * 6, [nan] * 6, [nan] * 6, [nan, nan, nan, 0.8, 0.8, 0.8],
                            [nan, nan, nan, 0.1, 0.1, 0.1], [nan] * 6, [nan, nan, nan, nan, nan, 0.1]])
    assert implied_columns(element_column, probability, 0.25).tolist() == [False, True, True, False, False, False]
    complete = complete_columns(element_column, probability, 0.25)
    assert traverse_plan(np.arange(1, 7), complete) == (1, 2)
    assert traverse_plan(np.arange(1, 7), complete | implied_columns(element_column, probability, 0.25)) == (3, 4)


def test_a_rig_that_sees_only_the_work_face_finds_the_step_under_way():
    elements, cameras, cloud = work_face_scene()
    parameters = DetectionParameters(voxel_size=0.03, density=3000.0, max_distance=2.3)
    board = detect_progress(elements, cameras, cloud, parameters)
    assert (board.last_completed_step, board.current_step) == (6, 7)
    assert board.implied_steps == [1, 2, 3, 4, 5, 6]
    paper = detect_progress(elements, cameras, cloud, dataclasses.replace(parameters, implied_unseen_steps=False))
    assert (paper.last_completed_step, paper.current_step, paper.implied_steps) == (0, 1, [])
