"""A stereo camera's calibration as COLMAP's rig config: written, read back, checked, and matched to image names."""

import json

import numpy as np
import pytest

from workface.core.cameras.camera import camera_preset
from workface.core.cameras.rigs import group, read_rig, tripod, write_rig
from workface.core.cameras.sensor_rig import images_by_sensor, read_rig_config, stereo_rig_config, write_rig_config
from workface.core.transforms import Rigid3
from workface.errors import WorkfaceError


def test_a_stereo_config_reads_back_with_the_baseline_and_the_intrinsics(tmp_path):
    camera = camera_preset("zed2i", "left_00.png", Rigid3.identity())
    configs = read_rig_config(write_rig_config(stereo_rig_config(0.12, camera), tmp_path / "rig_config.json"))
    left, right = configs[0].cameras
    assert left.ref_sensor and not right.ref_sensor
    assert (left.image_prefix, right.image_prefix) == ("left_", "right_")
    np.testing.assert_allclose(right.cam_from_rig.translation, [-0.12, 0.0, 0.0])
    np.testing.assert_allclose(right.cam_from_rig.rotation.matrix(), np.eye(3), atol=1e-12)
    np.testing.assert_allclose(right.camera.params, camera.params)


def test_the_tripod_rig_names_its_images_after_the_sensors_and_keeps_its_baseline(tmp_path):
    rig = tripod(np.zeros(3), direction=[0.0, -1.0, 0.0])
    assert [v.name for v in rig.viewpoints[:4]] == ["left_00", "right_00", "left_01", "right_01"]
    back = read_rig(write_rig(rig, tmp_path / "rig.json"))
    assert back.stereo_baseline == pytest.approx(0.12)
    configs = back.sensor_rig_config("test")
    assert configs[0]["cameras"][1]["cam_from_rig_translation"] == [-0.12, 0.0, 0.0]
    # The left camera of a shot sees the right one baseline metres along its +x.
    left, right = rig.cameras("test")[:2]
    np.testing.assert_allclose(left.cam_from_world.apply(right.centre_world)[0], [0.12, 0.0, 0.0], atol=1e-12)


def test_a_group_of_single_cameras_has_no_rig_config():
    assert group(np.zeros(3), [0.0, -1.0, 0.0]).sensor_rig_config() is None


def test_images_are_grouped_by_sensor_prefix_and_the_rest_kept_apart():
    configs = [_configs()[0]]
    groups = images_by_sensor(configs, ["left_00.png", "right_00.png", "left_01.png", "overview.png"])
    assert groups == [["left_00.png", "left_01.png"], ["right_00.png"], ["overview.png"]]


def test_a_sensor_without_images_is_named():
    with pytest.raises(WorkfaceError, match="'right_'"):
        images_by_sensor(_configs(), ["left_00.png", "cam_00r.png"])


@pytest.mark.parametrize("document, message", [
    ("{not json", "not a COLMAP rig config"),
    ([{"cameras": [{"image_prefix": "left_"}]}], "not a COLMAP rig config"),
    ([{"cameras": [{"image_prefix": "left_", "ref_sensor": True}, {"image_prefix": "right_"}]}],
     "'right_' of rig 1 has no cam_from_rig"),
    ([{"cameras": [{"image_prefix": "left_", "ref_sensor": True}]}], "at least two sensors"),
    ([], "lists no rig"),
])
def test_bad_rig_configs_are_refused_with_the_reason(tmp_path, document, message):
    path = tmp_path / "rig_config.json"
    path.write_text(document if isinstance(document, str) else json.dumps(document))
    with pytest.raises(WorkfaceError, match=message):
        read_rig_config(path)


def test_a_missing_rig_config_is_named(tmp_path):
    with pytest.raises(WorkfaceError, match="rig config not found"):
        read_rig_config(tmp_path / "absent.json")


def _configs():
    import pycolmap

    left = pycolmap.RigConfigCamera(ref_sensor=True, image_prefix="left_")
    right = pycolmap.RigConfigCamera(ref_sensor=False, image_prefix="right_")
    right.cam_from_rig = pycolmap.Rigid3d(pycolmap.Rotation3d(), np.array([-0.12, 0.0, 0.0]))
    return [pycolmap.RigConfig(cameras=[left, right])]
