"""Bringing an as-built cloud into the BIM frame, with a similarity transform and a quality verdict.

Three ways, all ending in the same :class:`AlignmentResult` that states fitness and RMSE:

1. known poses: the identity, verified against the as-planned surface (:func:`verify_alignment`);
2. a given 4 x 4 similarity: CloudCompare's ``transformation matrix:`` text or a JSON file
   (:func:`read_transform`);
3. automatic (:func:`workface.core.registration.automatic.align_automatically`), for clouds in an unknown
   frame and scale.

Control points, the fourth way for SfM models, are read by :mod:`workface.core.reconstruction.control_points`.

Fitness is the fraction of as-built points over the plan's footprint within ``max_distance`` of the
as-planned surface, RMSE the root mean square of those points' distances. The quality gate (:func:`require_quality`)
refuses to go on when either is worse than its threshold.

A similarity (:class:`~workface.core.transforms.Similarity`) maps ``x_target = scale * rotation @ x_source +
translation``; its 4 x 4 matrix is ``[[scale * rotation, translation], [0, 0, 0, 1]]``.
"""

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workface.core.boxes import in_box
from workface.core.detection.surface_sampling import sample_surface
from workface.core.transforms import Similarity
from workface.errors import WorkfaceError

#: Default quality gate: at least this fraction of points near the plan, and at most this RMSE (m).
MIN_FITNESS = 0.5
MAX_RMSE = 0.02
#: Fewer as-built points than this inside the plan's box means the cloud is not on the plan at all.
MIN_POINTS_NEAR_PLAN = 100
#: Cells of the fine footprint raster at the plan's base (:func:`over_footprint`) at most.
MAX_FOOTPRINT_CELLS = 16_000_000


@dataclass(frozen=True)
class AlignmentResult:
    """A similarity from the as-built frame to the BIM frame, with its measured quality.

    Attributes
    ----------
    bim_from_cloud : Similarity
        Maps the as-built cloud's points into the BIM frame.
    fitness : float
        Fraction of the as-built points over the plan's footprint (inside its box) that lie
        within ``max_distance`` of the as-planned surface.
    rmse : float
        RMS distance of those points to the surface, metres.
    method : str
        ``"identity"``, ``"given"`` or ``"automatic"``.
    max_distance : float
        Inlier distance the fitness was measured with, metres.
    warnings : tuple of str
        Doubts about the result, e.g. another pose fitting almost as well.
    alternatives : tuple of Similarity
        Automatic alignment only: clearly different poses that fit the plan's surface nearly as
        well, best first, for a choice on other grounds (the plan order, see
        :mod:`workface.core.registration.plan_order`).
    symmetric : tuple of Similarity
        Poses turned from ``bim_from_cloud`` that lay the cloud on the same plan elements (a symmetric
        built part, see :mod:`workface.core.registration.symmetry`): the detection holds under them, the
        cameras' places do not.
    plan_order_fit : float or None
        How well a built prefix of the plan explains the progress board under ``bim_from_cloud``
        (:meth:`~workface.core.detection.pipeline.ProgressBoard.plan_order_fit`), when the pose was chosen
        by the plan order; None otherwise.
    judged_distances : (j,) float32 or None
        The distances to the surface of the points the fit was measured over, ascending, when it was
        measured (:func:`verify_alignment`): for :meth:`rmse_of_closest`.
    """

    bim_from_cloud: Similarity
    fitness: float
    rmse: float
    method: str
    max_distance: float
    warnings: tuple[str, ...] = ()
    alternatives: tuple[Similarity, ...] = ()
    symmetric: tuple[Similarity, ...] = ()
    plan_order_fit: float | None = None
    judged_distances: np.ndarray | None = field(default=None, compare=False, repr=False)

    @property
    def n_judged(self) -> int | None:
        """How many points the fit was measured over; None when their distances were not kept."""
        return None if self.judged_distances is None else len(self.judged_distances)

    def rmse_of_closest(self, count: int | None) -> float:
        """The RMSE over the ``count`` points nearest the surface of those the fit was measured over (its inliers
        among them); the whole fit's when ``count`` is None or the distances were not kept.

        Poses that put different numbers of points over the plan are compared over as many points: a pose
        laying a small part of the cloud onto one block fits those points closely, and the true pose, judged
        over the whole built part, includes the rougher ones.
        """
        if count is None or self.judged_distances is None:
            return self.rmse
        return fit_of_distances(self.judged_distances[:count], self.max_distance)[1]

    def to_dict(self) -> dict:
        return {"method": self.method, "fitness": self.fitness, "rmse": self.rmse,
                "max_distance": self.max_distance, "scale": self.bim_from_cloud.scale,
                "matrix": self.bim_from_cloud.matrix.tolist(), "warnings": list(self.warnings),
                "alternatives": [alternative.matrix.tolist() for alternative in self.alternatives],
                "symmetric_poses": [pose.matrix.tolist() for pose in self.symmetric],
                "symmetric_turns_deg": self.symmetric_turns_deg(), "plan_order_fit": self.plan_order_fit}

    def symmetric_turns_deg(self) -> list[float]:
        """The angle, degrees, by which each of the ``symmetric`` poses turns the chosen one."""
        return [(pose @ self.bim_from_cloud.inverse()).rotation_angle_deg() for pose in self.symmetric]


