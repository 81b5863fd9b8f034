"""Cameras follow COLMAP's conventions, and survive COLMAP and JSON round trips."""

import json

import numpy as np
import pycolmap
import pytest

from workface.core.cameras.camera import Camera, cam_from_world_look_at, camera_preset
from workface.core.io.camera_files import read_cameras, write_cameras_json, write_colmap_model
from workface.core.transforms import Rigid3
from workface.errors import WorkfaceError

MODELS = {
    "SIMPLE_PINHOLE": [800.0, 320.0, 240.0],
    "PINHOLE": [800.0, 780.0, 321.0, 239.0],
    "SIMPLE_RADIAL": [800.0, 320.0, 240.0, -0.08],
    "RADIAL": [800.0, 320.0, 240.0, -0.1, 0.03],
    "OPENCV": [800.0, 790.0, 320.0, 240.0, -0.1, 0.02, 0.001, -0.002],
}


def random_points_in_front(rng, n=200):
    return np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-0.8, 0.8, n), rng.uniform(1.5, 6, n)])


@pytest.mark.parametrize("model", MODELS)
def test_projection_matches_colmap(model):
    rng = np.random.default_rng(1)
    cam_from_world = cam_from_world_look_at([3.0, -2.0, 1.5], [0.0, 0.0, 0.5])
    camera = Camera("a.png", model, 640, 480, MODELS[model], cam_from_world)
    points_world = rng.uniform(-1, 1, (100, 3)) * [1, 1, 0.5] + [0, 0, 0.5]
    pixels, depth = camera.project(points_world)
    colmap_camera = pycolmap.Camera(model=model, width=640, height=480, params=MODELS[model])
    points_cam = points_world @ cam_from_world.rotation.T + cam_from_world.translation
    expected = colmap_camera.img_from_cam(points_cam)
    np.testing.assert_allclose(pixels, expected, atol=1e-6)
    np.testing.assert_allclose(depth, points_cam[:, 2])


@pytest.mark.parametrize("model", MODELS)
def test_rays_invert_projection(model):
    rng = np.random.default_rng(2)
    cam_from_world = cam_from_world_look_at([0.0, -4.0, 2.0], [0.0, 0.0, 0.0])
    camera = Camera("a.png", model, 640, 480, MODELS[model], cam_from_world)
    points_cam = random_points_in_front(rng) * [0.5, 0.5, 1]
    points_world = (points_cam - cam_from_world.translation) @ cam_from_world.rotation
    pixels, depth = camera.project(points_world)
    rays = camera.rays_world(pixels)
    reconstructed = camera.centre_world + rays * (depth / (rays @ camera.viewing_direction_world))[:, None]
    np.testing.assert_allclose(reconstructed, points_world, atol=1e-6)


def test_points_behind_the_camera_project_to_nan():
    camera = camera_preset("test", "a.png", Rigid3.identity())
    pixels, depth = camera.project([[0.0, 0.0, -1.0], [0.0, 0.0, 2.0]])
    assert np.isnan(pixels[0]).all() and depth[0] < 0
    np.testing.assert_allclose(pixels[1], camera.principal_point)


def test_look_at_puts_the_target_at_the_principal_point_with_world_up_pointing_up_in_the_image():
    cam_from_world = cam_from_world_look_at([5.0, 1.0, 1.7], [0.0, 0.0, 0.4])
    camera = camera_preset("sim-2048", "a.png", cam_from_world)
    pixels, depth = camera.project([[0.0, 0.0, 0.4], [0.0, 0.0, 1.4]])
    np.testing.assert_allclose(pixels[0], camera.principal_point, atol=1e-9)
    assert pixels[1, 1] < pixels[0, 1]
    np.testing.assert_allclose(camera.centre_world, [5.0, 1.0, 1.7])


def test_presets_match_the_papers_table_1():
    camera = camera_preset("zed2i", "a.png", Rigid3.identity())
    assert (camera.width, camera.height) == (2208, 1242)
    np.testing.assert_allclose(camera.params, [1063.6, 1063.6, 1107.2, 632.1])
    large = camera_preset("sim-2048", "a.png", Rigid3.identity())
    for name in ("test", "sim-1024"):
        small = camera_preset(name, "a.png", Rigid3.identity())
        assert small.width / small.focal_lengths[0] == pytest.approx(large.width / large.focal_lengths[0])


def make_rig():
    cameras = []
    for index, angle in enumerate(np.linspace(0, np.pi, 4)):
        cam_from_world = cam_from_world_look_at([3 * np.cos(angle), 3 * np.sin(angle), 1.6], [0, 0, 0.5])
        cameras.append(Camera(f"img_{index:03d}.png", "OPENCV", 640, 480, MODELS["OPENCV"], cam_from_world))
    return cameras


@pytest.mark.parametrize("text", [True, False])
def test_colmap_model_round_trip(tmp_path, text):
    cameras = make_rig()
    write_colmap_model(cameras, tmp_path / "sparse", text=text)
    loaded = read_cameras(tmp_path / "sparse")
    assert [c.image_name for c in loaded] == [c.image_name for c in cameras]
    for original, again in zip(cameras, loaded):
        assert again.model == "OPENCV"
        np.testing.assert_allclose(again.params, original.params)
        np.testing.assert_allclose(again.cam_from_world.rotation, original.cam_from_world.rotation, atol=1e-12)
        np.testing.assert_allclose(again.cam_from_world.translation, original.cam_from_world.translation, atol=1e-12)


def test_cameras_json_round_trip(tmp_path):
    cameras = make_rig()
    path = write_cameras_json(cameras, tmp_path / "cameras.json")
    assert json.loads(path.read_text())["format"] == "workface-cameras"
    loaded = read_cameras(path)
    for original, again in zip(cameras, loaded):
        np.testing.assert_allclose(again.cam_from_world.rotation, original.cam_from_world.rotation)
        np.testing.assert_allclose(again.centre_world, original.centre_world)


@pytest.mark.parametrize("content", ["not json", '{"format": "other"}',
                                     '{"format": "workface-cameras", "version": 1, "cameras": [{"image": "a.png"}]}'])
def test_bad_cameras_file_is_a_clear_error(tmp_path, content):
    path = tmp_path / "cameras.json"
    path.write_text(content)
    with pytest.raises(WorkfaceError):
        read_cameras(path)


def test_a_folder_without_a_colmap_model_is_a_clear_error(tmp_path):
    with pytest.raises(WorkfaceError, match="not a COLMAP model"):
        read_cameras(tmp_path)


def test_a_non_rotation_is_rejected():
    with pytest.raises(WorkfaceError, match="rotation"):
        Camera("a.png", "PINHOLE", 640, 480, [1, 1, 1, 1], Rigid3(np.diag([1.0, 1.0, -1.0]), np.zeros(3)))
