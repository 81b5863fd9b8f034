"""The numeric engine: voxel-based progress detection on arrays.

Never imports bpy or ifcopenshell: it takes element meshes, cameras and point clouds.
"""
