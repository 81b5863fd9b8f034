"""Blender mesh objects from Workface's world-coordinate triangle meshes."""

import bpy
import numpy as np

GLOBAL_ID_KEY = "workface_global_id"


def mesh_object(name: str, vertices: np.ndarray, faces: np.ndarray, global_id: str | None = None):
    """Create (unlinked) a mesh object from world-coordinate triangles.

    Parameters
    ----------
    name : str
    vertices : (n, 3) float64 array, world coordinates in metres
    faces : (m, 3) int array of vertex indices
    global_id : str, optional
        Stored as the custom property ``workface_global_id``, so any Blender code (the
        add-on, the simulator) finds the element behind an object without the add-on's
        property groups being registered.

    Returns
    -------
    bpy.types.Object
    """
    mesh = bpy.data.meshes.new(name)
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    mesh.vertices.add(len(vertices))
    mesh.vertices.foreach_set("co", vertices.astype(np.float32).ravel())
    mesh.loops.add(3 * len(faces))
    mesh.loops.foreach_set("vertex_index", faces.astype(np.int32).ravel())
    mesh.polygons.add(len(faces))
    mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * len(faces), 3, dtype=np.int32))
    mesh.polygons.foreach_set("loop_total", np.full(len(faces), 3, dtype=np.int32))
    mesh.update()
    mesh.validate()
    obj = bpy.data.objects.new(name, mesh)
    if global_id is not None:
        obj[GLOBAL_ID_KEY] = global_id
    return obj