def similarity_umeyama(source: np.ndarray, target: np.ndarray, with_scale: bool = True) -> Similarity:
    """Least-squares similarity taking ``source`` onto ``target`` (Umeyama 1991).

    Parameters
    ----------
    source, target : (n, 3) float64
        Corresponding points, n >= 3 and not collinear.
    with_scale : bool
        Estimate the scale; otherwise it is fixed at 1.
    """
    source = np.asarray(source, dtype=np.float64).reshape(-1, 3)
    target = np.asarray(target, dtype=np.float64).reshape(-1, 3)
    if len(source) != len(target) or len(source) < 3:
        raise WorkfaceError("a similarity needs at least 3 corresponding points")
    source_mean, target_mean = source.mean(axis=0), target.mean(axis=0)
    source_centred, target_centred = source - source_mean, target - target_mean
    covariance = target_centred.T @ source_centred / len(source)
    u, singular, vt = np.linalg.svd(covariance)
    if singular[1] < 1e-12 * max(singular[0], 1e-300):
        raise WorkfaceError("the corresponding points are collinear; the similarity is undetermined")
    sign = np.eye(3)
    sign[2, 2] = np.sign(np.linalg.det(u) * np.linalg.det(vt)) or 1.0
    rotation = u @ sign @ vt
    variance = (source_centred ** 2).sum() / len(source)
    scale = float(np.trace(np.diag(singular) @ sign) / variance) if with_scale else 1.0
    return Similarity(scale, rotation, target_mean - scale * rotation @ source_mean)


def read_transform(path: str | os.PathLike) -> Similarity:
    """Read a similarity from CloudCompare's text layout or from JSON.

    CloudCompare writes (and the method's reference plans used)::

        transformation matrix:
        0.99 -0.01 0.00 1.25
        ...four rows of four numbers...

    Plain text holding just 16 numbers is accepted too. JSON is either a 4 x 4 list of lists or
    ``{"matrix": [[...], ...]}``.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise WorkfaceError(f"cannot read transform file {path}: {error}") from error
    stripped = text.strip()
    if stripped.startswith(("{", "[")):
        try:
            document = json.loads(stripped)
        except json.JSONDecodeError as error:
            raise WorkfaceError(f"{path} is not valid JSON: {error}") from error
        matrix = document.get("matrix") if isinstance(document, dict) else document
        try:
            return Similarity.from_matrix(np.array(matrix, dtype=np.float64))
        except (TypeError, ValueError) as error:
            raise WorkfaceError(f"{path}: \"matrix\" must be a 4 x 4 list of numbers") from error
    body = re.split(r"transformation matrix\s*:", text, flags=re.IGNORECASE)[-1]
    numbers = re.findall(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?", body)
    if len(numbers) < 16:
        raise WorkfaceError(f"{path} holds no 4 x 4 transformation matrix (found {len(numbers)} numbers)")
    return Similarity.from_matrix(np.array(numbers[:16], dtype=np.float64).reshape(4, 4))


def surface_samples(vertices: np.ndarray, faces: np.ndarray, spacing: float = 0.01,
                    max_points: int = 400_000) -> np.ndarray:
    """Equally spaced points on a triangle mesh, ``spacing`` apart (coarser if that would exceed ``max_points``).

    Parameters
    ----------
    vertices : (v, 3) float64
    faces : (m, 3) int64

    Returns
    -------
    (n, 3) float64
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) == 0:
        raise WorkfaceError("the as-planned surface has no triangles")
    return sample_surface(vertices, faces, density=surface_sample_density(vertices, faces, spacing, max_points))


