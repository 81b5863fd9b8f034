"""Plans made of boxes, for the registration tests."""

import numpy as np

from workface.core.synthetic.shapes import box_mesh


def boxes_mesh(*boxes) -> tuple[np.ndarray, np.ndarray]:
    """One triangle mesh of axis-aligned boxes, each given as its ``(low, high)`` corners."""
    meshes = [box_mesh(low, high) for low, high in boxes]
    offsets = np.cumsum([0] + [len(vertices) for vertices, _ in meshes])[:-1]
    return (np.concatenate([vertices for vertices, _ in meshes]),
            np.concatenate([faces + offset for (_, faces), offset in zip(meshes, offsets)]))


def corner_site() -> tuple[np.ndarray, np.ndarray]:
    """An L of walls on a slab with a pier: asymmetric, so the registration has one answer."""
    return boxes_mesh(((0, 0, -0.2), (4, 3, 0)), ((0, 0, 0), (4, 0.2, 1.2)), ((0, 0.2, 0), (0.2, 3, 1.2)),
                      ((2.5, 1.5, 0), (2.9, 1.9, 0.6)))
