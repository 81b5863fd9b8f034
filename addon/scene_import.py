"""Import an IFC's elements as Blender objects, when Bonsai is not there to do it.

One mesh object per element with geometry, in world coordinates, carrying the element's
GlobalId, step and material in ``obj.workface``; a Blender material per IFC material, coloured
from the IFC's surface style (or a stable colour made from its name); a collection per storey
under one "Workface" collection.
"""

import colorsys
import zlib

import bpy

from .mesh_objects import mesh_object

ROOT_COLLECTION = "Workface"
NO_STOREY = "No storey"


def material_color(model, name: str) -> tuple[float, float, float, float]:
    """RGBA of IFC material ``name``: its IfcSurfaceStyle colour, else a stable colour from the name."""
    for material in model.by_type("IfcMaterial"):
        if material.Name != name:
            continue
        for definition in material.HasRepresentation or ():
            for representation in definition.Representations:
                for item in representation.Items:
                    for style in getattr(item, "Styles", None) or ():
                        for element in getattr(style, "Styles", None) or ():
                            colour = getattr(element, "SurfaceColour", None)
                            if colour is not None:
                                alpha = 1.0 - (getattr(element, "Transparency", None) or 0.0)
                                return (colour.Red, colour.Green, colour.Blue, alpha)
    hue = (zlib.crc32(name.encode()) % 360) / 360.0
    return colorsys.hsv_to_rgb(hue, 0.45, 0.8) + (1.0,)


def blender_material(model, name: str):
    """The Blender material for IFC material ``name``, made on first use."""
    material = bpy.data.materials.get(name)
    if material is None:
        material = bpy.data.materials.new(name)
        color = material_color(model, name)
        material.diffuse_color = color
        if bpy.app.version < (5, 0, 0):  # from 5.0 every material has its node tree and the switch is deprecated
            material.use_nodes = True
        principled = material.node_tree.nodes.get("Principled BSDF")
        if principled is not None:
            principled.inputs["Base Color"].default_value = color
    return material


def _storey_collection(root, storey: str | None):
    name = storey or NO_STOREY
    collection = root.children.get(name)
    if collection is None:
        collection = bpy.data.collections.new(name)
        root.children.link(collection)
    return collection


def import_elements(scene, elements, progress=None) -> list:
    """Make one object per element with geometry; return the objects in element order.

    Parameters
    ----------
    scene : bpy.types.Scene
    elements : workface.ifc_tools.elements.ElementSet
    progress : ProgressCallback, optional
    """
    root = bpy.data.collections.get(ROOT_COLLECTION)
    if root is None:
        root = bpy.data.collections.new(ROOT_COLLECTION)
    if root.name not in scene.collection.children:
        scene.collection.children.link(root)
    with_geometry = [e for e in elements if e.has_geometry]
    objects = []
    for index, element in enumerate(with_geometry):
        obj = mesh_object(element.name or element.global_id, element.vertices, element.faces,
                          global_id=element.global_id)
        if element.material:
            obj.data.materials.append(blender_material(elements.model, element.material))
        obj.workface.global_id = element.global_id
        obj.workface.ifc_class = element.ifc_class
        obj.workface.step = element.step or 0
        obj.workface.material = element.material or ""
        _storey_collection(root, element.storey).objects.link(obj)
        objects.append(obj)
        if progress is not None and index % 50 == 0:
            progress(index / max(len(with_geometry), 1), "creating objects")
    return objects


def remove_imported(scene) -> None:
    """Delete objects made by an earlier import, so a re-import does not duplicate them."""
    for obj in [o for o in scene.objects if o.workface.global_id]:
        mesh = obj.data
        bpy.data.objects.remove(obj)
        if mesh is not None and mesh.users == 0:
            bpy.data.meshes.remove(mesh)