def surface_sample_density(vertices: np.ndarray, faces: np.ndarray, spacing: float = 0.01,
                           max_points: int = 400_000) -> float:
    """Points per square metre :func:`surface_samples` uses for this mesh."""
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    return min(1.0 / spacing ** 2, max_points / max(area, 1e-12))


def fit_of_distances(distances: np.ndarray, max_distance: float) -> tuple[float, float]:
    """Fitness and RMSE of points at these ``(n,)`` distances from the plan's surface.

    Returns
    -------
    fitness : float
        Fraction of points within ``max_distance`` of the surface.
    rmse : float
        RMS distance of those points (NaN when there are none).
    """
    inliers = distances <= max_distance
    if not inliers.any():
        return 0.0, float("nan")
    return float(inliers.mean()), float(np.sqrt(np.mean(np.square(distances[inliers], dtype=np.float64))))


def mesh_distances(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``(n,) float64`` unsigned distance of each ``(n, 3)`` point to the triangle mesh.

    Open3D measures in float32, which is millimetres coarse at site coordinates (Lambert-72,
    UTM), so both go to float32 only after the shift to a frame at the mesh's centre.
    """
    import open3d as o3d

    vertices = np.asarray(vertices, dtype=np.float64)
    origin = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor((vertices - origin).astype(np.float32)),
                        o3d.core.Tensor(np.asarray(faces, dtype=np.uint32)))
    query = o3d.core.Tensor((np.asarray(points, dtype=np.float64).reshape(-1, 3) - origin).astype(np.float32))
    return scene.compute_distance(query).numpy().astype(np.float64)


def verify_alignment(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                     transform: Similarity | None = None, method: str = "identity",
                     max_distance: float = 0.05) -> AlignmentResult:
    """Measure how well ``transform`` (identity if None) puts the as-built points on the plan.

    Only points over the plan's footprint (:func:`over_footprint`) are judged: a site cloud
    reaches beyond the model (ground, neighbours, the open ground inside an L-shaped plan's box),
    and those points say nothing about the fit. Nor are those at the plan's base
    (:func:`above_base`): the site's ground lies there.
    """
    transform = transform or Similarity.identity()
    moved = transform.apply(points)
    inside = above_base(moved, vertices, max_distance)
    inside[inside] = over_footprint(moved[inside], vertices, faces, max_distance)
    if inside.sum() < MIN_POINTS_NEAR_PLAN:
        return AlignmentResult(transform, 0.0, float("nan"), method, max_distance)
    distances = np.sort(mesh_distances(moved[inside], vertices, faces))
    fitness, rmse = fit_of_distances(distances, max_distance)
    return AlignmentResult(transform, fitness, rmse, method, max_distance,
                           judged_distances=distances.astype(np.float32))


def above_base(points: np.ndarray, vertices: np.ndarray, margin: float) -> np.ndarray:
    """``(n,) bool``: the ``(n, 3)`` points higher than ``margin`` above the plan's base (its lowest vertex
    of the ``(v, 3)`` ``vertices``); all of them for a plan no taller than twice ``margin`` (a slab, a
    pavement), whose faces all lie within reach of the ground.

    The lowest elements rest on the ground, and the undersides no camera sees fit the ground closely
    wherever a pose lays it under them. A pose that shrinks an SfM cloud packs the site's ground under
    the blocks: on 4 SfM photos of cmu_corner built through step 10 at evening light, a pose 1.2 m off at
    half the true scale puts 225,645 points over the plan, against 104,064 for the true pose, and two thirds
    of its closest 104,064 lie on the ground, fitting at 0.9 mm against the true pose's 6.4 mm.
    """
    heights = np.asarray(vertices, dtype=np.float64)[:, 2]
    low, high = heights.min(), heights.max()
    if high - low <= 2 * margin:
        return np.ones(len(points), dtype=bool)
    return points[:, 2] > low + margin


def over_footprint(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, margin: float) -> np.ndarray:
    """``(n,) bool``: points inside the plan's box grown by ``margin`` and over its footprint.

    The footprint is the plan's surface seen from above on a raster of ``margin`` cells, grown
    by one cell, so a point within about ``margin`` of an element (sideways) is over it. Within
    ``margin`` of the plan's base level the footprint is the elements' own, on a fine raster: there
    the site's ground runs up to the elements' feet, and it is not the plan. Each of its points
    would lie up to ``margin`` off the nearest side face, and where little is built (one block) they
    outweigh the elements in the RMSE.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    low, high = vertices.min(axis=0) - margin, vertices.max(axis=0) + margin
    inside = in_box(points, low, high)
    spacing = min(0.01, margin / 2)
    plan_xy = surface_samples(vertices, faces, spacing=spacing)[:, :2]
    # A large plan is sampled coarser than asked (surface_samples' cap): no finer raster than its
    # samples, and none of more than MAX_FOOTPRINT_CELLS over a wide, sparsely built site.
    fine = max(1.0 / np.sqrt(surface_sample_density(vertices, faces, spacing)),
               float(np.sqrt(np.prod(high[:2] - low[:2]) / MAX_FOOTPRINT_CELLS)))
    at_base = points[:, 2] < vertices[:, 2].min() + margin
    beside = inside & ~at_base
    inside[beside] = _raster_footprint(plan_xy, low[:2], high[:2], margin, points[beside, :2])
    if (inside & at_base).any():
        inside[inside & at_base] = _raster_footprint(plan_xy, low[:2], high[:2], fine,
                                                     points[inside & at_base, :2])
    return inside


def _raster_footprint(plan_xy: np.ndarray, low: np.ndarray, high: np.ndarray, cell: float,
                      query_xy: np.ndarray) -> np.ndarray:
    """``(q,) bool``: which ``(q, 2)`` query points fall in the cells of a ``cell``-sized raster over
    ``low``..``high`` that hold one of the ``(p, 2)`` plan samples, or next to one."""
    from scipy import ndimage

    shape = tuple(np.floor((high - low) / cell).astype(int) + 1)
    footprint = np.zeros(shape, dtype=bool)
    footprint[tuple(np.floor((plan_xy - low) / cell).astype(np.int64).T)] = True
    footprint = ndimage.binary_dilation(footprint, np.ones((3, 3), dtype=bool))
    cells = np.clip(np.floor((query_xy - low) / cell).astype(np.int64), 0, np.array(shape) - 1)
    return footprint[tuple(cells.T)]


def meets_quality(result: AlignmentResult, min_fitness: float = MIN_FITNESS, max_rmse: float = MAX_RMSE) -> bool:
    """Whether ``result`` passes the quality gate (an unmeasured fit, NaN RMSE, does not)."""
    return result.fitness >= min_fitness and result.rmse <= max_rmse


def require_quality(result: AlignmentResult, min_fitness: float = MIN_FITNESS,
                    max_rmse: float = MAX_RMSE) -> AlignmentResult:
    """The quality gate: return ``result`` if good enough, else raise WorkfaceError saying why."""
    if not meets_quality(result, min_fitness, max_rmse):
        raise WorkfaceError(
            f"alignment ({result.method}) is too poor to report progress: fitness {result.fitness:.2f} "
            f"(need >= {min_fitness:.2f}), RMSE {result.rmse * 1000:.1f} mm (need <= {max_rmse * 1000:.1f} mm) "
            f"within {result.max_distance * 100:.0f} cm of the plan; give --transform or check the inputs")
    return result
