"""A detected state is only reported when the cloud can support it.

Detection always answers: a cloud shifted 0.3 m off the model, or uniform noise in its box,
still gives a current step. The evidence check measures whether the cloud's points stand on the
planned surfaces of what the state places, whether the completed steps' seen elements are found,
whether the ground meets the plan's base and whether the cameras see what the answer covers.
Clouds of the built state pass with margin (synthetic ones from the rig presets, clean and
degraded, and the reconstructions kept in tests/data with their true registrations); shifted,
misregistered and noise clouds fail, and ``workface detect`` then exits with code 3.
"""

import json

import numpy as np
import pytest
from evidence_states import evidence_with, figures

from workface.cli import main
from workface.core.cameras.camera import cam_from_world_look_at, camera_preset
from workface.core.cameras.rigs import rig_preset
from workface.core.detection.evidence import (
    EvidenceThresholds,
    assess_evidence,
    cell_components,
    shortfalls,
)
from workface.core.detection.pipeline import DetectionParameters, detect_progress
from workface.core.io.camera_files import read_cameras, write_cameras_json
from workface.core.io.cloud_files import PointCloud, read_cloud, write_cloud
from workface.core.planned import plan_bbox
from workface.core.synthetic.cloud import CloudOptions, synthesize_cloud
from workface.core.transforms import Similarity
from workface.jobs.detect import load_planned_elements

DEGRADED = CloudOptions(noise=0.003, outliers=0.02, holes=0.05, occluders=1, seed=2)
SHIFTS = {"+x": [0.3, 0, 0], "-x": [-0.3, 0, 0], "+y": [0, 0.3, 0], "-y": [0, -0.3, 0], "up": [0, 0, 0.3],
          "down": [0, 0, -0.3], "diagonal": [0.212, 0.212, 0]}


class Site:
    """A sample model seen by a rig preset, and its synthetic clouds."""

    def __init__(self, model, rig):
        self.elements = load_planned_elements(model)
        self.box = plan_bbox(self.elements)
        self.cameras = rig_preset(rig, self.box).cameras("test")

    def cloud(self, built_through, options=CloudOptions()):
        return synthesize_cloud(self.elements, self.cameras, built_through, options).points

    def evidence(self, cloud, cameras=None):
        cameras = self.cameras if cameras is None else cameras
        board = detect_progress(self.elements, cameras, cloud)
        by_id = {element.id: element for element in self.elements}
        return board, assess_evidence(board, [by_id[i] for i in board.element_ids], cloud, cameras)


@pytest.fixture(scope="module")
def corner(sample_dir):
    return Site(sample_dir / "cmu_corner.ifc", "around8")


@pytest.fixture(scope="module")
def corner_built_through_10(corner):
    return corner.cloud(10)


@pytest.fixture(scope="module")
def foundation(sample_dir):
    return Site(sample_dir / "foundation.ifc", "group4")


@pytest.fixture(scope="module")
def foundation_built_through_23(foundation):
    return foundation.cloud(23)


@pytest.mark.parametrize("options", [CloudOptions(), DEGRADED], ids=["clean", "degraded"])
def test_a_cloud_of_the_built_state_is_sufficient_evidence(corner, options):
    board, evidence = corner.evidence(corner.cloud(6, options))
    assert board.last_completed_step == 6
    assert evidence.sufficient, evidence.shortfalls
    # Measured 0.99 and 2.0 mm degraded, against thresholds of 0.6 and 15.2 mm.
    assert evidence.near_share > 0.95 and evidence.residual < 0.003
    assert evidence.n_built_detected == evidence.n_built_seen == 6
    assert abs(evidence.ground_offset) < 0.001
    assert evidence.margin_steps == (7, 7) and evidence.marginal == ()
    # The degraded cloud's occluder stands at the work face, joined to it beside the box: 0.07 of the judged points.
    assert evidence.explains_cloud and evidence.n_beside_points < 0.2 * evidence.n_judged_points


