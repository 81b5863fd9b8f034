"""Axis-aligned boxes: which points lie in one."""

import numpy as np


def in_box(points: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """``(n,) bool``: which of the ``(n, d)`` points lie in the closed box from ``low`` to ``high`` (``(d,)`` each).

    Tested column by column: reducing each row's ``d`` comparisons is several times slower, and the
    registration and the evidence ask this of hundreds of thousands of points hundreds of times.
    """
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    inside = np.ones(len(points), dtype=bool)
    for axis in range(points.shape[1]):
        column = points[:, axis]
        inside &= (column >= low[axis]) & (column <= high[axis])
    return inside
