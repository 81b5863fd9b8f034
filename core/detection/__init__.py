"""The paper's method: as-planned voxels, visibility, voxel labels and the plan traversal (§3.3-3.4).

``pipeline`` runs the stages in order; each stage is a module named after it: ``surface_sampling`` and
``voxel_grid`` (§3.3), ``visibility`` and ``footprint_raster`` (§3.4.1), ``voxel_labels`` (§3.4.2),
``plan_traversal`` and ``delivery`` (§3.4.3), with Workface's extensions ``occlusion`` and
``point_attribution`` and the ``input_checks`` that refuse implausible input first.
"""
