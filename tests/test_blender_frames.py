"""Blender camera settings <-> COLMAP cameras, checked against Blender's own projection."""

import numpy as np
import pytest

from workface.core.cameras.blender_frames import (
    BlenderCamera,
    blender_from_camera,
    cam_from_world_from_matrix_world,
    camera_from_blender,
    matrix_world_from_cam_from_world,
)
from workface.core.cameras.camera import Camera, cam_from_world_look_at, camera_preset
from workface.core.transforms import Rigid3
from workface.errors import WorkfaceError


def _camera(preset="sim-2048", eye=(3.0, -4.0, 1.7), target=(0.5, 0.2, 0.6)):
    cam_from_world = cam_from_world_look_at(np.array(eye), np.array(target))
    return camera_preset(preset, "a.png", cam_from_world)


def test_blender_camera_looks_down_minus_z_with_y_up():
    camera = _camera()
    matrix_world = matrix_world_from_cam_from_world(camera.cam_from_world)
    np.testing.assert_allclose(-matrix_world[:3, 2], camera.viewing_direction_world, atol=1e-12)
    # Blender's +Y (image up) is COLMAP's -Y (image down).
    np.testing.assert_allclose(matrix_world[:3, 1], -camera.cam_from_world.rotation[1], atol=1e-12)
    np.testing.assert_allclose(matrix_world[:3, 3], camera.centre_world, atol=1e-12)


def test_cam_from_world_is_matrix_world_inverted_with_y_and_z_flipped():
    camera = _camera()
    matrix_world = matrix_world_from_cam_from_world(camera.cam_from_world)
    expected_rotation = np.diag([1.0, -1.0, -1.0]) @ matrix_world[:3, :3].T
    np.testing.assert_allclose(camera.cam_from_world.rotation, expected_rotation, atol=1e-12)
    np.testing.assert_allclose(camera.cam_from_world.translation, -expected_rotation @ matrix_world[:3, 3], atol=1e-12)


def test_scale_in_matrix_world_is_ignored():
    camera = _camera()
    matrix_world = matrix_world_from_cam_from_world(camera.cam_from_world)
    matrix_world[:3, :3] *= 2.5
    cam_from_world = cam_from_world_from_matrix_world(matrix_world)
    np.testing.assert_allclose(cam_from_world.rotation, camera.cam_from_world.rotation, atol=1e-12)
    np.testing.assert_allclose(cam_from_world.translation, camera.cam_from_world.translation, atol=1e-12)


@pytest.mark.parametrize("preset", ["sim-2048", "sim-1024", "zed2i", "test"])
def test_round_trip_keeps_intrinsics_and_pose(preset):
    camera = _camera(preset)
    back = camera_from_blender(blender_from_camera(camera), camera.image_name)
    np.testing.assert_allclose(back.params, camera.params, atol=1e-9)
    np.testing.assert_allclose(back.cam_from_world.rotation, camera.cam_from_world.rotation, atol=1e-12)
    np.testing.assert_allclose(back.cam_from_world.translation, camera.cam_from_world.translation, atol=1e-12)


def test_zed2i_off_centre_principal_point_becomes_lens_shift():
    blender_camera = blender_from_camera(_camera("zed2i"))
    # c = (1107.2, 632.1) on 2208 x 1242: right of centre (shift -x) and below centre (shift -y).
    assert blender_camera.shift_x == pytest.approx((1104.0 - 1107.2) / 2208)
    assert blender_camera.shift_y == pytest.approx((632.1 - 621.0) / 2208)


def test_portrait_image_fits_the_sensor_vertically():
    camera = Camera("p.png", "PINHOLE", 480, 640, [500.0, 500.0, 240.0, 320.0], Rigid3.identity())
    blender_camera = blender_from_camera(camera)
    assert blender_camera.sensor_fit == "VERTICAL"
    np.testing.assert_allclose(camera_from_blender(blender_camera, "p.png").params, camera.params)


def test_distorted_or_non_square_cameras_are_refused():
    distorted = Camera("d.png", "SIMPLE_RADIAL", 640, 480, [500.0, 320.0, 240.0, 0.1], Rigid3.identity())
    with pytest.raises(WorkfaceError, match="distortion"):
        blender_from_camera(distorted)
    stretched = Camera("s.png", "PINHOLE", 640, 480, [500.0, 520.0, 320.0, 240.0], Rigid3.identity())
    with pytest.raises(WorkfaceError, match="square"):
        blender_from_camera(stretched)


def test_projection_matches_blender_world_to_camera_view():
    """A world point lands on the pixel Blender's own projection (world_to_camera_view) gives."""
    bpy = pytest.importorskip("bpy")
    import mathutils
    from bpy_extras.object_utils import world_to_camera_view

    camera = _camera("zed2i")
    settings = blender_from_camera(camera)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = settings.width, settings.height
    scene.render.resolution_percentage = 100
    data = bpy.data.cameras.new("c")
    data.lens, data.sensor_width, data.sensor_fit = settings.lens, settings.sensor_width, settings.sensor_fit
    data.shift_x, data.shift_y = settings.shift_x, settings.shift_y
    obj = bpy.data.objects.new("c", data)
    obj.matrix_world = mathutils.Matrix(settings.matrix_world.tolist())
    scene.collection.objects.link(obj)
    bpy.context.view_layer.update()
    points = np.random.default_rng(1).uniform([-0.5, -0.5, 0.0], [1.5, 1.5, 1.5], size=(20, 3))
    pixels, _ = camera.project(points)
    for point, pixel in zip(points, pixels):
        ndc = world_to_camera_view(scene, obj, mathutils.Vector(point))
        # Blender's view coordinates: (0, 0) bottom-left, (1, 1) top-right of the frame.
        blender_pixel = np.array([ndc.x * settings.width, (1.0 - ndc.y) * settings.height])
        np.testing.assert_allclose(pixel, blender_pixel, atol=1e-3)


def test_blender_camera_rejects_unknown_sensor_fit():
    with pytest.raises(WorkfaceError, match="sensor fit"):
        BlenderCamera(np.eye(4), 50.0, 36.0, "DIAGONAL", 0.0, 0.0, 640, 480)
