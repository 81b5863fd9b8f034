"""Turns of a symmetric built part: same elements under another pose, told apart from misplacements."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from workface.core.cameras.rigs import rig_preset, workface_bbox
from workface.core.registration.symmetry import covered_elements, symmetric_poses
from workface.core.synthetic.cloud import synthesize_cloud
from workface.core.transforms import Similarity
from workface.jobs.detect import load_planned_elements

IDENTITY = Similarity(1.0, np.eye(3), np.zeros(3))


@pytest.fixture(scope="module")
def corner_elements(cmu_corner_ifc):
    return load_planned_elements(cmu_corner_ifc)


def _cameras(elements, built_through: int) -> list:
    """The group4 rig's cameras on cmu_corner built through ``built_through``."""
    boxes = np.array([element.bbox for element in elements])
    steps = np.array([element.step for element in elements])
    model_box = np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])
    return rig_preset("group4", model_box, workface_bbox(boxes, steps, built_through)).cameras("test")


def _cloud(elements, built_through: int) -> np.ndarray:
    """What the group4 rig sees of cmu_corner built through ``built_through``, ground included."""
    return synthesize_cloud(elements, _cameras(elements, built_through), built_through).points


def _turn_about(angle_deg: float, centre: np.ndarray) -> Similarity:
    rotation = Rotation.from_euler("z", angle_deg, degrees=True).as_matrix()
    return Similarity(1.0, rotation, centre - rotation @ centre)


def _built_centre(elements, built_through: int) -> np.ndarray:
    boxes = np.array([element.bbox for element in elements if element.step <= built_through])
    return 0.5 * (boxes[:, 0].min(axis=0) + boxes[:, 1].max(axis=0))


def test_the_cloud_covers_the_built_elements_not_their_unbuilt_neighbours_or_the_ground_under_them(
        corner_elements):
    covered = covered_elements(_cloud(corner_elements, 3), corner_elements)
    assert sorted(corner_elements[index].step for index in covered) == [1, 2, 3]


def test_a_straight_row_turned_half_way_round_lies_on_the_same_elements(corner_elements):
    cloud = _cloud(corner_elements, 3)
    half_turn = _turn_about(180.0, _built_centre(corner_elements, 3))
    assert symmetric_poses(cloud, corner_elements, IDENTITY, [half_turn]) == (half_turn,)


def test_a_row_laid_onto_the_unbuilt_arm_is_a_misplacement_not_a_turn(corner_elements):
    cloud = _cloud(corner_elements, 3)
    # The row runs along x from the corner; turned 90 degrees about the corner it lies along the other arm.
    onto_other_arm = _turn_about(90.0, np.array([0.097, 0.097, 0.0]))
    covered = covered_elements(onto_other_arm.apply(cloud), corner_elements)
    assert {corner_elements[index].step for index in covered} == {1, 4, 5}
    assert symmetric_poses(cloud, corner_elements, IDENTITY, [onto_other_arm]) == ()


def test_small_turns_and_rescaled_poses_are_not_turns_of_a_symmetry(corner_elements):
    cloud = _cloud(corner_elements, 3)
    centre = _built_centre(corner_elements, 3)
    nudged = _turn_about(5.0, centre)
    half_turn = _turn_about(180.0, centre)
    rescaled = Similarity(1.1, half_turn.rotation, half_turn.translation)
    assert symmetric_poses(cloud, corner_elements, IDENTITY, [nudged, rescaled]) == ()


def test_the_alignment_report_records_each_turn_once_with_a_warning(corner_elements, cmu_corner_ifc):
    from workface.core.registration.alignment import verify_alignment
    from workface.core.registration.automatic import feature_voxel_size
    from workface.core.registration.plan_order import with_symmetric_poses
    from workface.jobs.run import plan_surface

    cloud = _cloud(corner_elements, 3)
    vertices, faces = plan_surface(cmu_corner_ifc)
    half_turn = _turn_about(180.0, _built_centre(corner_elements, 3))
    repeat = Similarity(1.0, np.eye(3), np.array([0.002, 0.0, 0.0])) @ half_turn
    alignment = verify_alignment(cloud, vertices, faces, IDENTITY, "automatic", 0.05)
    recorded = with_symmetric_poses(alignment, cloud, corner_elements, (IDENTITY, half_turn, repeat),
                                    feature_voxel_size(vertices, faces), _cameras(corner_elements, 3))
    assert recorded.symmetric == (half_turn,)
    assert recorded.to_dict()["symmetric_poses"] == [half_turn.matrix.tolist()]
    assert recorded.to_dict()["symmetric_turns_deg"] == pytest.approx([180.0])
    assert len(recorded.warnings) == 1 and "symmetric: turned by 180 degrees" in recorded.warnings[0]


def test_a_turn_onto_the_same_elements_whose_board_breaks_the_plan_order_is_not_a_symmetry(
        data_dir, corner_elements, cmu_corner_ifc, monkeypatch):
    # The evaluation's evening tripod set of cmu_corner built through step 6 (position 2): its cameras
    # stand 1 cm from the truth, yet with most of the L built a 102-degree turn lays the cloud on 0.67 of
    # the same elements at full density, and the geometric test alone reports it as a symmetry. Thinned
    # as kept here it lies on half of them, so the geometric bar is lowered to let it through; its board
    # follows the plan order far worse than the chosen pose's (fit 1.56 against 4.26).
    from workface.core.io.camera_files import read_cameras
    from workface.core.io.cloud_files import read_cloud
    from workface.core.registration import symmetry as pose_symmetry
    from workface.core.registration.alignment import verify_alignment
    from workface.core.registration.automatic import feature_voxel_size
    from workface.core.registration.plan_order import with_symmetric_poses
    from workface.jobs.run import plan_surface

    monkeypatch.setattr(pose_symmetry, "MIN_SAME_ELEMENTS", 0.5)
    cloud = read_cloud(data_dir / "cmu_corner_tripod_k06_cloud.ply").points
    cameras = read_cameras(data_dir / "cmu_corner_tripod_k06_cameras.json")
    registration = json.loads((data_dir / "cmu_corner_tripod_k06_registration.json").read_text())
    chosen, turned = (Similarity.from_matrix(np.array(registration[key]))
                      for key in ("chosen_bim_from_cloud", "turned_bim_from_cloud"))
    assert symmetric_poses(cloud, corner_elements, chosen, [turned]) == (turned,)
    vertices, faces = plan_surface(cmu_corner_ifc)
    alignment = verify_alignment(cloud, vertices, faces, chosen, "automatic", 0.05)
    recorded = with_symmetric_poses(alignment, cloud, corner_elements, (chosen, turned),
                                    feature_voxel_size(vertices, faces), cameras)
    assert recorded.symmetric == () and recorded.warnings == alignment.warnings
