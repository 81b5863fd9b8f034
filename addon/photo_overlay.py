"""Checking the alignment by eye: the model over the photo in a camera view, as wireframe or see-through, or
the photo in front of the model.

A photo camera shows its photo behind the model (``photos.camera_object``); solid elements hide it.
These settings change how every 3D view draws the model and where each photo camera draws its photo.
"""

import bpy

from . import photos

SOLID, WIREFRAME, SEE_THROUGH = "SOLID", "WIREFRAME", "SEE_THROUGH"
#: How much of the model a see-through view keeps (Blender's X-ray alpha).
SEE_THROUGH_ALPHA = 0.35


def view_3d_spaces():
    """Every 3D View space of every screen."""
    for screen in bpy.data.screens:
        for area in screen.areas:
            for space in area.spaces:
                if space.type == "VIEW_3D":
                    yield space


def show_model_as(mode: str) -> None:
    """Draw the model ``SOLID``, as ``WIREFRAME`` or ``SEE_THROUGH`` (solid, with X-ray) in every 3D view."""
    for space in view_3d_spaces():
        shading = space.shading
        shading.type = "WIREFRAME" if mode == WIREFRAME else "SOLID"
        shading.show_xray = mode == SEE_THROUGH
        if mode == SEE_THROUGH:
            shading.xray_alpha = SEE_THROUGH_ALPHA


def put_photos_in_front(scene, in_front: bool) -> int:
    """Draw each photo camera's photo in front of the model (or behind it); return the number of photos."""
    objects = photos.photo_objects(scene)
    for obj in objects:
        for background in obj.data.background_images:
            background.display_depth = "FRONT" if in_front else "BACK"
    return len(objects)
