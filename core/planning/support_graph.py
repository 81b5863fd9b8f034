"""A construction order from geometry alone: what rests on what, then course by course, face by face.

Element B rests on element A when B's underside touches A's top within a tolerance, over a
common footprint. The test samples points on B's downward-facing triangles and looks for an
upward-facing triangle of another element crossing a short vertical segment through each point
(a bearing top within the tolerance). All points of all elements are tested at once: a uniform
3D grid joined by sorting gives the candidate triangles, trimesh's barycentric coordinates the
exact answer. (Ray casting with Embree is no substitute: it drops hits where an underside and
a top coincide, which is exactly what a bearing is.)

The plan then follows how masons and erectors work (and how the paper's plans were laid out):
course by course (elevation bands of the elements' bases, pushed up so that an element is
always in a later course than what carries it), and within a course wall face by wall face
(straight runs: elements with the same horizontal direction on the same line), each run from
one end to the other. Steps are then one run, one course, or a fixed number of elements.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

from workface.core.progress import ProgressCallback, report

DEFAULT_TOLERANCE = 0.015  # m; above a 3/8" (9.5 mm) mortar joint, below a brick's height
DEFAULT_SPACING = 0.03  # m between sample points on undersides
RUN_GAP = 0.1  # m; parallel faces closer than this, or collinear pieces, are one run
STEP_SIZES = ("face", "course")

# A triangle faces down (a possible underside) or up (a possible bearing top) when its normal is
# within about 70 degrees of vertical; wall sides and reveals are neither.
_FACING_Z = 0.3
_MIN_SAMPLES_PER_TRIANGLE = 4
_MAX_SAMPLES_PER_TRIANGLE = 4000
_MIN_GRID_ENTRIES = 100_000
_ANGLE_BUCKET = math.radians(10.0)
# An element whose footprint is nearly square has no direction of its own.
_ELONGATION = 1.5


@dataclass(frozen=True)
class SupportPlan:
    """Order and steps of n elements.

    Attributes
    ----------
    supports : (E, 2) int64
        Rows ``(a, b)``: element ``b`` rests on element ``a``.
    course : (n,) int64
        Course of each element, 0 = lowest.
    run : (n,) int64
        Straight run (wall face) of each element, numbered in placement order.
    order : (n,) int64
        Element indices in placement order.
    step : (n,) int64
        Plan step of each element, 1..N.
    """

    supports: np.ndarray
    course: np.ndarray
    run: np.ndarray
    order: np.ndarray
    step: np.ndarray

    @property
    def step_count(self) -> int:
        return int(self.step.max()) if self.step.size else 0


def support_edges(
    meshes: Sequence[tuple[np.ndarray, np.ndarray]],
    tolerance: float = DEFAULT_TOLERANCE,
    spacing: float = DEFAULT_SPACING,
    progress: ProgressCallback | None = None,
) -> np.ndarray:
    """Which element rests on which.

    Parameters
    ----------
    meshes
        Per element ``(vertices (v, 3) float64, faces (f, 3) int64)`` in one world frame, metres.
    tolerance
        Largest vertical gap (or overlap) between an underside and a top that still counts as contact.
    spacing
        Distance between sample points on the undersides; a bearing narrower than this may be missed.

    Returns
    -------
    (E, 2) int64 rows ``(a, b)``, b rests on a, sorted. Only edges with ``zmin[a] < zmin[b]``
    are kept, so the graph has no cycles.
    """
    triangles, owner = _triangles(meshes)
    if len(triangles) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    normal_z, area = _normal_z_and_area(triangles)
    downward = normal_z < -_FACING_Z
    report(progress, 0.1, "sampling undersides")
    points, point_owner = _sample_undersides(triangles[downward], owner[downward], area[downward], spacing)
    if len(points) == 0:
        return np.zeros((0, 2), dtype=np.int64)

    report(progress, 0.3, "finding bearing surfaces")
    upward = np.flatnonzero(normal_z > _FACING_Z)
    if len(upward) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    point_index, triangle_index = _surfaces_within(triangles[upward], points, tolerance)
    carrier = owner[upward][triangle_index]
    carried = point_owner[point_index]
    touching = carrier != carried
    pairs = np.unique(np.stack([carrier[touching], carried[touching]], axis=1), axis=0).reshape(-1, 2)
    zmin = np.array([vertices[:, 2].min() if len(vertices) else np.nan for vertices, _ in meshes])
    report(progress, 1.0, f"{len(pairs)} supports")
    return pairs[zmin[pairs[:, 0]] < zmin[pairs[:, 1]]].astype(np.int64)


def courses(zmin: np.ndarray, supports: np.ndarray, tolerance: float = DEFAULT_TOLERANCE) -> np.ndarray:
    """Course of each element: its elevation band, raised above the course of everything that carries it.

    Parameters
    ----------
    zmin : (n,) float64
        Lowest point of each element.
    supports : (E, 2) int64
        Support edges from :func:`support_edges` (acyclic).
    tolerance
        Bases closer than this in height start the same band.

    Returns
    -------
    (n,) int64 courses, numbered 0.. without gaps.
    """
    if len(zmin) == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.argsort(zmin, kind="stable")
    new_band = np.concatenate([[0], (np.diff(zmin[order]) > tolerance).astype(np.int64)])
    course = np.empty(len(zmin), dtype=np.int64)
    course[order] = np.cumsum(new_band)
    # Longest-path relaxation; it ends after at most (depth of the support graph) rounds.
    for _ in range(len(zmin)):
        raised = course.copy()
        np.maximum.at(raised, supports[:, 1], course[supports[:, 0]] + 1)
        if np.array_equal(raised, course):
            break
        course = raised
    return np.unique(course, return_inverse=True)[1].astype(np.int64)


def straight_runs(vertices_xy: Sequence[np.ndarray], course: np.ndarray,
                  run_gap: float = RUN_GAP) -> tuple[np.ndarray, np.ndarray]:
    """Group the elements of each course into straight runs (wall faces) and order them.

    Parameters
    ----------
    vertices_xy
        Per element (v, 2) float64 horizontal vertex coordinates.
    course : (n,) int64
        Course of each element.
    run_gap
        Elements on parallel lines closer than this, or pieces of one line closer than this, share a run.

    Returns
    -------
    run : (n,) int64
        Run of each element, numbered in placement order (course by course, runs counter-clockwise
        around the building's centre starting west, i.e. from -180 degrees).
    along : (n,) float64
        Position of each element along its run's direction, to order the elements of a run.
    """
    n = len(vertices_xy)
    centroid = np.array([xy.mean(axis=0) for xy in vertices_xy]).reshape(n, 2)
    angle = np.array([_principal_angle(xy) for xy in vertices_xy])
    centre = centroid.mean(axis=0) if n else np.zeros(2)
    direction_of_course = {c: _dominant_angle(angle[course == c]) for c in np.unique(course)}
    angle = np.where(np.isnan(angle), [direction_of_course[c] for c in course], angle) if n else angle
    bucket = np.round(angle / _ANGLE_BUCKET).astype(np.int64) % round(math.pi / _ANGLE_BUCKET)
    direction_angle = bucket * _ANGLE_BUCKET
    direction = np.stack([np.cos(direction_angle), np.sin(direction_angle)], axis=1) if n else np.zeros((0, 2))
    normal = np.stack([-direction[:, 1], direction[:, 0]], axis=1)
    along = np.einsum("ij,ij->i", centroid, direction)
    offset = np.einsum("ij,ij->i", centroid, normal)

    labels = np.zeros(n, dtype=np.int64)
    keys: list[tuple] = []
    for group in _groups(np.stack([course, bucket], axis=1)):
        lines = _split_at_gaps(offset[group], run_gap)
        for line in np.unique(lines):
            members = group[lines == line]
            pieces = _split_at_gaps(along[members], _piece_gap(vertices_xy, members, direction[members[0]], run_gap))
            for piece in np.unique(pieces):
                run_members = members[pieces == piece]
                middle = centroid[run_members].mean(axis=0) - centre
                keys.append((int(course[run_members[0]]), math.atan2(middle[1], middle[0]),
                             float(along[run_members].min())))
                labels[run_members] = len(keys) - 1
    rank = np.empty(len(keys), dtype=np.int64)
    rank[sorted(range(len(keys)), key=keys.__getitem__)] = np.arange(len(keys))
    return rank[labels] if n else labels, along


def plan_steps(
    meshes: Sequence[tuple[np.ndarray, np.ndarray]],
    step_size: str | int = "face",
    tolerance: float = DEFAULT_TOLERANCE,
    spacing: float = DEFAULT_SPACING,
    progress: ProgressCallback | None = None,
) -> SupportPlan:
    """Order elements so that nothing is placed before what carries it, and cut the order into steps.

    Parameters
    ----------
    meshes
        Per element ``(vertices (v, 3) float64, faces (f, 3) int64)``, world frame, metres; every
        element needs at least one triangle.
    step_size
        ``"face"``: one straight run of one course per step; ``"course"``: one course per step;
        a positive int: that many elements per step, in placement order.
    """
    positive_int = isinstance(step_size, int) and not isinstance(step_size, bool) and step_size > 0
    if not (step_size in STEP_SIZES or positive_int):
        raise ValueError(f"step_size must be 'face', 'course' or a positive int, not {step_size!r}")
    supports = support_edges(meshes, tolerance, spacing,
                             progress=None if progress is None else lambda f, s: report(progress, 0.8 * f, s))
    zmin = np.array([vertices[:, 2].min() for vertices, _ in meshes])
    course = courses(zmin, supports, tolerance)
    run, along = straight_runs([vertices[:, :2] for vertices, _ in meshes], course)
    order = np.lexsort((np.arange(len(meshes)), along, run))
    step = np.empty(len(meshes), dtype=np.int64)
    if step_size == "face":
        step[order] = np.unique(run[order], return_inverse=True)[1] + 1
    elif step_size == "course":
        step[order] = np.unique(course[order], return_inverse=True)[1] + 1
    else:
        step[order] = np.arange(len(meshes)) // step_size + 1
    report(progress, 1.0, f"{int(step.max()) if len(step) else 0} steps")
    return SupportPlan(supports=supports, course=course, run=run, order=order, step=step)


def _triangles(meshes: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """(M, 3, 3) float64 world triangles of all meshes, and (M,) int64 index of the owning mesh."""
    triangles = [np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
                 for vertices, faces in meshes]
    owner = np.repeat(np.arange(len(meshes)), [len(t) for t in triangles])
    return (np.concatenate(triangles) if triangles else np.zeros((0, 3, 3))), owner.astype(np.int64)


def _normal_z_and_area(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cross = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    doubled_area = np.linalg.norm(cross, axis=1)
    normal_z = np.divide(cross[:, 2], doubled_area, out=np.zeros(len(cross)), where=doubled_area > 0)
    return normal_z, 0.5 * doubled_area


def _sample_undersides(triangles: np.ndarray, owner: np.ndarray, area: np.ndarray,
                       spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """About one point per ``spacing``² of each triangle, at least a few, kept off the edges.

    Small triangles get a minimum count because small elements (a brick on a block's face
    shell) may bear on a strip narrower than ``spacing``. Edges are avoided because an
    element's edge touching a neighbour's edge is no bearing.
    """
    counts = np.clip(np.ceil(area / spacing**2), _MIN_SAMPLES_PER_TRIANGLE, _MAX_SAMPLES_PER_TRIANGLE).astype(np.int64)
    counts[area <= 0] = 0
    which = np.repeat(np.arange(len(triangles)), counts)
    rng = np.random.default_rng(0)
    r1, r2 = np.sqrt(rng.random(len(which))), rng.random(len(which))
    weights = np.stack([1 - r1, r1 * (1 - r2), r1 * r2], axis=1)
    weights = 0.9 * weights + 0.1 / 3  # 10 % towards the centroid
    points = np.einsum("ij,ijk->ik", weights, triangles[which])
    return points, owner[which]


def _surfaces_within(triangles: np.ndarray, points: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """All (point, triangle) pairs where the triangle crosses the vertical segment ``point ± tolerance``.

    ``triangles`` (k, 3, 3) must not be vertical. Candidates come from a uniform grid, joined
    to the points by sorting (no per-point queries: an R-tree query per point costs about 100
    times more here); trimesh's barycentric coordinates then give the exact test, vectorised
    over all candidates.
    """
    margin = np.array([0.0, 0.0, tolerance])
    point_index, triangle_index = _grid_candidates(triangles.min(axis=1) - margin, triangles.max(axis=1) + margin,
                                                   points)
    flat = triangles[triangle_index].copy()
    flat[:, :, 2] = 0.0
    flat_points = points[point_index].copy()
    flat_points[:, 2] = 0.0
    weights = trimesh.triangles.points_to_barycentric(flat, flat_points, method="cross")
    inside = np.all(weights >= -1e-9, axis=1)
    height = np.einsum("ij,ij->i", weights, triangles[triangle_index, :, 2])
    within = inside & (np.abs(height - points[point_index, 2]) <= tolerance)
    return point_index[within], triangle_index[within]


def _grid_candidates(low: np.ndarray, high: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(point, box) pairs where the point's grid cell is one the box ``[low, high]`` (k, 3) covers.

    Each box is entered once per cell it covers, each point looked up in its one cell, so no
    pair comes twice. The cell is the median box size (at least 1 mm), doubled while the
    boxes would cover many more cells than there are boxes and points (a few huge slabs or
    sloped roofs among small blocks would otherwise dominate the cost).
    """
    max_entries = max(_MIN_GRID_ENTRIES, 4 * (len(low) + len(points)))
    origin = np.minimum(low.min(axis=0), points.min(axis=0))
    cell = np.maximum(np.median(high - low, axis=0), 1e-3)
    while True:
        first = np.floor((low - origin) / cell).astype(np.int64)
        size = np.floor((high - origin) / cell).astype(np.int64) - first + 1
        covered = size.prod(axis=1)
        if covered.sum() <= max_entries:
            break
        cell *= 2.0
    point_cell = np.floor((points - origin) / cell).astype(np.int64)
    shape = np.maximum((first + size).max(axis=0), point_cell.max(axis=0) + 1)

    owner = np.repeat(np.arange(len(low)), covered)
    local = np.arange(len(owner)) - np.repeat(np.cumsum(covered) - covered, covered)
    sizes = size[owner]
    cells = first[owner] + np.stack([local % sizes[:, 0], (local // sizes[:, 0]) % sizes[:, 1],
                                     local // (sizes[:, 0] * sizes[:, 1])], axis=1)
    keys = np.ravel_multi_index(cells.T, shape)
    order = np.argsort(keys, kind="stable")
    keys, owner = keys[order], owner[order]

    point_keys = np.ravel_multi_index(point_cell.T, shape)
    start = np.searchsorted(keys, point_keys, side="left")
    count = np.searchsorted(keys, point_keys, side="right") - start
    point_index = np.repeat(np.arange(len(points)), count)
    entry = np.repeat(start, count) + np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    return point_index, owner[entry]


def _principal_angle(xy: np.ndarray) -> float:
    """Angle in [0, pi) of the element's long horizontal axis, NaN for a nearly square footprint."""
    centred = xy - xy.mean(axis=0)
    values, vectors = np.linalg.eigh(centred.T @ centred)
    if values[1] <= 0 or values[1] < _ELONGATION**2 * max(values[0], 0.0):
        return math.nan
    major = vectors[:, 1]
    return math.atan2(major[1], major[0]) % math.pi


def _dominant_angle(angles: np.ndarray) -> float:
    """The most common direction among ``angles`` (NaN ignored), 0 when there is none."""
    known = angles[~np.isnan(angles)]
    if known.size == 0:
        return 0.0
    buckets = np.round(known / _ANGLE_BUCKET).astype(np.int64) % round(math.pi / _ANGLE_BUCKET)
    return float(np.bincount(buckets).argmax() * _ANGLE_BUCKET)


def _piece_gap(vertices_xy: Sequence[np.ndarray], members: np.ndarray, direction: np.ndarray, run_gap: float) -> float:
    """Gap between element centres along a line beyond which they are separate pieces: the longest element plus
    ``run_gap``."""
    lengths = [np.ptp(vertices_xy[index] @ direction) for index in members]
    return float(max(lengths)) + run_gap


def _split_at_gaps(values: np.ndarray, gap: float) -> np.ndarray:
    """Label sorted clusters of ``values``: a new cluster starts where consecutive values differ by more than
    ``gap``."""
    order = np.argsort(values, kind="stable")
    labels = np.empty(len(values), dtype=np.int64)
    labels[order] = np.cumsum(np.concatenate([[0], (np.diff(values[order]) > gap).astype(np.int64)]))
    return labels


def _groups(keys: np.ndarray) -> list[np.ndarray]:
    """Indices of the rows of ``keys`` (n, k) that are equal, one array per distinct row, in row order."""
    if len(keys) == 0:
        return []
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    return [np.flatnonzero(inverse == label) for label in range(inverse.max() + 1)]
