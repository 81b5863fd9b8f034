"""The axis-aligned box as a triangle mesh, shared by synthetic scenes, the simulator's props and the tests."""

import numpy as np

#: Triangles of a box over the vertex order of :func:`box_mesh`, counter-clockwise seen from outside
#: (outward normals): bottom, top, then the sides at y = low, x = high, y = high and x = low.
BOX_FACES = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                      [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]], dtype=np.int64)


def box_mesh(low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh of the axis-aligned box from ``low`` to ``high``.

    Parameters
    ----------
    low, high : (3,) float64
        Minimum and maximum corners.

    Returns
    -------
    vertices : (8, 3) float64
        The bottom corners counter-clockwise seen from above, starting at ``low``, then the top ones.
    faces : (12, 3) int64
        :data:`BOX_FACES` (a fresh copy, so callers may offset it in place).
    """
    (x0, y0, z0), (x1, y1, z1) = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    vertices = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                         [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
    return vertices, BOX_FACES.copy()
