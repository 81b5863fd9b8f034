"""Cameras in COLMAP's conventions, the rigs that place them, and their Blender frames."""
