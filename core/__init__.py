"""The numeric engine: voxel-based progress detection on arrays.

Never imports bpy or ifcopenshell: it takes element meshes (``planned``), cameras and point clouds.

- ``detection``: the paper's method (§3.3-3.4) and Workface's extensions to it;
- ``reconstruction``: photos to an as-built cloud;
- ``registration``: the cloud into the BIM frame;
- ``cameras``, ``synthetic``, ``planning``, ``io``: camera models and rigs, synthetic clouds, orders from geometry,
  files.
"""
