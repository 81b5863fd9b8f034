"""As-built points drawn on a mesh at the method's density, near the model only, in chunks.

A reconstruction exported as a mesh (a drone survey's tile) is read as the cloud that dense
stereo would have given: points spread evenly over its surface at the planned surfaces'
density ρ, so that occupied voxels get the evidence they would get from a dense cloud. Only
the triangles near the model are sampled, a chunk of them at a time, so the points and the
working memory grow with the surface near the model, not with the mesh.
"""

import numpy as np

from workface.errors import WorkfaceError

#: Points one as-built mesh may be sampled into (8 bytes x 3 each).
MAX_MESH_SAMPLES = 100_000_000
#: Triangles sampled at a time.
CHUNK_TRIANGLES = 500_000


def sample_mesh_points(vertices: np.ndarray, faces: np.ndarray, density: float, box: np.ndarray | None = None,
                       seed: int = 0) -> np.ndarray:
    """Random points on a triangle mesh, ``density`` per square metre on average.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    density : float
        Points per square metre.
    box : (2, 3) float64, optional
        Lower and upper corner: only triangles whose bounding boxes meet it are sampled.
    seed : int
        The same seed gives the same points.

    Returns
    -------
    (p, 3) float64
    """
    box = None if box is None else np.asarray(box, dtype=np.float64)
    near, areas = _near_triangles(vertices, faces, box)
    expected = float(areas.sum()) * density
    if expected > MAX_MESH_SAMPLES:
        raise WorkfaceError(f"sampling the as-built mesh at {density:g} points per m² would draw about "
                            f"{expected:.2g} points near the model (at most {MAX_MESH_SAMPLES:.0e}); give --bounds "
                            "around the work, or a lower --density")
    rng = np.random.default_rng(seed)
    chunks = [np.empty((0, 3))]
    for first in range(0, len(near), CHUNK_TRIANGLES):
        counts = rng.poisson(areas[first:first + CHUNK_TRIANGLES] * density)
        picked = np.repeat(near[first:first + CHUNK_TRIANGLES], counts)
        chunks.append(_points_in_triangles(vertices[faces[picked]], rng))
    return np.concatenate(chunks)


def sample_mesh_evenly(vertices: np.ndarray, faces: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """About ``count`` random points spread evenly over the whole mesh (``(n, 3) float64`` vertices,
    ``(m, 3) int64`` faces); returns ``(p, 3) float64``."""
    _, areas = _near_triangles(vertices, faces, None)
    area = float(areas.sum())
    if area <= 0.0:
        raise WorkfaceError("the as-built mesh has no area: every triangle is degenerate")
    return sample_mesh_points(vertices, faces, count / area, seed=seed)


def _near_triangles(vertices: np.ndarray, faces: np.ndarray, box: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """``(t,) int64`` indices of the faces whose bounding boxes meet ``box`` (all if None), and their ``(t,) float64``
    areas, a chunk of faces at a time."""
    indices, areas = [np.empty(0, dtype=np.int64)], [np.empty(0)]
    for first in range(0, len(faces), CHUNK_TRIANGLES):
        corners = vertices[faces[first:first + CHUNK_TRIANGLES]]
        keep = np.ones(len(corners), dtype=bool)
        if box is not None:
            keep = (np.all(corners.min(axis=1) <= box[1], axis=1) & np.all(corners.max(axis=1) >= box[0], axis=1))
        corners = corners[keep]
        indices.append(first + np.flatnonzero(keep))
        areas.append(0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]),
                                          axis=1))
    return np.concatenate(indices), np.concatenate(areas)


def _points_in_triangles(triangles: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``(t, 3) float64``: one uniformly distributed point in each of the ``(t, 3, 3)`` triangles."""
    root = np.sqrt(rng.random(len(triangles)))[:, None]
    other = rng.random(len(triangles))[:, None]
    return ((1.0 - root) * triangles[:, 0] + root * (1.0 - other) * triangles[:, 1]
            + root * other * triangles[:, 2])
