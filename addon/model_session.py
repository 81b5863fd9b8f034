"""The IFC model the add-on works on, and the objects that stand for its elements.

With Bonsai enabled, that is Bonsai's loaded model and Bonsai's objects. Without it, it is the
model opened by ``workface.open_ifc``, held here for the session (the path is stored in the
scene, so a saved .blend reopens it), and the objects ``scene_import`` made for its elements.

Tags live in two places: each object's ``workface.step`` / ``workface.material`` and the IFC's
``Workface_Plan`` pset / material association. The object properties are the truth, because
Blender's undo restores them; the IFC follows them after tagging, undo and redo.
"""

import os

import bpy
from bpy.app.handlers import persistent

from workface.errors import WorkfaceError
from workface.ifc_tools import model_io, tags
from workface.ifc_tools.elements import physical_elements
from workface.ifc_tools.materials import material_name

from . import bonsai_bridge

_model = None
_model_path: str | None = None


def set_model(model, path: str | None) -> None:
    global _model, _model_path
    _model, _model_path = model, path


def current_model(scene):
    """The ``ifcopenshell.file`` in use, or None when no IFC is open."""
    if bonsai_bridge.is_bonsai_enabled():
        return bonsai_bridge.bonsai_model()
    path = bpy.path.abspath(scene.workface.ifc_path) if scene.workface.ifc_path else None
    if _model is not None and _model_path == path:
        return _model
    if path and os.path.isfile(path):
        set_model(model_io.open_ifc(path), path)
        sync_model_from_objects(scene)
        return _model
    return None


def require_model(scene):
    model = current_model(scene)
    if model is None:
        raise WorkfaceError("no IFC model is open: open one in the Workface > Model panel")
    return model


def entity_of(obj, model):
    """The IFC entity ``obj`` stands for, or None."""
    if bonsai_bridge.is_bonsai_enabled():
        return bonsai_bridge.entity_for_object(obj)
    global_id = obj.workface.global_id
    if not global_id:
        return None
    try:
        return model.by_guid(global_id)
    except RuntimeError:
        return None


def element_objects(scene) -> list:
    """The scene's objects that stand for IFC elements."""
    if bonsai_bridge.is_bonsai_enabled():
        model = bonsai_bridge.bonsai_model()
        if model is None:
            return []
        objects = (bonsai_bridge.object_for_entity(entity) for entity in physical_elements(model))
        return [obj for obj in objects if obj is not None and scene.objects.get(obj.name) == obj]
    return [o for o in scene.objects if o.workface.global_id]


def objects_by_global_id(scene) -> dict:
    if bonsai_bridge.is_bonsai_enabled():
        return {bonsai_bridge.entity_for_object(o).GlobalId: o for o in element_objects(scene)}
    return {o.workface.global_id: o for o in element_objects(scene)}


def material_names(scene) -> list[str]:
    model = current_model(scene) if scene.workface.ifc_path or bonsai_bridge.is_bonsai_enabled() else None
    if model is None:
        return []
    return sorted({m.Name for m in model.by_type("IfcMaterial") if m.Name})


def read_tags_into_objects(scene, model) -> int:
    """Copy each element's IFC step and material name onto its object; return the number of objects."""
    objects = element_objects(scene)
    for obj in objects:
        entity = entity_of(obj, model)
        if entity is None:
            continue
        if not obj.workface.global_id:
            obj.workface.global_id = entity.GlobalId
            obj.workface.ifc_class = entity.is_a()
        obj.workface.step = tags.get_step(entity) or 0
        obj.workface.material = material_name(entity) or ""
    return len(objects)


def sync_model_from_objects(scene) -> int:
    """Make the IFC's tags equal the objects' tags; return how many elements changed."""
    model = _model if not bonsai_bridge.is_bonsai_enabled() else bonsai_bridge.bonsai_model()
    if model is None:
        return 0
    changed = 0
    for obj in element_objects(scene):
        entity = entity_of(obj, model)
        if entity is None:
            continue
        step = obj.workface.step or None
        if tags.get_step(entity) != step:
            if step is None:
                tags.clear_step(model, [entity])
            else:
                tags.set_step(model, [entity], step)
            changed += 1
        material = obj.workface.material or None
        if material and material_name(entity) != material:
            tags.set_material(model, [entity], material)
            changed += 1
    return changed


@persistent
def _after_undo_or_redo(_scene, *_args):
    sync_model_from_objects(bpy.context.scene)


@persistent
def _after_load(_filepath, *_args):
    set_model(None, None)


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
    set_model(None, None)
