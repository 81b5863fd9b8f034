"""Automatic alignment of a real SfM model (arbitrary frame and scale, ground and props around) to the plan."""

import json

import numpy as np
import pytest
from render_fixtures import photos_without_cameras

from workface.cli import main
from workface.core.io.camera_files import read_cameras
from workface.core.io.cloud_files import read_cloud
from workface.core.registration.alignment import mesh_distances
from workface.core.transforms import Similarity


@pytest.fixture(scope="module")
def sfm_then_auto_aligned(cmu_corner_photos, cmu_corner_ifc, tmp_path_factory):
    """`workface reconstruct` without poses or centres, then `workface align --auto`, each run once."""
    photos = tmp_path_factory.mktemp("cmu_photos_sfm_frame")
    truth = photos_without_cameras(cmu_corner_photos, photos)
    out = tmp_path_factory.mktemp("sfm_auto_align")
    reconstruct_code = main(["reconstruct", str(photos), "-o", str(out / "asbuilt.ply")])
    align_code = main(["align", str(out / "asbuilt.ply"), str(cmu_corner_ifc), "--auto",
                       "-o", str(out / "aligned.ply")])
    return reconstruct_code, align_code, out, truth


def _world_from_sfm(out) -> Similarity:
    return Similarity.from_matrix(np.array(json.loads((out / "aligned.alignment.json").read_text())["matrix"]))


def _camera_errors(out, truth, world_from_sfm: Similarity) -> dict:
    by_name = {c.image_name: c for c in truth}
    return {camera.image_name: np.linalg.norm(camera.in_frame(world_from_sfm).centre_world
                                              - by_name[camera.image_name].centre_world)
            for camera in read_cameras(out / "asbuilt_cameras.json")}


def test_the_reconstruction_is_in_its_own_frame_and_scale(sfm_then_auto_aligned):
    reconstruct_code, _, out, truth = sfm_then_auto_aligned
    assert reconstruct_code == 0
    assert json.loads((out / "asbuilt_reconstruction.json").read_text())["frame"] == "sfm"
    assert len(read_cameras(out / "asbuilt_cameras.json")) == 4
    # Without alignment the cameras are nowhere near their true places: the test below can fail.
    assert max(_camera_errors(out, truth, Similarity(1.0, np.eye(3), np.zeros(3))).values()) > 0.1


def test_automatic_alignment_puts_the_sfm_cameras_within_two_centimetres_of_the_true_centres_up_to_the_rows_turn(
        sfm_then_auto_aligned):
    _, align_code, out, truth = sfm_then_auto_aligned
    assert align_code == 0
    report = json.loads((out / "aligned.alignment.json").read_text())
    poses = [_world_from_sfm(out)] + [Similarity.from_matrix(np.array(m)) for m in report["symmetric_poses"]]
    errors = [_camera_errors(out, truth, pose) for pose in poses]
    # The cameras stand 1-2 m from the plan, so a few tenths of a degree of rotation error (measured 0.33-0.34)
    # moves them 5-7 mm; 2 cm leaves room for COLMAP's run-to-run differences. The cloud itself is held to 1 cm
    # below. Built through step 3 the plan is a straight row of three blocks: turned half way round it fits
    # as well, and COLMAP's run-to-run differences can make the registration choose that turn (the cameras
    # 2.5-3.5 m off). It must then be the recorded turn.
    assert min(max(e.values()) for e in errors) < 0.02, f"camera centre errors (m), chosen pose first: {errors}"


def test_the_rows_half_turn_is_reported_as_a_symmetry(sfm_then_auto_aligned):
    _, _, out, _ = sfm_then_auto_aligned
    report = json.loads((out / "aligned.alignment.json").read_text())
    chosen = _world_from_sfm(out)
    turns = [Similarity.from_matrix(np.array(m)) @ chosen.inverse() for m in report["symmetric_poses"]]
    assert len(turns) == 1 and turns[0].rotation_angle_deg() == pytest.approx(180.0, abs=3.0)
    assert report["symmetric_turns_deg"] == pytest.approx([turns[0].rotation_angle_deg()])
    assert report["warnings"] and all(w.startswith("the built part is symmetric") for w in report["warnings"])


def test_automatically_aligned_sfm_cloud_lies_within_a_centimetre_of_the_true_elements(
        sfm_then_auto_aligned, cmu_corner_photos, cmu_corner_ifc):
    from test_dense import placed_meshes

    _, _, out, _ = sfm_then_auto_aligned
    vertices, faces = placed_meshes(cmu_corner_photos, cmu_corner_ifc)
    points = read_cloud(out / "aligned.ply").points
    near = np.all((points >= vertices.min(axis=0) - 0.02) & (points <= vertices.max(axis=0) + 0.02), axis=1)
    assert near.sum() > 1000
    assert np.median(mesh_distances(points[near], vertices, faces)) < 0.01


def test_the_alignment_report_states_fitness_and_rmse_that_pass_the_quality_gate(sfm_then_auto_aligned):
    _, _, out, _ = sfm_then_auto_aligned
    report = json.loads((out / "aligned.alignment.json").read_text())
    assert report["method"] == "automatic"
    assert report["fitness"] >= 0.5 and report["rmse"] <= 0.02


@pytest.mark.slow
def test_on_a_kept_sfm_cloud_the_chosen_pose_or_its_recorded_turn_puts_the_cameras_within_two_centimetres(
        cmu_corner_ifc):
    # One of COLMAP's answers for these photos, the points near the plan kept at 4 mm and the rest at 5 cm
    # (tests/data/PROVENANCE.md). The row's half turn fits it as well as the true pose, and ranked by the
    # geometric score alone the true pose is not restarted (7.9 cm off); on the whole cloud a pose at twice
    # the scale laying the row over the unbuilt arm outscores both.
    from pathlib import Path

    from workface.jobs.run import align_to_model

    data = Path(__file__).parent / "data"
    true_centres = np.array(json.loads((data / "cmu_corner_sfm_k03_registration.json").read_text())["true_centres"])
    cameras = read_cameras(data / "cmu_corner_sfm_k03_cameras.json")
    _, alignment = align_to_model(read_cloud(data / "cmu_corner_sfm_k03_cloud.ply"), cmu_corner_ifc, automatic=True)
    errors = [np.linalg.norm(np.array([c.in_frame(pose).centre_world for c in cameras]) - true_centres, axis=1).max()
              for pose in (alignment.bim_from_cloud, *alignment.symmetric)]
    assert min(errors) < 0.02, f"largest camera centre error (m) per pose, chosen first: {errors}"
