"""Camera rigs: generators, presets from model bounds, JSON, validation."""

import json

import numpy as np
import pytest

from workface.core.cameras.rigs import (
    VISIBILITY_DISTANCE,
    around,
    group,
    read_rig,
    rig_preset,
    tripod,
    validate_rig,
    workface_bbox,
    write_rig,
)
from workface.core.io.camera_files import read_cameras, write_cameras_json
from workface.errors import WorkfaceError

WALL_BBOX = np.array([[0.0, 0.0, 0.0], [6.0, 0.2, 2.4]])  # a wall running along x


def _angles_seen_from(target, rig):
    return np.degrees([np.arctan2(*(v.eye - target)[[1, 0]]) for v in rig.viewpoints])


def test_group_spreads_four_cameras_by_the_given_angle_at_the_given_distance():
    target = np.array([1.0, 2.0, 0.5])
    rig = group(target, direction=[0.0, -1.0, 0.0], distance=2.5, spread_degrees=17.5)
    assert len(rig.viewpoints) == 4
    np.testing.assert_allclose(np.diff(_angles_seen_from(target, rig)), 17.5)
    np.testing.assert_allclose([np.linalg.norm((v.eye - target)[:2]) for v in rig.viewpoints], 2.5)
    assert np.mean(_angles_seen_from(target, rig)) == pytest.approx(-90.0)
    for camera in rig.cameras("test"):
        pixels, depth = camera.project(target[None])
        np.testing.assert_allclose(pixels[0], camera.principal_point, atol=1e-9)


def test_around_places_cameras_at_equal_angles_on_the_circle():
    centre = np.array([3.0, 0.1, 1.0])
    rig = around(centre, radius=4.0, height=1.6, count=8)
    angles = np.sort(_angles_seen_from(centre, rig) % 360.0)
    np.testing.assert_allclose(np.diff(angles), 45.0)
    np.testing.assert_allclose([v.eye[2] for v in rig.viewpoints], 1.6)


def test_tripod_is_twelve_images_of_six_heights_and_a_stereo_baseline():
    rig = tripod(np.array([3.0, 0.1, 1.0]), direction=[0.0, -1.0, 0.0], distance=2.0, base_height=1.0)
    eyes = np.array([v.eye for v in rig.viewpoints])
    assert len(eyes) == 12
    np.testing.assert_allclose(np.unique(np.round(eyes[:, 2], 6)), 1.0 + 0.06 * np.arange(6))
    np.testing.assert_allclose(np.linalg.norm(eyes[0::2] - eyes[1::2], axis=1), 0.12)
    # Raising the column moves the camera without turning it.
    directions = np.array([(v.target - v.eye) / np.linalg.norm(v.target - v.eye) for v in rig.viewpoints])
    np.testing.assert_allclose(directions, directions[[0]].repeat(12, axis=0), atol=1e-12)


def test_group4_faces_the_largest_wall_face_within_the_papers_distances():
    rig = rig_preset("group4", WALL_BBOX)
    target = WALL_BBOX.mean(axis=0)
    eyes = np.array([v.eye for v in rig.viewpoints])
    assert np.all(eyes[:, 1] < WALL_BBOX[0, 1])  # all on the -Y side of the long face
    distances = np.linalg.norm((eyes - target)[:, :2], axis=1)
    assert np.all((distances >= 1.5) & (distances <= 3.0 + 0.1))


def test_around8_cameras_are_within_the_visibility_distance_of_the_nearest_face():
    rig = rig_preset("around8", WALL_BBOX)
    for viewpoint in rig.viewpoints:
        outside = np.maximum(np.maximum(WALL_BBOX[0] - viewpoint.eye, viewpoint.eye - WALL_BBOX[1]), 0.0)
        assert np.linalg.norm(outside) < VISIBILITY_DISTANCE
    assert len(rig.viewpoints) == 8


def test_presets_aim_at_the_workface_when_given():
    focus = np.array([[5.0, 0.0, 0.0], [5.4, 0.2, 0.2]])
    rig = rig_preset("group4", WALL_BBOX, focus)
    for viewpoint in rig.viewpoints:
        np.testing.assert_allclose(viewpoint.target, focus.mean(axis=0))


def test_every_preset_passes_validation():
    boxes = np.array([WALL_BBOX])
    for name in ("group4", "around8", "tripod12"):
        validate_rig(rig_preset(name, WALL_BBOX).cameras("sim-2048"), boxes)


def test_camera_inside_an_element_is_rejected():
    rig = group(WALL_BBOX.mean(axis=0), direction=[0.0, -1.0, 0.0], distance=0.05)
    with pytest.raises(WorkfaceError, match="inside"):
        validate_rig(rig.cameras("test"), np.array([WALL_BBOX]))


def test_camera_looking_away_is_rejected():
    rig = group(np.array([3.0, -10.0, 1.0]), direction=[0.0, 1.0, 0.0], distance=2.0)
    with pytest.raises(WorkfaceError, match="sees none"):
        validate_rig(rig.cameras("test"), np.array([WALL_BBOX]))


def test_rig_json_round_trip(tmp_path):
    rig = rig_preset("tripod12", WALL_BBOX)
    back = read_rig(write_rig(rig, tmp_path / "rig.json"))
    assert back.name == "tripod12"
    for a, b in zip(rig.viewpoints, back.viewpoints):
        assert a.name == b.name
        np.testing.assert_allclose(a.eye, b.eye)
        np.testing.assert_allclose(a.target, b.target)


def test_rig_cameras_survive_the_cameras_json(tmp_path):
    cameras = rig_preset("group4", WALL_BBOX).cameras("zed2i")
    back = read_cameras(write_cameras_json(cameras, tmp_path / "cameras.json"))
    assert [c.image_name for c in back] == ["cam_00.png", "cam_01.png", "cam_02.png", "cam_03.png"]
    np.testing.assert_allclose(back[0].cam_from_world.rotation, cameras[0].cam_from_world.rotation)


@pytest.mark.parametrize("document, message", [
    ("not json", "not a rig JSON"),
    (json.dumps({"format": "something-else"}), "not a rig JSON"),
    (json.dumps({"format": "workface-rig", "version": 1, "cameras": []}), "no cameras"),
    (json.dumps({"format": "workface-rig", "version": 1, "cameras": [{"name": "a", "eye": [0, 0]}]}), "malformed"),
    (json.dumps({"format": "workface-rig", "version": 1,
                 "cameras": [{"name": "a", "eye": [0, 0, 0], "target": [0, 0, 0]}]}), "coincides"),
])
def test_bad_rig_files_give_one_line_errors(tmp_path, document, message):
    path = tmp_path / "rig.json"
    path.write_text(document)
    with pytest.raises(WorkfaceError, match=message):
        read_rig(path)


def test_unknown_preset_is_a_user_error():
    with pytest.raises(WorkfaceError, match="unknown rig preset"):
        rig_preset("group5", WALL_BBOX)


def test_workface_is_the_next_steps_elements():
    boxes = np.array([[[0, 0, 0], [1, 1, 1]], [[2, 0, 0], [3, 1, 1]], [[5, 0, 0], [6, 1, 1]]], dtype=float)
    steps = np.array([1, 2, 2])
    np.testing.assert_allclose(workface_bbox(boxes, steps, 1), [[2, 0, 0], [6, 1, 1]])
    # Plan complete: the last step's elements.
    np.testing.assert_allclose(workface_bbox(boxes, steps, 2), [[2, 0, 0], [6, 1, 1]])
    assert workface_bbox(boxes, np.array([-1, -1, -1]), 0) is None
