"""Build the Blender scene of a :class:`~workface.addon.simulator.scene_spec.SceneSpec`."""

import math

import bpy
import mathutils
import numpy as np

from workface.addon.mesh_objects import mesh_object
from workface.addon.simulator.materials import site_material
from workface.addon.simulator.scene_spec import SceneSpec
from workface.core.cameras.blender_frames import BlenderCamera

#: Angular diameter of the sun disc (degrees), softening shadows a little as the real sun does.
SUN_ANGLE_DEGREES = 1.0


def build_scene(spec: SceneSpec):
    """Replace the current file by an empty one holding the spec's objects and lights; returns the scene."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    for obj in spec.objects:
        blender_object = mesh_object(obj.name, obj.vertices, obj.faces, global_id=obj.global_id)
        blender_object.pass_index = obj.pass_index
        blender_object.data.materials.append(site_material(obj.material))
        scene.collection.objects.link(blender_object)
    _add_lighting(scene, spec)
    return scene


def add_camera(scene, camera: BlenderCamera):
    """Add ``camera`` as the scene's active camera; returns the camera object."""
    data = bpy.data.cameras.new("workface_camera")
    data.lens = camera.lens
    data.sensor_width = camera.sensor_width
    data.sensor_fit = camera.sensor_fit
    data.shift_x, data.shift_y = camera.shift_x, camera.shift_y
    data.clip_start, data.clip_end = 0.05, 1000.0
    obj = bpy.data.objects.new("workface_camera", data)
    obj.matrix_world = mathutils.Matrix(np.asarray(camera.matrix_world).tolist())
    scene.collection.objects.link(obj)
    scene.camera = obj
    return obj


def _add_lighting(scene, spec: SceneSpec) -> None:
    lighting = spec.lighting
    world = bpy.data.worlds.new("workface_sky")
    if world.node_tree is None:  # Blender < 5 creates worlds without nodes
        world.use_nodes = True
    background = next(node for node in world.node_tree.nodes if node.bl_idname == "ShaderNodeBackground")
    background.inputs["Color"].default_value = (*lighting.sky_color, 1.0)
    background.inputs["Strength"].default_value = lighting.sky_strength
    scene.world = world
    if lighting.sun_direction is None:
        return
    data = bpy.data.lights.new("workface_sun", "SUN")
    data.energy = lighting.sun_strength
    data.color = lighting.sun_color
    data.angle = math.radians(SUN_ANGLE_DEGREES)
    sun = bpy.data.objects.new("workface_sun", data)
    # A sun lamp shines along its local -Z: point local +Z at the sun.
    sun.rotation_euler = mathutils.Vector(lighting.sun_direction).to_track_quat("Z", "Y").to_euler()
    scene.collection.objects.link(sun)