@pytest.mark.parametrize("shift", SHIFTS)
def test_a_cloud_shifted_0_3_m_cannot_support_its_answer(corner, corner_built_through_10, shift):
    _, evidence = corner.evidence(corner_built_through_10 + SHIFTS[shift])
    assert not evidence.sufficient


@pytest.mark.slow
def test_a_cloud_shifted_up_by_whole_courses_lies_on_the_plan_and_is_caught_by_the_ground(
        foundation, foundation_built_through_23):
    # Lifted 0.3 m, about four brick courses, the bricks land on the planned faces of higher courses.
    board, evidence = foundation.evidence(foundation_built_through_23 + SHIFTS["up"])
    assert board.last_completed_step > 23 and evidence.near_share > 0.9
    assert evidence.ground_offset == pytest.approx(0.3, abs=0.005)
    assert any("the ground around the model lies 30.0 cm above its base" in reason for reason in evidence.shortfalls)


@pytest.mark.slow
def test_the_foundation_shifted_sideways_is_insufficient(foundation, foundation_built_through_23):
    _, evidence = foundation.evidence(foundation_built_through_23 + SHIFTS["+x"])
    assert not evidence.sufficient and evidence.near_share < 0.6


@pytest.mark.parametrize("site", ["corner", pytest.param("foundation", marks=pytest.mark.slow)])
def test_uniform_noise_in_the_models_box_is_not_a_complete_model(site, request):
    site = request.getfixturevalue(site)
    noise = np.random.default_rng(0).uniform(site.box[0], site.box[1], (100_000, 3))
    board, evidence = site.evidence(noise)
    # Noise fills every voxel; measured near shares 0.33 (corner) and 0.39 (foundation).
    assert board.current_step > board.steps[-1]
    assert evidence.near_share < 0.45
    assert any(reason.startswith("only ") and "cloud points standing in the model's box" in reason
               for reason in evidence.shortfalls)


def test_an_empty_site_is_sufficient_evidence_that_nothing_is_built(corner):
    board, evidence = corner.evidence(corner.cloud(0, DEGRADED))
    assert board.last_completed_step == 0
    assert evidence.sufficient and evidence.near_share is None
    assert evidence.standing_share < 0.01


def test_an_empty_site_below_the_plans_base_is_insufficient(corner):
    _, evidence = corner.evidence(corner.cloud(0) + SHIFTS["down"])
    assert evidence.ground_offset == pytest.approx(-0.3, abs=0.005)
    assert not evidence.sufficient


def test_nothing_detected_while_a_structure_stands_in_the_models_box_is_insufficient(sample_dir):
    site = Site(sample_dir / "cmu_corner.ifc", "tripod12")
    board, evidence = site.evidence(site.cloud(10) + SHIFTS["diagonal"])
    assert board.last_completed_step == 0 and evidence.n_placed == 0
    # Measured 27% of the points in reach; empty sites have at most 6% (2% outliers in the box).
    assert any(reason.startswith("nothing is detected as built, yet") for reason in evidence.shortfalls)


@pytest.mark.slow
def test_a_camera_that_sees_a_corner_of_the_model_cannot_tell_its_step(foundation):
    close = camera_preset("test", "close.png", cam_from_world_look_at(np.array([-0.25, 0.8, 0.1]),
                                                                     np.array([0.2, 0.8, 0.05])))
    board, evidence = foundation.evidence(synthesize_cloud(foundation.elements, [close], 23).points, [close])
    assert board.last_completed_step < 23
    assert evidence.seen_share < 0.1
    assert any(reason.startswith("the cameras see only") for reason in evidence.shortfalls)


@pytest.mark.parametrize("changes, start", [
    ({"near_share": 0.59}, "only 59% of the 2000 cloud points"),
    ({"residual": 0.0153}, "the points near the built elements lie a median 15.3 mm off"),
    ({"n_placed": 0, "near_share": None, "n_judged_points": 1200}, "nothing is detected as built, yet 12%"),
    ({"n_built_detected": 4}, "only 4 of the 6 seen elements of the completed steps"),
    ({"n_seen": 0}, "the cameras see only 0 of the 7 elements"),
    ({"ground_offset": -0.052}, "the ground around the model lies 5.2 cm below its base"),
    ({"margin_steps": (5, 4)}, "the current step 4 rests on the detection threshold 0.25: the board reads at 0.22 "
                               "step 5"),
])
def test_each_figure_short_of_its_threshold_gives_one_reason(changes, start):
    reasons = shortfalls(EvidenceThresholds(), **figures(**changes))
    assert len(reasons) == 1 and reasons[0].startswith(start)


