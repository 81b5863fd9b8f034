"""Workface's Blender add-on: the only package that imports bpy."""
