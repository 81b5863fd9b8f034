"""Site simulator: photos of an IFC model built through any plan step, rendered with Cycles.

The entry point is :func:`workface.addon.simulator.site.render_site`. The parent process
describes the site as plain arrays (:mod:`workface.addon.simulator.scene_spec`: elements,
ground, props, occluders, lighting); render worker processes (:mod:`workface.addon.simulator.workers`)
build it in Blender and render it; :mod:`workface.addon.simulator.truth` writes the ground truth
that only the evaluation reads.

Importing the package imports nothing, so its modules load without bpy.
"""