def test_figures_on_their_thresholds_are_sufficient():
    thresholds = EvidenceThresholds()
    assert shortfalls(thresholds, **figures()) == ()
    assert shortfalls(thresholds, **figures(near_share=0.6, residual=0.6 * 0.0254, n_built_detected=5,
                                            n_built_seen=6, ground_offset=0.0508, n_seen=1, n_answer=10)) == ()
    assert shortfalls(thresholds, **figures(n_placed=0, near_share=None, n_judged_points=1000)) == ()


def test_a_step_that_turns_on_an_element_within_the_margin_of_the_threshold_is_insufficient(corner):
    cloud = corner.cloud(6, DEGRADED)
    board = detect_progress(corner.elements, corner.cameras, cloud)
    # The block of step 7 is not built, but the degraded cloud's outliers fill some of its voxels.
    seventh = int(np.flatnonzero(board.element_steps == 7)[0])
    threshold = board.own_step_probability()[seventh] - 0.01
    board = detect_progress(corner.elements, corner.cameras, cloud, DetectionParameters(threshold=threshold))
    by_id = {element.id: element for element in corner.elements}
    evidence = assess_evidence(board, [by_id[i] for i in board.element_ids], cloud, corner.cameras)
    assert board.current_step == 8 and evidence.margin_steps[1] == 7
    assert board.element_ids[seventh] in dict(evidence.marginal)
    assert any(f"the current step 8 rests on the detection threshold {threshold:.2f}" in reason
               for reason in evidence.shortfalls)


def shifted(site, cloud, tmp_path, shift):
    """A cloud file of ``cloud + shift`` and the site's cameras file, in ``tmp_path``."""
    cloud_path = write_cloud(tmp_path / "asbuilt.ply", PointCloud(cloud + shift))
    return cloud_path, write_cameras_json(site.cameras, tmp_path / "cameras.json")


def detect(sample_dir, cloud, cameras, out, *options):
    return main(["detect", str(sample_dir / "cmu_corner.ifc"), "--cloud", str(cloud), "--cameras", str(cameras),
                 "-o", str(out), *options])


def test_detect_exits_3_after_writing_the_report_that_says_why(corner, corner_built_through_10, sample_dir, tmp_path,
                                                               capsys):
    cloud, cameras = shifted(corner, corner_built_through_10, tmp_path, SHIFTS["+y"])
    assert detect(sample_dir, cloud, cameras, tmp_path / "report") == 3
    captured = capsys.readouterr()
    errors = [line for line in captured.err.splitlines() if line.startswith("workface: error:")]
    assert len(errors) == 1 and errors[0].startswith("workface: error: evidence insufficient: ")
    assert "Deliver" not in captured.out
    confidence = json.loads((tmp_path / "report" / "report.json").read_text())["confidence"]
    assert confidence["verdict"] == "insufficient" and confidence["reasons"]
    assert confidence["reasons"][0] in errors[0]
    assert confidence["thresholds"]["min_near_share"] == 0.6


def test_detect_with_force_reports_the_state_with_a_warning(corner, corner_built_through_10, sample_dir, tmp_path,
                                                            capsys):
    cloud, cameras = shifted(corner, corner_built_through_10, tmp_path, SHIFTS["+y"])
    assert detect(sample_dir, cloud, cameras, tmp_path / "report", "--force") == 0
    captured = capsys.readouterr()
    assert "workface: warning: evidence insufficient, reported anyway (--force): " in captured.err
    assert "workface: error" not in captured.err and "current step" in captured.out


