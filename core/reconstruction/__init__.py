"""Photos to an as-built point cloud: structure from motion, stereo rectification, SGBM, fusion.

``sfm`` (pycolmap features, matching and mapping), ``control_points`` (marks with BIM coordinates),
``rectification`` and ``sgbm`` (OpenCV dense stereo on the CPU), ``fusion`` (multi-view consistency),
``patchmatch`` (COLMAP's dense stereo where pycolmap has CUDA).
"""
