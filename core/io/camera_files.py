"""Reading and writing cameras: Workface's cameras JSON, COLMAP models (binary or text), and the exports of
photogrammetry tools: Metashape's cameras XML (:mod:`~workface.core.io.metashape_cameras`), RealityCapture's
registration CSV and XMP sidecars (:mod:`~workface.core.io.realitycapture_cameras`).

:func:`read_camera_file` tells them apart by content, not by name: a folder holding ``cameras`` and ``images``
(``.bin``, read by :mod:`~workface.core.io.colmap_binary_cameras`, or ``.txt``, read by pycolmap) or
RealityCapture sidecars; a file opening with ``{`` (JSON), ``<document>...<chunk>`` (Metashape),
RealityCapture's ``xcr`` namespace (XMP) or ``#name,`` (CSV); a COLMAP model's own ``cameras``/``images`` file
stands for its folder. pycolmap (0.1 to 0.4 s to load) is imported only to read or write a COLMAP text model, so
that reading the other formats does not load it.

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
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from workface.core.cameras.camera import Camera
from workface.core.io.atomic_files import write_json_atomic
from workface.core.io.colmap_binary_cameras import read_colmap_binary_cameras
from workface.core.io.json_documents import read_document
from workface.core.io.metashape_cameras import is_metashape_xml, read_metashape_cameras
from workface.core.io.realitycapture_cameras import (
    is_realitycapture_csv,
    is_realitycapture_xmp,
    read_realitycapture_csv,
    read_realitycapture_xmp,
)
from workface.core.transforms import Rigid3
from workface.errors import WorkfaceError

if TYPE_CHECKING:
    import pycolmap

JSON_FORMAT = "workface-cameras"
JSON_VERSION = 1
#: The cameras files Workface reads, as messages name them.
FORMATS = ("a Workface cameras JSON file, a COLMAP model folder (cameras and images, .bin or .txt), Metashape's "
           "cameras XML, RealityCapture's registration CSV, or RealityCapture XMP sidecars (a file, or the "
           "folder of the photos and their .xmp files)")
#: The bytes read to tell the formats apart.
_HEAD_BYTES = 4096
_COLMAP_FILES = ("cameras.bin", "images.bin", "cameras.txt", "images.txt")


@dataclass(frozen=True)
class CameraFile:
    """What a cameras file holds.

    Attributes
    ----------
    format : str
        ``workface-json``, ``colmap-binary``, ``colmap-text``, ``metashape-xml``, ``realitycapture-csv`` or
        ``realitycapture-xmp``.
    cameras : list of Camera
        The posed cameras, sorted by image name.
    skipped : list of str
        The images the file lists without a pose (not aligned), which are left out.
    """

    format: str
    cameras: list[Camera]
    skipped: list[str] = field(default_factory=list)


def read_cameras(path: str | os.PathLike, image_folder: str | os.PathLike | None = None) -> list[Camera]:
    """The posed cameras of any cameras file Workface reads (see :func:`read_camera_file`), sorted by image name."""
    return read_camera_file(path, image_folder).cameras


def read_camera_file(path: str | os.PathLike, image_folder: str | os.PathLike | None = None) -> CameraFile:
    """Read a cameras file of any format Workface takes (:data:`FORMATS`), told apart by content.

    Parameters
    ----------
    path : path-like
        The file, or a COLMAP model folder, or a folder of RealityCapture XMP sidecars.
    image_folder : path-like, optional
        The photos: RealityCapture's files hold no image size, which is read from them, and Metashape's
        labels may lack the file extension. Default: the file's own folder.

    A camera that is not a real camera's (see :mod:`workface.core.cameras.camera`) is refused, naming the
    file and the image; a damaged file is refused naming the line, record or field.
    """
    path = Path(path)
    if not path.exists():
        raise WorkfaceError(f"cameras not found: {path}")
    if path.is_file() and path.name in _COLMAP_FILES:
        path = path.parent
    if path.is_dir():
        return _read_folder(path, image_folder)
    try:
        with path.open("rb") as stream:
            head = stream.read(_HEAD_BYTES)
    except OSError as error:
        raise WorkfaceError(f"cannot read {path}: {error.strerror or error}") from error
    if is_realitycapture_xmp(head):
        return _camera_file("realitycapture-xmp", read_realitycapture_xmp([path], image_folder))
    if is_metashape_xml(head):
        return _camera_file("metashape-xml", read_metashape_cameras(path, _image_names(path.parent, image_folder)))
    if is_realitycapture_csv(head):
        return _camera_file("realitycapture-csv", read_realitycapture_csv(path, image_folder))
    if not head.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"{"):
        raise WorkfaceError(f"{path} is not a cameras file Workface reads; it takes {FORMATS}")
    return CameraFile("workface-json", _read_cameras_json(path))


def _read_folder(path: Path, image_folder) -> CameraFile:
    extension = _colmap_extension(path)
    if extension == ".bin":
        return _camera_file("colmap-binary", read_colmap_binary_cameras(path))
    if extension == ".txt":
        reconstruction = _read_text_reconstruction(path)
        try:
            return CameraFile("colmap-text", cameras_from_reconstruction(reconstruction),
                              sorted(image.name for image in reconstruction.images.values() if not image.has_pose))
        except WorkfaceError as error:
            raise WorkfaceError(f"{path}: {error}") from error
    sidecars = [candidate for candidate in sorted(path.glob("*.xmp")) if candidate.is_file()]
    if not sidecars:
        raise WorkfaceError(f"{path} is a folder but not a COLMAP model (no cameras/images .bin or .txt) nor "
                            "photos with RealityCapture XMP sidecars (no .xmp files)")
    return _camera_file("realitycapture-xmp", read_realitycapture_xmp(sidecars, image_folder))


def _camera_file(file_format: str, read: tuple[list[Camera], list[str]]) -> CameraFile:
    cameras, skipped = read
    return CameraFile(file_format, sorted(cameras, key=lambda camera: camera.image_name), sorted(skipped))


def _colmap_extension(path: Path) -> str | None:
    """``.bin`` or ``.txt`` when ``path`` is a folder holding a COLMAP model of that kind (binary first, as
    COLMAP reads it), else None."""
    if not path.is_dir():
        return None
    return next((ext for ext in (".bin", ".txt")
                 if (path / f"cameras{ext}").is_file() and (path / f"images{ext}").is_file()), None)


def _image_names(folder: Path, image_folder) -> list[str]:
    """The file names in the photo folder (``image_folder``, else ``folder``)."""
    folder = Path(image_folder) if image_folder is not None else folder
    try:
        return sorted(entry.name for entry in folder.iterdir() if entry.is_file())
    except OSError as error:
        raise WorkfaceError(f"cannot list the photo folder {folder}: {error.strerror or error}") from error


def cameras_from_reconstruction(reconstruction: "pycolmap.Reconstruction") -> list[Camera]:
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


def reconstruction_from_cameras(cameras: list[Camera]) -> "pycolmap.Reconstruction":
    """A ``pycolmap.Reconstruction`` with one camera and one posed image per :class:`Camera`.

    Cameras with identical intrinsics share one COLMAP camera, as they would in a COLMAP database.
    """
    import pycolmap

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


def _read_text_reconstruction(folder: Path) -> "pycolmap.Reconstruction":
    """The text model in ``folder``; without its points3D.txt (cameras need none), read from a copy with an
    empty one, since pycolmap reads a model only whole."""
    if (folder / "points3D.txt").is_file():
        return _read_reconstruction(folder)
    with tempfile.TemporaryDirectory(prefix="workface-colmap-") as temporary:
        for name in ("cameras.txt", "images.txt", "rigs.txt", "frames.txt"):
            if (folder / name).is_file():
                shutil.copyfile(folder / name, Path(temporary) / name)
        (Path(temporary) / "points3D.txt").write_text("")
        try:
            return _read_reconstruction(Path(temporary))
        except WorkfaceError as error:
            raise WorkfaceError(str(error).replace(temporary, str(folder))) from error


def _read_reconstruction(folder: Path) -> "pycolmap.Reconstruction":
    import pycolmap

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