def test_detect_on_a_good_cloud_records_sufficient_evidence(corner, corner_built_through_10, sample_dir, tmp_path):
    cloud, cameras = shifted(corner, corner_built_through_10, tmp_path, [0.0, 0.0, 0.0])
    assert detect(sample_dir, cloud, cameras, tmp_path / "report") == 0
    confidence = json.loads((tmp_path / "report" / "report.json").read_text())["confidence"]
    assert confidence["verdict"] == "sufficient" and confidence["reasons"] == []
    assert confidence["near_share"] > 0.95 and confidence["n_built_detected"] == confidence["n_built_seen"] == 10


def test_run_takes_force_too(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert "--force" in capsys.readouterr().out


class KeptReconstruction:
    """A reconstructed cmu_corner cloud of tests/data, its cameras, and poses into the BIM frame."""

    def __init__(self, data_dir, name):
        self.cloud = read_cloud(data_dir / f"cmu_corner_{name}_cloud.ply").points
        self.registration = json.loads((data_dir / f"cmu_corner_{name}_registration.json").read_text())
        cameras_file = data_dir / f"cmu_corner_{name}_cameras.json"
        self.cameras = read_cameras(cameras_file) if cameras_file.exists() else None

    def pose(self, key):
        return Similarity.from_matrix(np.array(self.registration[key]))

    def true_pose(self, with_scale=False, centres=None):
        """The similarity taking the cameras' centres onto the rendered ones (the truth)."""
        from workface.core.registration.alignment import similarity_umeyama

        true_centres = np.array(self.registration.get("true_camera_centres", self.registration.get("true_centres")))
        centres = np.array([camera.centre_world for camera in self.cameras]) if centres is None else centres
        return similarity_umeyama(centres, true_centres, with_scale=with_scale)


def evidence_under(site, cloud, cameras, pose):
    """The evidence for the cloud and cameras moved into the BIM frame by ``pose``."""
    return site.evidence(pose.apply(cloud), [camera.in_frame(pose) for camera in cameras])[1]


@pytest.fixture(scope="module")
def tripod_k10(data_dir, corner):
    from workface.evaluation.capture import case_cameras
    from workface.evaluation.grid import EvaluationCase

    kept = KeptReconstruction(data_dir, "tripod_k10")
    truth = sorted(case_cameras(EvaluationCase("physical morning", "cmu_corner", 10, rig="tripod12", position=0),
                                corner.elements), key=lambda camera: camera.image_name)
    true_pose = kept.true_pose(centres=np.array(kept.registration["camera_centres"]))
    kept.cameras = [camera.in_frame(true_pose.inverse()) for camera in truth]
    return kept


@pytest.mark.slow
@pytest.mark.parametrize("name", ["tripod_k06", "zed_k10", "sfm_k03", "tripod_k10"])
def test_the_kept_reconstructions_with_their_true_registrations_are_sufficient(data_dir, corner, tripod_k10,
                                                                               name):
    kept = tripod_k10 if name == "tripod_k10" else KeptReconstruction(data_dir, name)
    pose = (kept.pose("chosen_bim_from_cloud") if name == "tripod_k06"
            else kept.true_pose(with_scale=name == "sfm_k03"))
    evidence = evidence_under(corner, kept.cloud, kept.cameras, pose)
    assert evidence.sufficient, evidence.shortfalls
    # Measured: near shares 0.97-1.0, residuals 0.6-9.1 mm, ground within 3.3 mm, every built element found.
    assert evidence.near_share > 0.9 and evidence.residual < 0.01 and abs(evidence.ground_offset) < 0.01
    assert evidence.n_built_detected == evidence.n_built_seen
    assert evidence.explains_cloud and evidence.n_beside_points < 0.05 * evidence.n_judged_points


@pytest.mark.slow
def test_a_corner_slid_a_block_along_its_wall_stands_beside_the_box_where_the_verdict_does_not_look(data_dir, corner):
    # 8 SfM photos around cmu_corner built through step 8: the slid pose puts 7,559 points in the box, all on the
    # two blocks it places, and 11,200 beside it; the best geometric fit (cameras 7-9 cm off) none.
    kept = KeptReconstruction(data_dir, "around8_k08")
    slid = evidence_under(corner, kept.cloud, kept.cameras, kept.pose("slid_bim_from_cloud"))
    assert slid.sufficient and slid.stands_beside and not slid.explains_cloud
    geometric = evidence_under(corner, kept.cloud, kept.cameras, kept.pose("geometric_bim_from_cloud"))
    assert not geometric.stands_beside and geometric.explains_cloud


@pytest.mark.parametrize("changes, beside, explained", [
    ({}, 1000, True),
    ({}, 1001, False),
    ({"n_judged_points": 100, "near_share": None, "residual": None}, 199, True),
    ({"n_judged_points": 100, "near_share": None, "residual": None}, 200, False),
])
def test_a_state_leaving_more_points_beside_the_box_than_half_of_those_in_it_does_not_explain_the_cloud(
        changes, beside, explained):
    evidence = evidence_with(n_beside_points=beside, **changes)
    assert evidence.explains_cloud is explained
    assert evidence.sufficient


@pytest.mark.slow
@pytest.mark.parametrize("name, key", [
    ("zed_k10", "settled_bim_from_cloud"), ("tripod_k10", "settled_bim_from_cloud"),
    ("zed_k10", "geometric_bim_from_cloud"), ("tripod_k06", "turned_bim_from_cloud")])
def test_the_kept_registrations_off_the_truth_are_insufficient(data_dir, corner, tripod_k10, name, key):
    # 19.6 cm and 17 cm along a wall (both read step 8 for 10), 3.2 m off, and a turn of 102 degrees.
    kept = tripod_k10 if name == "tripod_k10" else KeptReconstruction(data_dir, name)
    evidence = evidence_under(corner, kept.cloud, kept.cameras, kept.pose(key))
    assert not evidence.sufficient
    assert evidence.built_detected_share < 0.7


@pytest.mark.slow
def test_a_kept_reconstruction_shifted_0_3_m_is_insufficient(data_dir, corner):
    kept = KeptReconstruction(data_dir, "tripod_k06")
    pose = Similarity(1.0, np.eye(3), np.array([0.3, 0.0, 0.0])) @ kept.pose("chosen_bim_from_cloud")
    assert not evidence_under(corner, kept.cloud, kept.cameras, pose).sufficient


@pytest.mark.parametrize("changes, explained", [
    ({}, True),
    ({"near_share": 0.59}, False),
    ({"residual": 0.0153}, False),
    ({"n_placed": 0, "near_share": None, "n_judged_points": 1200}, False),
    ({"n_placed": 0, "near_share": None, "n_judged_points": 1000}, True),
    # Blocks hidden behind later ones, few seen elements, the ground: the state, not the cloud, is in doubt.
    ({"n_built_detected": 4}, True),
    ({"n_seen": 0}, True),
    ({"ground_offset": -0.052}, True),
])
def test_a_state_explains_the_cloud_when_the_points_in_the_box_lie_on_what_it_places(changes, explained):
    assert evidence_with(**changes).explains_cloud is explained



def test_the_near_points_are_the_judged_ones_on_what_the_state_places():
    assert evidence_with(n_judged_points=2_000, near_share=0.95).n_near_points == 1_900
    assert evidence_with(n_placed=0, near_share=None, residual=None).n_near_points == 0

def test_cells_touching_at_a_corner_are_one_component_and_cells_a_cell_apart_are_not():
    # A staircase of cells meeting only at corners, and one more cell a cell's gap beyond its top.
    points = np.array([[0.5, 0.5, 0.5], [1.5, 1.5, 1.5], [2.5, 2.5, 2.5], [2.6, 2.4, 2.5], [4.5, 4.5, 4.5]])
    components = cell_components(points, 1.0)
    assert len(set(components[:4])) == 1
    assert components[4] != components[0]


def test_a_long_wall_of_cells_is_one_component():
    # Hooking and jumping must reach across a component many cells long.
    points = np.column_stack([np.arange(0.0, 40.0, 0.04), np.zeros(1000), np.zeros(1000)])
    assert len(set(cell_components(points, 0.05))) == 1
