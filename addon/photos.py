"""Photos as camera objects: each at its pose, with the photo as its background image.

So the planner sees where each photo was taken, and, looking through a camera, the photo over
the model. The poses come from a COLMAP model or a Workface cameras JSON
(``workface.core.io.camera_files.read_cameras``); the conversion to Blender's camera frame is
``workface.core.cameras.blender_frames``.
"""

import dataclasses
import os
from pathlib import Path

import bpy
import numpy as np
from mathutils import Matrix

from workface.core.cameras import blender_frames
from workface.core.cameras.camera import Camera
from workface.errors import WorkfaceError

PHOTOS_COLLECTION = "Workface photos"
PHOTO_KEY = "workface_photo"
CAMERA_JSON_NAMES = ("cameras.json",)
COLMAP_FOLDERS = ("sparse/0", "sparse", "colmap")


def find_cameras(photos_dir: Path, cameras_path: Path | None) -> Path:
    """The cameras file or COLMAP folder to use: ``cameras_path``, else one found in ``photos_dir``."""
    if cameras_path is not None:
        if not cameras_path.exists():
            raise WorkfaceError(f"{cameras_path}: no such cameras file or COLMAP model folder")
        return cameras_path
    candidates = [photos_dir / name for name in CAMERA_JSON_NAMES] + [photos_dir / name for name in COLMAP_FOLDERS]
    for candidate in candidates:
        if candidate.exists() and (candidate.is_file() or any(candidate.glob("cameras.*"))):
            return candidate
    raise WorkfaceError(f"{photos_dir}: no cameras.json or COLMAP model (sparse/0) found: choose the cameras file")


def load_photo_cameras(photos_dir: str | os.PathLike,
                       cameras_path: str | os.PathLike | None = None) -> tuple[list[Camera], Path]:
    """The cameras of the photos in ``photos_dir`` whose image files exist; WorkfaceError if none do."""
    # Imported on use: camera_io loads pycolmap, a second or more at add-on start-up otherwise.
    from workface.core.io.camera_files import read_cameras

    photos_dir = Path(photos_dir)
    if not photos_dir.is_dir():
        raise WorkfaceError(f"{photos_dir}: not a folder of photos")
    source = find_cameras(photos_dir, Path(cameras_path) if cameras_path else None)
    cameras = [c for c in read_cameras(source) if (photos_dir / c.image_name).is_file()]
    if not cameras:
        raise WorkfaceError(f"{photos_dir}: none of the images named in {source.name} are in the folder")
    return cameras, source


def renderable(camera: Camera) -> tuple[Camera, bool]:
    """``camera`` as a square-pixel pinhole Blender can show, and whether that changed it.

    Real photos carry lens distortion, which a Blender camera cannot reproduce; shown through the
    pinhole part of their intrinsics they still line up with the model near the image centre.
    """
    fx, fy = camera.focal_lengths
    if not np.any(camera.distortion) and np.isclose(fx, fy, rtol=1e-9):
        return camera, False
    cx, cy = camera.principal_point
    focal = 0.5 * (fx + fy)
    return dataclasses.replace(camera, model="PINHOLE", params=np.array([focal, focal, cx, cy])), True


def camera_object(camera: Camera, photos_dir: Path, collection):
    """A camera object at ``camera``'s pose, showing its photo as background image."""
    settings = blender_frames.blender_from_camera(renderable(camera)[0])
    data = bpy.data.cameras.new(Path(camera.image_name).stem)
    data.lens = settings.lens
    data.sensor_width = settings.sensor_width
    data.sensor_fit = settings.sensor_fit
    data.shift_x = settings.shift_x
    data.shift_y = settings.shift_y
    data.clip_start = 0.05
    data.clip_end = 500.0
    data.display_size = 0.3
    background = data.background_images.new()
    background.image = bpy.data.images.load(str(photos_dir / camera.image_name), check_existing=True)
    background.alpha = 0.6
    data.show_background_images = True
    obj = bpy.data.objects.new(data.name, data)
    obj.matrix_world = Matrix(settings.matrix_world.tolist())
    obj[PHOTO_KEY] = camera.image_name
    obj["workface_resolution"] = (camera.width, camera.height)
    collection.objects.link(obj)
    return obj


def import_photos(scene, photos_dir: str | os.PathLike, cameras_path: str | os.PathLike | None = None) -> list:
    """Replace the scene's photo cameras with those of ``photos_dir``; return them, first photo first.

    The scene camera becomes the first photo's camera, with the render resolution of its photo.
    """
    photos_dir = Path(photos_dir)
    cameras, _ = load_photo_cameras(photos_dir, cameras_path)
    remove_photos(scene)
    collection = bpy.data.collections.new(PHOTOS_COLLECTION)
    scene.collection.children.link(collection)
    objects = [camera_object(camera, photos_dir, collection) for camera in sorted(cameras, key=lambda c: c.image_name)]
    use_camera(scene, objects[0])
    return objects


def import_chosen_photos(scene) -> list:
    """:func:`import_photos` from the Photos panel's folder and cameras file (found in the folder if not chosen)."""
    props = scene.workface
    if not props.photos_dir:
        raise WorkfaceError("choose the photos folder first")
    cameras_path = bpy.path.abspath(props.cameras_path) if props.cameras_path else None
    return import_photos(scene, bpy.path.abspath(props.photos_dir), cameras_path)


def use_camera(scene, obj) -> None:
    """Make ``obj`` the scene camera, rendering at its photo's resolution."""
    scene.camera = obj
    width, height = obj["workface_resolution"]
    scene.render.resolution_x = int(width)
    scene.render.resolution_y = int(height)
    scene.render.resolution_percentage = 100


def photo_objects(scene) -> list:
    return sorted((o for o in scene.objects if PHOTO_KEY in o), key=lambda o: o[PHOTO_KEY])


def remove_photos(scene) -> None:
    """Delete the photo cameras of an earlier import (their images stay until unused)."""
    for obj in photo_objects(scene):
        data = obj.data
        bpy.data.objects.remove(obj)
        if data is not None and data.users == 0:
            bpy.data.cameras.remove(data)
    collection = bpy.data.collections.get(PHOTOS_COLLECTION)
    if collection is not None and not collection.objects:
        bpy.data.collections.remove(collection)
