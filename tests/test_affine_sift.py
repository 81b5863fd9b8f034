"""Photos too far apart for SIFT register on affine SIFT: its features land in the photo's pixels, in
COLMAP's descriptor layout, and 8 photos 45 degrees apart around a work face map with their cameras in place,
in the evening light too once the photos are equalised."""

import cv2
import numpy as np
import pytest
from render_fixtures import photos_without_cameras

from workface.core.reconstruction import sfm
from workface.core.reconstruction.affine_sift import MAX_IMAGE_SIZE, affine_sift, colmap_descriptors, equalized
from workface.core.registration.alignment import similarity_umeyama


def _blobs(width: int, height: int) -> np.ndarray:
    """A ``(height, width) uint8`` grey image of scattered dark discs on a light ground."""
    rng = np.random.default_rng(0)
    rows, columns = np.mgrid[0:height, 0:width]
    image = np.full((height, width), 200.0)
    for x, y, radius in zip(rng.uniform(0, width, 60), rng.uniform(0, height, 60), rng.uniform(4, 12, 60)):
        image[(columns - x) ** 2 + (rows - y) ** 2 < radius ** 2] = 40.0
    return image.astype(np.uint8)


def test_affine_sift_of_a_photo_larger_than_simulated_gives_keypoints_in_the_photos_pixels():
    width, height = int(1.5 * MAX_IMAGE_SIZE), 200
    keypoints, descriptors = affine_sift(_blobs(width, height))
    assert len(keypoints) == len(descriptors) > 50
    assert keypoints.dtype == np.float32 and descriptors.dtype == np.uint8
    assert keypoints[:, 0].max() > MAX_IMAGE_SIZE and keypoints[:, 0].max() <= width
    assert keypoints[:, 1].min() >= 0 and keypoints[:, 1].max() <= height


def test_an_image_without_texture_has_no_affine_sift_features():
    keypoints, descriptors = affine_sift(np.full((120, 160), 128, np.uint8))
    assert keypoints.shape == (0, 4) and descriptors.shape == (0, 128)


def test_equalizing_a_photo_of_the_evening_light_gives_affine_sift_many_more_features(
        cmu_corner_around8_evening_photos):
    photo = cv2.imread(str(cmu_corner_around8_evening_photos / "cam_03.png"), cv2.IMREAD_GRAYSCALE)
    flat = equalized(photo)
    assert flat.shape == photo.shape and flat.dtype == np.uint8
    assert len(affine_sift(flat)[0]) > 3 * len(affine_sift(photo)[0])


def test_descriptors_are_stored_as_colmap_stores_rootsift():
    descriptors = np.random.default_rng(0).uniform(0, 100, (5, 128)).astype(np.float32)
    stored = colmap_descriptors(descriptors)
    assert stored.dtype == np.uint8
    np.testing.assert_allclose(np.linalg.norm(stored / 512.0, axis=1), 1.0, atol=0.01)


@pytest.fixture(scope="module")
def around8_model(cmu_corner_around8_photos, tmp_path_factory):
    """The SfM model of the around8 photos reconstructed without their cameras, and the true cameras."""
    return _mapped_without_cameras(cmu_corner_around8_photos, tmp_path_factory.mktemp("around8_sfm"))


def test_photos_45_degrees_apart_register_on_affine_sift(around8_model):
    model, truth = around8_model
    assert model.stats.features == "affine-sift"
    assert model.stats.registered_images == sorted(camera.image_name for camera in truth)


def test_cameras_registered_on_affine_sift_stand_where_they_were_rendered(around8_model):
    assert _camera_errors(*around8_model).max() < 0.05


def _camera_errors(model, truth) -> np.ndarray:
    """Distances (m) of the model's camera centres from the rendered ones, after the best similarity."""
    true_centres = {camera.image_name: camera.centre_world for camera in truth}
    centres = np.array([camera.centre_world for camera in model.cameras])
    expected = np.array([true_centres[camera.image_name] for camera in model.cameras])
    world_from_model = similarity_umeyama(centres, expected)
    return np.linalg.norm(world_from_model.apply(centres) - expected, axis=1)


def _mapped_without_cameras(photos_with_cameras, work):
    """The SfM model of photos reconstructed without their cameras, and the true cameras."""
    photos = work / "photos"
    photos.mkdir()
    truth = photos_without_cameras(photos_with_cameras, photos)
    names = sfm.list_images(photos)
    sfm.extract_and_match(photos, names, work / "database.db", quality="high")
    return sfm.map_photos_without_poses(len(names), photos, work / "database.db", work / "sparse"), truth


def test_photos_45_degrees_apart_in_the_evening_register_on_affine_sift_of_the_photos_equalised(
        cmu_corner_around8_evening_photos, tmp_path):
    model, truth = _mapped_without_cameras(cmu_corner_around8_evening_photos, tmp_path)
    assert model.stats.features == "affine-sift-equalized"
    assert model.stats.registered_images == sorted(camera.image_name for camera in truth)
    assert _camera_errors(model, truth).max() < 0.05
