"""A multi-camera rig's fixed geometry (a stereo camera's factory calibration) in COLMAP's rig config.

A stereo camera such as the ZED 2i takes a left and a right image at once, a known baseline
apart. Structure from motion that knows this registers both images of a shot together, finds
poses where the views are only a few degrees apart (the paper's tripod sets: at most 9°, below
COLMAP's 16° for a first pair), and comes out in metres. The file is COLMAP's
``rig_config.json`` (the input of its ``rig_configurator``)::

    [{"cameras": [
        {"image_prefix": "left_", "ref_sensor": true},
        {"image_prefix": "right_", "cam_from_rig_rotation": [1, 0, 0, 0],
         "cam_from_rig_translation": [-0.12, 0, 0]}
    ]}]

Images belong to a sensor by name prefix, and images whose names agree after the prefix
(``left_03.png``, ``right_03.png``) are one shot. Rotations are quaternions ``[w, x, y, z]``.
A sensor may also give its intrinsics (``"camera_model_name": "PINHOLE", "camera_params": [fx, fy,
cx, cy]``); they are then held fixed. pycolmap is imported only to read a config, so the simulator
(in Blender) can write one without it.
"""

import os
from pathlib import Path
from typing import TYPE_CHECKING

from workface.core.cameras.camera import Camera
from workface.core.io.atomic_files import write_json_atomic
from workface.errors import WorkfaceError

if TYPE_CHECKING:
    import pycolmap

#: The file name the simulator gives a stereo set's rig config, beside the photos.
RIG_CONFIG_NAME = "rig_config.json"
#: Image name prefixes of a stereo camera's two sensors, as the simulator names them.
LEFT_PREFIX = "left_"
RIGHT_PREFIX = "right_"


def stereo_rig_config(baseline: float, camera: Camera | None = None) -> list[dict]:
    """Rig config JSON of a stereo camera: the right sensor ``baseline`` m along the left one's +x.

    With ``camera``, both sensors get its intrinsics (a factory calibration); without, SfM estimates them.
    """
    if not baseline > 0:
        raise WorkfaceError("a stereo baseline must be positive")
    intrinsics = {} if camera is None else {"camera_model_name": camera.model,
                                            "camera_params": [float(p) for p in camera.params]}
    return [{"cameras": [
        {"image_prefix": LEFT_PREFIX, "ref_sensor": True, **intrinsics},
        {"image_prefix": RIGHT_PREFIX, "cam_from_rig_rotation": [1.0, 0.0, 0.0, 0.0],
         "cam_from_rig_translation": [-float(baseline), 0.0, 0.0], **intrinsics},
    ]}]


def write_rig_config(configs: list[dict], path: str | os.PathLike) -> Path:
    """Write a rig config JSON atomically; returns the path."""
    return write_json_atomic(path, configs)


def read_rig_config(path: str | os.PathLike) -> list["pycolmap.RigConfig"]:
    """Read a rig config, checked: one reference sensor per rig, every other sensor's pose given.

    Raises
    ------
    WorkfaceError
        When the file is missing, not a rig config, or leaves a sensor's pose to be guessed.
    """
    import pycolmap

    path = Path(path)
    if not path.is_file():
        raise WorkfaceError(f"rig config not found: {path}")
    try:
        configs = pycolmap.read_rig_config(path)
    except (RuntimeError, ValueError) as error:
        raise WorkfaceError(f"{path} is not a COLMAP rig config: {str(error).splitlines()[0]}") from error
    if not configs:
        raise WorkfaceError(f"{path} lists no rig")
    for number, config in enumerate(configs, start=1):
        prefixes = [camera.image_prefix for camera in config.cameras]
        if len(prefixes) < 2 or any(not prefix for prefix in prefixes):
            raise WorkfaceError(f"{path}: rig {number} needs at least two sensors, each with an image_prefix")
        for camera in config.cameras:
            if not camera.ref_sensor and camera.cam_from_rig is None:
                # Without it the rig fixes neither the relative pose nor the scale.
                raise WorkfaceError(f"{path}: sensor {camera.image_prefix!r} of rig {number} has no "
                                    "cam_from_rig_rotation / cam_from_rig_translation")
    return configs


def images_by_sensor(configs: list["pycolmap.RigConfig"], image_names: list[str]) -> list[list[str]]:
    """The images of each sensor of every rig, in the config's order, then the images of no rig.

    Each group becomes one COLMAP camera, as a rig's sensors must be distinct cameras.

    Raises
    ------
    WorkfaceError
        When a sensor has no image (a misspelt prefix, or the wrong folder).
    """
    groups, claimed = [], set()
    for config in configs:
        for camera in config.cameras:
            names = [name for name in image_names if name.startswith(camera.image_prefix) and name not in claimed]
            if not names:
                raise WorkfaceError(f"no image name starts with the rig sensor prefix {camera.image_prefix!r}")
            claimed.update(names)
            groups.append(names)
    rest = [name for name in image_names if name not in claimed]
    return groups + ([rest] if rest else [])
