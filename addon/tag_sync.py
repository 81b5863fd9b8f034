"""The IFC follows the element objects' tags: read onto the objects once, written back after changes.

The objects' ``workface.step`` / ``workface.material`` are the truth, because Blender's undo
restores them; these functions make the IFC's ``Workface_Plan`` pset and material association agree.
"""

from workface.ifc_tools import tags
from workface.ifc_tools.materials import material_name


def read_tags_into_objects(ifc, scene, model) -> int:
    """Copy each element's IFC step and material name onto its object; return the number of objects.

    ``ifc`` is the add-on's :class:`~workface.addon.ifc_model.IfcModel`, ``model`` its ``ifcopenshell.file``.
    """
    objects = ifc.element_objects(scene)
    for obj in objects:
        entity = ifc.get_entity(obj)
        if entity is None:
            continue
        if not obj.workface.global_id:
            obj.workface.global_id = entity.GlobalId
            obj.workface.ifc_class = entity.is_a()
        obj.workface.step = tags.get_step(entity) or 0
        obj.workface.material = material_name(entity) or ""
    return len(objects)


def sync_model_from_objects(ifc, scene) -> int:
    """Make the IFC's tags equal the objects' tags; return how many elements changed.

    Works on the model already in memory (``ifc.loaded()``): after undo there is nothing to read.
    """
    model = ifc.loaded()
    if model is None:
        return 0
    changed = 0
    for obj in ifc.element_objects(scene):
        entity = ifc.get_entity(obj)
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
