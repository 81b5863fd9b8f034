"""Photos from a stereo camera, without poses: SfM held to the rig's calibration comes out in metres,
and is registered to the plan rigidly, as the paper's ZED 2i tripod sets needed."""

import json
import shutil

import numpy as np
import pytest
from render_fixtures import CMU_CORNER_BUILT_THROUGH, photos_without_cameras

from workface.cli import main
from workface.core.cameras.sensor_rig import RIG_CONFIG_NAME, read_rig_config
from workface.core.io.camera_files import read_cameras
from workface.core.io.cloud_files import read_cloud
from workface.core.registration.alignment import similarity_umeyama
from workface.core.transforms import Similarity
from workface.ifc_tools.elements import load_elements


def run_without_poses(stereo_photos, model, tmp_path_factory):
    """`workface run --rig-config` on a stereo set, its true cameras withheld.

    Returns (exit code, output folder, true cameras).
    """
    photos = tmp_path_factory.mktemp("stereo_photos_only")
    truth = photos_without_cameras(stereo_photos, photos)
    shutil.copy(stereo_photos / RIG_CONFIG_NAME, photos / RIG_CONFIG_NAME)
    out = tmp_path_factory.mktemp("stereo_run")
    code = main(["run", str(model), "--photos", str(photos), "--rig-config", str(photos / RIG_CONFIG_NAME),
                 "-o", str(out)])
    return code, out, truth


@pytest.fixture(scope="module")
def stereo_run(cmu_corner_stereo_photos, cmu_corner_ifc, tmp_path_factory):
    """The 12 stereo photos of cmu_corner built through step 3, run once."""
    return run_without_poses(cmu_corner_stereo_photos, cmu_corner_ifc, tmp_path_factory)


def test_every_stereo_shot_registers(stereo_run):
    code, out, _ = stereo_run
    assert code == 0
    summary = json.loads((out / "asbuilt_reconstruction.json").read_text())
    assert summary["sfm"]["num_registered"] == 12


def test_the_report_says_the_stereo_shots_registered_in_metres_with_the_rigs_focal_lengths(stereo_run):
    _, out, _ = stereo_run
    registration = json.loads((out / "report.json").read_text())["registration"]
    assert (registration["poses"], registration["registered"], registration["not_registered"]) == ("sfm", 12, [])
    assert registration["metric"] is True and registration["alignment"]["scale"] == pytest.approx(1.0)
    assert {camera["focal_length_from"] for camera in registration["cameras"]} == {"given"}


def test_the_registration_lands_within_a_voxel_of_the_truth_or_of_its_turn_by_the_built_rows_symmetry(
        stereo_run, cmu_corner_ifc):
    # Built through step 3, cmu_corner is a straight row of three blocks: turned 180 degrees about
    # its middle it is the same row, so the geometry fixes the pose only up to that turn, and
    # either pose gives the same progress.
    _, out, truth = stereo_run
    true_centres = {c.image_name: c.centre_world for c in truth}
    cameras = read_cameras(out / "asbuilt_cameras.json")
    registered = np.array([c.centre_world for c in cameras])
    true_from_registered = similarity_umeyama(registered, np.array([true_centres[c.image_name] for c in cameras]),
                                              with_scale=False)
    # The SfM cameras keep the rig's shape: one rigid motion takes them onto the true ones.
    assert np.abs(true_from_registered.apply(registered) - [true_centres[c.image_name] for c in cameras]).max() < 0.002
    built = [e for e in load_elements(cmu_corner_ifc) if e.has_geometry and e.step <= CMU_CORNER_BUILT_THROUGH]
    low, high = np.min([e.bbox[0] for e in built], axis=0), np.max([e.bbox[1] for e in built], axis=0)
    middle = np.array([(low[0] + high[0]) / 2, (low[1] + high[1]) / 2, 0.0])
    turn = Similarity(1.0, np.diag([-1.0, -1.0, 1.0]), 2.0 * middle)
    points = read_cloud(out / "asbuilt.ply").points
    at_row = points[np.all((points > low - 0.05) & (points < high + 0.05), axis=1)]
    truly_at = true_from_registered.apply(at_row)
    straight = np.median(np.linalg.norm(truly_at - at_row, axis=1))
    turned = np.median(np.linalg.norm(turn.apply(truly_at) - at_row, axis=1))
    assert min(straight, turned) < 0.0254


