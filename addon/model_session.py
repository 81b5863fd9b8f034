"""The IFC model of this Blender session: Bonsai's when Bonsai is enabled, else the add-on's own.

:func:`current` is the one place that chooses; the rest of the add-on works on the
:class:`~workface.addon.ifc_model.IfcModel` it returns. The handlers registered here keep the
model right across undo, redo and loading another .blend.
"""

import bpy
from bpy.app.handlers import persistent

from . import bonsai_model, step_list, tag_sync
from .ifc_model import IfcModel
from .own_model import OwnModel

_OWN_MODEL = OwnModel()


def current() -> IfcModel:
    """Bonsai's model while Bonsai is enabled, else the one the add-on opens itself."""
    key = bonsai_model.bonsai_addon_key()
    return bonsai_model.BonsaiModel(key) if key is not None else _OWN_MODEL


@persistent
def _after_undo_or_redo(_scene, *_args):
    # Undo restored the objects' tags; the IFC is not part of Blender's undo and follows them.
    tag_sync.sync_model_from_objects(current(), bpy.context.scene)
    step_list.refresh(current(), bpy.context.scene)


@persistent
def _after_load(_filepath, *_args):
    # Whether or not Bonsai is enabled now, a model held for the previous .blend is not this one's.
    _OWN_MODEL.forget()


_HANDLERS = (
    (bpy.app.handlers.undo_post, _after_undo_or_redo),
    (bpy.app.handlers.redo_post, _after_undo_or_redo),
    (bpy.app.handlers.load_post, _after_load),
)


def register():
    for handlers, handler in _HANDLERS:
        handlers.append(handler)


def unregister():
    for handlers, handler in _HANDLERS:
        if handler in handlers:
            handlers.remove(handler)
    _OWN_MODEL.forget()
