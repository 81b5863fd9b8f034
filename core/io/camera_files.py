"""Reading and writing cameras: COLMAP models (binary or text) and Workface's cameras JSON.

Workface cameras JSON::

    {
      "format": "workface-cameras",
      "version": 1,
      "cameras": [
        {
          "image": "img_000.png",
          "model": "PINHOLE",
          "width": 2048, "height": 1536,
          "params": [1525.1, 1525.1, 1024.0, 768.0],
          "cam_from_world": {"rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "translation": [0, 0, 0]}
        }
      ]
    }

``params`` are in COLMAP's order for ``model`` (see :mod:`workface.core.cameras.camera`); the pose is
``cam_from_world`` with the rotation as a row-major 3 x 3 matrix.
"""

import os
from pathlib import Path

import numpy as np
import pycolmap

from workface.core.cameras.camera import Camera
from workface.core.io.atomic_files import write_json_atomic
from workface.core.io.json_documents import read_document
from workface.core.transforms import Rigid3
from workface.errors import WorkfaceError

JSON_FORMAT = "workface-cameras"
JSON_VERSION = 1


def is_colmap_model(path: Path) -> bool:
    """Whether ``path`` is a folder holding a COLMAP model (cameras and images, .bin or .txt)."""
    path = Path(path)
    return path.is_dir() and any(
        (path / f"cameras{ext}").is_file() and (path / f"images{ext}").is_file() for ext in (".bin", ".txt"))


def read_cameras(path: str | os.PathLike) -> list[Camera]:
    """Read cameras from a COLMAP model folder or a Workface cameras JSON file.

    Only images with a pose are returned, sorted by image name. A camera that is not a real
    camera's (see :mod:`workface.core.cameras.camera`) is refused, naming the file and the image.
    """
    path = Path(path)
    if not path.exists():
        raise WorkfaceError(f"cameras not found: {path}")
    if path.is_dir():
        if not is_colmap_model(path):
            raise WorkfaceError(f"{path} is a folder but not a COLMAP model (no cameras/images .bin or .txt)")
        reconstruction = _read_reconstruction(path)
        try:
            return cameras_from_reconstruction(reconstruction)
        except WorkfaceError as error:
            raise WorkfaceError(f"{path}: {error}") from error
    return _read_cameras_json(path)


def cameras_from_reconstruction(reconstruction: pycolmap.Reconstruction) -> list[Camera]:
    """The posed images of a ``pycolmap.Reconstruction`` as :class:`Camera` objects, sorted by name."""
    cameras = []
    for image in reconstruction.images.values():
        if not image.has_pose:
            continue
        intrinsics = reconstruction.cameras[image.camera_id]
        pose = image.cam_from_world()
        cameras.append(Camera(
            image_name=image.name,
            model=intrinsics.model.name,
            width=int(intrinsics.width),
            height=int(intrinsics.height),
            params=np.array(intrinsics.params, dtype=np.float64),
            cam_from_world=Rigid3(np.array(pose.rotation.matrix(), dtype=np.float64),
                                  np.array(pose.translation, dtype=np.float64)),
        ))
    return sorted(cameras, key=lambda camera: camera.image_name)


def reconstruction_from_cameras(cameras: list[Camera]) -> pycolmap.Reconstruction:
    """A ``pycolmap.Reconstruction`` with one camera and one posed image per :class:`Camera`.

    Cameras with identical intrinsics share one COLMAP camera, as they would in a COLMAP database.
    """
    reconstruction = pycolmap.Reconstruction()
    camera_ids: dict[tuple, int] = {}
    for image_id, camera in enumerate(cameras, start=1):
        key = (camera.model, camera.width, camera.height, tuple(camera.params))
        if key not in camera_ids:
            camera_ids[key] = len(camera_ids) + 1
            reconstruction.add_camera_with_trivial_rig(pycolmap.Camera(
                model=camera.model, width=camera.width, height=camera.height,
                params=camera.params, camera_id=camera_ids[key]))
        image = pycolmap.Image(name=camera.image_name, camera_id=camera_ids[key], image_id=image_id)
        cam_from_world = pycolmap.Rigid3d(camera.cam_from_world.matrix[:3])
        reconstruction.add_image_with_trivial_frame(image, cam_from_world)
    return reconstruction


def write_colmap_model(cameras: list[Camera], folder: str | os.PathLike, text: bool = True) -> Path:
    """Write ``cameras`` as a COLMAP model (no 3D points) into ``folder``; returns the folder."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    reconstruction = reconstruction_from_cameras(cameras)
    if text:
        reconstruction.write_text(str(folder))
    else:
        reconstruction.write_binary(str(folder))
    return folder


def cameras_to_json(cameras: list[Camera]) -> dict:
    """The Workface cameras JSON document for ``cameras``."""
    return {
        "format": JSON_FORMAT,
        "version": JSON_VERSION,
        "cameras": [
            {
                "image": camera.image_name,
                "model": camera.model,
                "width": camera.width,
                "height": camera.height,
                "params": camera.params.tolist(),
                "cam_from_world": {
                    "rotation": camera.cam_from_world.rotation.tolist(),
                    "translation": camera.cam_from_world.translation.tolist(),
                },
            }
            for camera in cameras
        ],
    }


def write_cameras_json(cameras: list[Camera], path: str | os.PathLike) -> Path:
    """Write ``cameras`` as Workface cameras JSON, atomically; returns the path."""
    return write_json_atomic(path, cameras_to_json(cameras))


def _read_reconstruction(folder: Path) -> pycolmap.Reconstruction:
    try:
        return pycolmap.Reconstruction(str(folder))
    except Exception as error:  # pycolmap raises plain RuntimeError/ValueError on corrupt models
        raise WorkfaceError(f"cannot read the COLMAP model in {folder}: {error}") from error


def _read_cameras_json(path: Path) -> list[Camera]:
    document = read_document(path, JSON_FORMAT, JSON_VERSION, "Workface cameras JSON")
    cameras = []
    for index, entry in enumerate(document.get("cameras", [])):
        try:
            pose = entry["cam_from_world"]
            cameras.append(Camera(
                image_name=str(entry["image"]),
                model=str(entry["model"]),
                width=int(entry["width"]),
                height=int(entry["height"]),
                params=np.array(entry["params"], dtype=np.float64),
                cam_from_world=Rigid3(np.array(pose["rotation"], dtype=np.float64),
                                      np.array(pose["translation"], dtype=np.float64)),
            ))
        except (KeyError, TypeError, ValueError) as error:
            raise WorkfaceError(f"{path}: camera {index} is malformed ({error!r})") from error
        except WorkfaceError as error:
            raise WorkfaceError(f"{path}: {error}") from error
    if not cameras:
        raise WorkfaceError(f"{path} lists no cameras")
    return sorted(cameras, key=lambda camera: camera.image_name)
