"""Site props as world-coordinate triangle meshes: primitives and the dressing around the model.

The paper added construction props to its simulated site to make it look real and to give the
reconstruction texture to match. Props here stand a little outside the model's bounding box so
they never hide the workface; :mod:`workface.addon.simulator.occluders` places the ones that do.

Pure numpy: the render worker turns each :class:`SiteObject` into a Blender mesh object.
"""

from dataclasses import dataclass

import numpy as np

from workface.core.synthetic.shapes import box_mesh


@dataclass(frozen=True)
class SiteObject:
    """A mesh that is not a model element.

    Attributes
    ----------
    name : str
    material : str
        Material name known to :mod:`workface.addon.simulator.materials`.
    vertices : (n, 3) float64, world
    faces : (m, 3) int64
    """

    name: str
    material: str
    vertices: np.ndarray
    faces: np.ndarray


def cylinder_mesh(start: np.ndarray, end: np.ndarray, radius: float,
                  segments: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Closed cylinder from ``start`` (3,) to ``end`` (3,): vertices ``(2s + 2, 3)``, triangles ``(4s, 3)``."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    axis = (end - start) / np.linalg.norm(end - start)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    angles = 2.0 * np.pi * np.arange(segments) / segments
    ring = radius * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v)
    vertices = np.vstack([start + ring, end + ring, start, end])
    i = np.arange(segments)
    j = (i + 1) % segments
    bottom_centre, top_centre = 2 * segments, 2 * segments + 1
    faces = np.vstack([
        np.column_stack([i, j, segments + j]), np.column_stack([i, segments + j, segments + i]),
        np.column_stack([np.full(segments, bottom_centre), j, i]),
        np.column_stack([np.full(segments, top_centre), segments + i, segments + j]),
    ])
    return vertices, faces.astype(np.int64)


def merge_meshes(meshes: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """One mesh ``(vertices (n, 3), faces (m, 3))`` from several."""
    vertices, faces, offset = [], [], 0
    for mesh_vertices, mesh_faces in meshes:
        vertices.append(mesh_vertices)
        faces.append(mesh_faces + offset)
        offset += len(mesh_vertices)
    return np.vstack(vertices), np.vstack(faces)


def pallet(corner: np.ndarray, load_height: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A 1.2 x 1.0 m wooden pallet with ``corner`` (3,) at its minimum; optionally a stacked load on top."""
    x, y, z = np.asarray(corner, float)
    parts = [box_mesh([x, y + dy, z], [x + 1.2, y + dy + 0.1, z + 0.1]) for dy in (0.0, 0.45, 0.9)]
    parts += [box_mesh([x + dx, y, z + 0.1], [x + dx + 0.14, y + 1.0, z + 0.125]) for dx in np.linspace(0, 1.06, 6)]
    if load_height > 0:
        parts.append(box_mesh([x + 0.05, y + 0.05, z + 0.125], [x + 1.15, y + 0.95, z + 0.125 + load_height]))
    return merge_meshes(parts)


def tub(centre: np.ndarray, radius: float = 0.3, height: float = 0.35) -> tuple[np.ndarray, np.ndarray]:
    """A mortar tub standing on the ground at ``centre`` (3,)."""
    centre = np.asarray(centre, float)
    return cylinder_mesh(centre, centre + [0.0, 0.0, height], radius, segments=20)


def site_props(model_bbox: np.ndarray) -> list[SiteObject]:
    """The dressing around a model: a loaded pallet, a spare pallet, a mortar tub and a drum.

    They stand 1.5 m beyond the +X/+Y corners of ``model_bbox`` (2, 3), away from the -X/-Y
    sides the preset rigs face, so they add texture without hiding elements.
    """
    (x0, y0, z0), (x1, y1, _) = np.asarray(model_bbox, float)
    return [
        SiteObject("prop_pallet_blocks", "cmu_unit", *pallet([x1 + 1.5, y1 - 1.0, z0], load_height=0.6)),
        SiteObject("prop_pallet", "wood", *pallet([x0 - 0.5, y1 + 1.5, z0])),
        SiteObject("prop_tub", "plastic", *tub([x1 + 1.8, y0 + 0.5, z0])),
        SiteObject("prop_drum", "metal", *cylinder_mesh([x1 + 2.0, y1 + 2.0, z0], [x1 + 2.0, y1 + 2.0, z0 + 0.9], 0.3)),
    ]


def ground(model_bbox: np.ndarray, margin: float = 20.0) -> SiteObject:
    """A gravel ground plane at the model's base, ``margin`` m beyond its bounding box (2, 3)."""
    (x0, y0, z0), (x1, y1, _) = np.asarray(model_bbox, float)
    # Just below the base so footings and the ground do not z-fight.
    z = z0 - 0.002
    vertices = np.array([[x0 - margin, y0 - margin, z], [x1 + margin, y0 - margin, z],
                         [x1 + margin, y1 + margin, z], [x0 - margin, y1 + margin, z]])
    return SiteObject("ground", "gravel", vertices, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64))
