"""Control points bring an SfM model of unknown poses into the BIM frame; bad control-point files are refused."""

import json

import numpy as np
import pytest
from render_fixtures import photos_without_cameras

from workface.cli import main
from workface.core.io.camera_files import read_cameras
from workface.core.reconstruction import sfm
from workface.core.reconstruction.control_points import read_control_points
from workface.core.registration.alignment import mesh_distances
from workface.errors import WorkfaceError
from workface.jobs.reconstruct import run_reconstruction


def block_top_corners(photos, model) -> np.ndarray:
    """(n, 3) float64: the top corners of the placed blocks (what a surveyor would pick), BIM frame."""
    from workface.evaluation.dense_quality import placed_meshes

    vertices, _ = placed_meshes(photos, model)
    return np.unique(np.round(vertices[vertices[:, 2] > vertices[:, 2].max() - 1e-6], 6), axis=0)


def control_points_document(points_world: np.ndarray, cameras) -> dict:
    """Each point observed where the true cameras see it (the pixels a user would click)."""
    entries = []
    for point in points_world:
        observations = {}
        for camera in cameras:
            pixels, _ = camera.project(point[None])
            if camera.in_image(pixels)[0]:
                observations[camera.image_name] = pixels[0].tolist()
        entries.append({"world": point.tolist(), "observations": observations})
    return {"points": entries}


@pytest.fixture(scope="module")
def photos_only(cmu_corner_photos, tmp_path_factory):
    """The cmu_corner renders without their cameras file, and the true cameras."""
    photos = tmp_path_factory.mktemp("cmu_control_photos")
    return photos, photos_without_cameras(cmu_corner_photos, photos)


@pytest.fixture(scope="module")
def control_points_file(photos_only, cmu_corner_photos, cmu_corner_ifc, tmp_path_factory):
    _, truth = photos_only
    corners = block_top_corners(cmu_corner_photos, cmu_corner_ifc)
    path = tmp_path_factory.mktemp("control_points") / "control_points.json"
    path.write_text(json.dumps(control_points_document(corners, truth)))
    return path


@pytest.fixture(scope="module")
def reconstructed_by_control_points(photos_only, control_points_file, tmp_path_factory):
    """`workface reconstruct` run once without poses, with control points only."""
    photos, truth = photos_only
    out = tmp_path_factory.mktemp("control_reconstruct") / "asbuilt.ply"
    code = main(["reconstruct", str(photos), "--control-points", str(control_points_file), "-o", str(out)])
    return code, out, truth


def test_control_points_bring_the_sfm_cameras_onto_the_true_centres(reconstructed_by_control_points):
    code, out, truth = reconstructed_by_control_points
    assert code == 0
    assert json.loads((out.parent / "asbuilt_reconstruction.json").read_text())["frame"] == "bim"
    by_name = {c.image_name: c for c in truth}
    cameras = read_cameras(out.parent / "asbuilt_cameras.json")
    assert len(cameras) == 4
    errors = [np.linalg.norm(c.centre_world - by_name[c.image_name].centre_world) for c in cameras]
    assert max(errors) < 0.01


def test_control_points_bring_the_sfm_cloud_onto_the_true_elements(reconstructed_by_control_points,
                                                                  cmu_corner_photos, cmu_corner_ifc):
    from workface.core.io.cloud_files import read_cloud
    from workface.evaluation.dense_quality import placed_meshes

    _, out, _ = reconstructed_by_control_points
    vertices, faces = placed_meshes(cmu_corner_photos, cmu_corner_ifc)
    points = read_cloud(out).points
    near = np.all((points >= vertices.min(axis=0) - 0.02) & (points <= vertices.max(axis=0) + 0.02), axis=1)
    assert near.sum() > 1000
    assert np.median(mesh_distances(points[near], vertices, faces)) < 0.01


def test_the_sparse_model_written_is_in_the_bim_frame_too(reconstructed_by_control_points):
    _, out, truth = reconstructed_by_control_points
    by_name = {c.image_name: c for c in truth}
    for camera in read_cameras(out.parent / "asbuilt_sparse"):
        assert np.linalg.norm(camera.centre_world - by_name[camera.image_name].centre_world) < 0.01


def _write(tmp_path, document) -> str:
    path = tmp_path / "control_points.json"
    path.write_text(document if isinstance(document, str) else json.dumps(document))
    return str(path)


@pytest.mark.parametrize("document, message", [
    ("{\"points\": [", "not valid JSON"),
    ({"points": [{"world": [0, 0], "observations": {}}]}, "world"),
    ({"points": [{"world": [0, 0, 0], "observations": {"cam_00.png": [1, "a"]}}]}, "observations"),
    ({"points": [{"world": [0, 0, float("nan")], "observations": {}}]}, "finite"),
    ({"markers": []}, "points"),
])
def test_malformed_control_point_files_exit_2_before_any_work(photos_only, tmp_path, capsys, document, message):
    photos, _ = photos_only
    out = tmp_path / "asbuilt.ply"
    assert main(["reconstruct", str(photos), "--control-points", _write(tmp_path, document), "-o", str(out)]) == 2
    error = capsys.readouterr().err
    assert error.startswith("workface: error:") and message in error and "Traceback" not in error
    assert not out.exists()


def test_fewer_than_three_control_points_are_refused_before_any_work(photos_only, tmp_path, capsys):
    photos, truth = photos_only
    document = control_points_document(np.array([[0.0, 0.0, 0.194], [0.4, 0.0, 0.194]]), truth)
    out = tmp_path / "asbuilt.ply"
    assert main(["reconstruct", str(photos), "--control-points", _write(tmp_path, document), "-o", str(out)]) == 2
    assert "at least 3 control points" in capsys.readouterr().err
    assert not out.exists()


def test_control_points_naming_absent_images_are_refused(photos_only, tmp_path):
    photos, truth = photos_only
    document = control_points_document(np.array([[0.0, 0.0, 0.194], [0.4, 0.0, 0.194], [0.4, 0.19, 0.194]]), truth)
    document["points"][0]["observations"]["elsewhere.png"] = [10.0, 10.0]
    with pytest.raises(WorkfaceError, match="elsewhere.png"):
        run_reconstruction(photos, None, dense="none", control_points=_write(tmp_path, document),
                           work_dir=tmp_path / "work")


def test_points_seen_in_fewer_than_two_registered_images_do_not_count(reconstructed_by_control_points,
                                                                       control_points_file):
    _, out, _ = reconstructed_by_control_points
    cameras = read_cameras(out.parent / "asbuilt_cameras.json")
    points = read_control_points(control_points_file)
    model = _model_of(cameras)
    one_view_each = [(world, dict(list(observations.items())[:1])) for world, observations in points]
    with pytest.raises(WorkfaceError, match="seen in 2 registered images"):
        sfm.align_to_control_points(model, one_view_each)
    assert sfm.align_to_control_points(model, points).scale == pytest.approx(1.0, abs=1e-3)


def _model_of(cameras):
    """A sparse model holding only ``cameras`` (all align_to_control_points reads)."""
    stats = sfm.SfmStats(len(cameras), [c.image_name for c in cameras], 0, float("nan"), 0.0)
    return sfm.SparseModel(None, cameras, np.empty((0, 3)), np.empty((0, 3)), np.empty(0, np.int64), stats)