def test_the_stereo_set_gives_the_step_after_the_last_one_built(stereo_run):
    _, out, _ = stereo_run
    report = json.loads((out / "report.json").read_text())
    assert report["current_step"] == CMU_CORNER_BUILT_THROUGH + 1


@pytest.mark.extended
def test_a_lone_block_on_the_site_is_found_at_its_own_step(cmu_corner_lone_block_stereo_photos, cmu_corner_ifc,
                                                         tmp_path_factory):
    # Registered to the whole plan, one block has ten places to go, and the loaded pallet beside it
    # fits the plan's unbuilt courses better than the block fits its own place; registered to the
    # plan built through step 1, the block has only its own place (or its turn, with the same progress).
    code, out, _ = run_without_poses(cmu_corner_lone_block_stereo_photos, cmu_corner_ifc, tmp_path_factory)
    assert code == 0
    assert json.loads((out / "report.json").read_text())["current_step"] == 2


def test_the_rig_fixes_the_scale_so_the_registration_is_rigid(stereo_run):
    _, out, _ = stereo_run
    alignment = json.loads((out / "alignment.json").read_text())
    assert alignment["method"] == "automatic"
    assert alignment["scale"] == pytest.approx(1.0, abs=1e-9)
    assert alignment["fitness"] >= 0.5 and alignment["rmse"] <= 0.02


def test_a_rig_config_is_refused_beside_known_poses(cmu_corner_stereo_photos, tmp_path, capsys):
    out = tmp_path / "asbuilt.ply"
    assert main(["reconstruct", str(cmu_corner_stereo_photos), "--cameras",
                 str(cmu_corner_stereo_photos / "cameras.json"), "--rig-config",
                 str(cmu_corner_stereo_photos / RIG_CONFIG_NAME), "-o", str(out)]) == 2
    assert "rig config is for photos without poses" in capsys.readouterr().err
    assert not out.exists()


def test_a_rig_config_whose_sensors_match_no_photo_is_refused_before_the_features(cmu_corner_photos, tmp_path, capsys):
    (tmp_path / "rig_config.json").write_text(json.dumps([{"cameras": [
        {"image_prefix": "left_", "ref_sensor": True},
        {"image_prefix": "right_", "cam_from_rig_rotation": [1, 0, 0, 0],
         "cam_from_rig_translation": [-0.12, 0, 0]}]}]))
    photos = tmp_path / "photos"
    photos_without_cameras(cmu_corner_photos, photos.mkdir() or photos)
    out = tmp_path / "asbuilt.ply"
    assert main(["reconstruct", str(photos), "--rig-config", str(tmp_path / "rig_config.json"), "-o", str(out)]) == 2
    assert "rig sensor prefix 'left_'" in capsys.readouterr().err
    assert not out.exists()


def test_align_takes_cameras_only_for_a_metric_automatic_registration(cmu_corner_ifc, cmu_corner_photos, tmp_path,
                                                                     capsys):
    assert main(["align", str(tmp_path / "absent.ply"), str(cmu_corner_ifc), "--auto",
                 "--cameras", str(cmu_corner_photos / "cameras.json"), "-o", str(tmp_path / "aligned.ply")]) == 2
    assert "add --auto --metric" in capsys.readouterr().err


def test_simulating_the_tripod_set_writes_the_stereo_cameras_rig_config(cmu_corner_ifc, cmu_corner_stereo_photos,
                                                                       render_cache_dir, tmp_path):
    out = tmp_path / "photos"
    assert main(["simulate", str(cmu_corner_ifc), "--built-through", str(CMU_CORNER_BUILT_THROUGH),
                 "--rig-preset", "tripod12", "--cache-dir", str(render_cache_dir), "-o", str(out)]) == 0
    assert sorted(p.name for p in out.glob("*.png"))[:2] == ["left_00.png", "left_01.png"]
    right = read_rig_config(out / RIG_CONFIG_NAME)[0].cameras[1]
    assert right.image_prefix == "right_"
    np.testing.assert_allclose(right.cam_from_rig.translation, [-0.12, 0.0, 0.0])
