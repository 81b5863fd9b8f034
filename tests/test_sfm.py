"""Structure from motion on simulator renders: known poses, unknown poses, and bad photo folders."""

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from render_fixtures import photos_without_cameras

from workface.core.io.camera_files import read_cameras, write_cameras_json
from workface.core.reconstruction import sfm
from workface.errors import WorkfaceError
from workface.jobs.reconstruct import run_reconstruction


@pytest.fixture(scope="module")
def cmu_unknown_poses(cmu_corner_photos, tmp_path_factory):
    """cmu_corner reconstructed without poses, brought into the BIM frame by the true camera centres."""
    photos = tmp_path_factory.mktemp("cmu_photos_only")
    truth = photos_without_cameras(cmu_corner_photos, photos)
    result = run_reconstruction(photos, None, camera_centres={c.image_name: c.centre_world for c in truth},
                                work_dir=tmp_path_factory.mktemp("cmu_unknown_sfm"))
    return result, truth


def test_known_poses_triangulate_every_image_with_subpixel_error(cmu_corner_photos, tmp_path):
    cameras = read_cameras(cmu_corner_photos / "cameras.json")
    names = [c.image_name for c in cameras]
    sfm.extract_and_match(cmu_corner_photos, names, tmp_path / "db.db", cameras)
    model = sfm.triangulate_known_poses(cameras, cmu_corner_photos, tmp_path / "db.db", tmp_path / "sparse")
    assert model.stats.registered_images == names
    assert model.stats.num_points > 500
    assert model.stats.mean_reprojection_error < 1.0
    # Two-view tracks are kept: with four images they are most of the model.
    assert model.stats.track_length_histogram.get(2, 0) > 0
    assert model.track_lengths.min() >= 2
    for kept, given in zip(model.cameras, cameras):
        np.testing.assert_allclose(kept.cam_from_world.rotation, given.cam_from_world.rotation)


def test_unknown_poses_register_all_images_and_land_on_the_true_cameras(cmu_unknown_poses):
    result, truth = cmu_unknown_poses
    assert len(result.sparse.stats.registered_images) >= 4
    assert result.frame == "bim"
    by_name = {c.image_name: c for c in truth}
    for camera in result.cameras:
        assert np.linalg.norm(camera.centre_world - by_name[camera.image_name].centre_world) < 0.01


def test_unknown_pose_cloud_lies_within_a_centimetre_of_the_true_elements(cmu_unknown_poses, cmu_corner_photos,
                                                                         cmu_corner_ifc):
    from test_dense import placed_meshes

    from workface.core.registration.alignment import mesh_distances

    result, _ = cmu_unknown_poses
    vertices, faces = placed_meshes(cmu_corner_photos, cmu_corner_ifc)
    points = result.cloud.points
    near = np.all((points >= vertices.min(axis=0) - 0.02) & (points <= vertices.max(axis=0) + 0.02), axis=1)
    assert near.sum() > 1000
    assert np.median(mesh_distances(points[near], vertices, faces)) < 0.01


def _write_noise_images(folder: Path, sizes) -> list[str]:
    rng = np.random.default_rng(0)
    names = []
    for index, (width, height) in enumerate(sizes):
        names.append(f"img_{index}.png")
        cv2.imwrite(str(folder / names[-1]), rng.integers(0, 255, size=(height, width, 3), dtype=np.uint8))
    return names


def test_photos_without_overlap_are_refused(tmp_path):
    _write_noise_images(tmp_path, [(320, 240), (320, 240)])
    with pytest.raises(WorkfaceError, match="overlap|no 3D points|registered"):
        run_reconstruction(tmp_path, None, dense="none", work_dir=tmp_path / "work")


def test_unreadable_image_is_named(tmp_path):
    _write_noise_images(tmp_path, [(64, 48), (64, 48)])
    (tmp_path / "broken.png").write_bytes(b"\x89PNG not really")
    with pytest.raises(WorkfaceError, match="broken.png"):
        run_reconstruction(tmp_path, None, work_dir=tmp_path / "work")


def test_images_of_different_sizes_under_one_camera_are_refused(tmp_path):
    _write_noise_images(tmp_path, [(64, 48), (80, 60)])
    with pytest.raises(WorkfaceError, match="different sizes under one camera"):
        run_reconstruction(tmp_path, None, work_dir=tmp_path / "work")


def test_cameras_naming_absent_images_are_refused(cmu_corner_photos, tmp_path):
    cameras = read_cameras(cmu_corner_photos / "cameras.json")
    photos = tmp_path / "photos"
    photos.mkdir()
    shutil.copy(cmu_corner_photos / cameras[0].image_name, photos / cameras[0].image_name)
    write_cameras_json(cameras, tmp_path / "cameras.json")
    with pytest.raises(WorkfaceError, match="not in the photo folder"):
        run_reconstruction(photos, tmp_path / "cameras.json", work_dir=tmp_path / "work")


def test_image_size_must_match_its_camera(cmu_corner_photos, tmp_path):
    cameras = read_cameras(cmu_corner_photos / "cameras.json")
    photos = tmp_path / "photos"
    photos.mkdir()
    for camera in cameras:
        image = cv2.imread(str(cmu_corner_photos / camera.image_name))
        cv2.imwrite(str(photos / camera.image_name), cv2.resize(image, (camera.width // 2, camera.height // 2)))
    with pytest.raises(WorkfaceError, match="but its camera says"):
        run_reconstruction(photos, cmu_corner_photos / "cameras.json", work_dir=tmp_path / "work")


def test_an_empty_folder_is_refused(tmp_path):
    with pytest.raises(WorkfaceError, match="no images"):
        sfm.list_images(tmp_path)
