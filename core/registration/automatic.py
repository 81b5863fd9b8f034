"""Automatic alignment of an as-built cloud to the plan, for clouds in an unknown frame and scale.

Coarse hypotheses come from a levelled search (:mod:`workface.core.registration.levelled_search`: the cloud's
dominant plane taken for the ground and put on the plan's bottom or a slab, the scale from the
heights of horizontal surfaces against the plan's upward faces, yaw and position by correlating
occupancy grids) and from FPFH features with RANSAC. Each is refined by ICP on the plan's
neighbourhood (rigid, then scaled point-to-plane), the best levelled ones also by a direct search of
the shift that most raises the score, and all are ranked by the plan area they cover times their
precision squared, so shrinking a cloud into the plan gains nothing. A warning is raised when a very
different pose fits almost as well (a symmetric built part, or too little of the plan seen to tell;
:mod:`workface.core.registration.symmetry` tells them apart).
"""

import hashlib
from collections.abc import Sequence
from dataclasses import replace
from functools import cached_property

import numpy as np

from workface.core.boxes import in_box
from workface.core.cameras.camera import within_reach
from workface.core.cameras.rigs import VISIBILITY_DISTANCE
from workface.core.detection.surface_sampling import sample_surface
from workface.core.planned import PlannedElement
from workface.core.progress import ProgressCallback, report, subrange
from workface.core.registration.alignment import (
    MIN_POINTS_NEAR_PLAN,
    AlignmentResult,
    surface_sample_density,
    surface_samples,
    verify_alignment,
)
from workface.core.registration.levelled_search import levelled_hypotheses, occupancy_grid, spread
from workface.core.transforms import Similarity
from workface.errors import WorkfaceError

#: A coarse registration fitting fewer points than this (at 1.5 feature voxels) is retried or rescaled.
COARSE_MIN_FITNESS = 0.6
RANSAC_ITERATIONS = 20_000
#: ICP may change a hypothesis's scale by at most this factor.
MAX_ICP_RESCALE = 1.1
#: The best this many levelled hypotheses after ICP are also slid, by up to SHIFT_REACH feature voxels.
SLID_HYPOTHESES = 3
SHIFT_REACH = 3.0
#: The best this many levelled poses after the slides are refined again from starts RESTART_SHIFT
#: feature voxels away along the plan's x and y axes (:func:`restarted_refinement`). Not only the
#: best: on a ZED 2i tripod set of cmu_corner built through step 10, the levelled hypothesis 19 cm
#: from the truth settles in the next basin along a wall and loses to a half-turned one (score 0.0155
#: after its restart); restarted, it reaches the truth (8 mm, score 0.170).
RESTARTED_HYPOTHESES = 2
RESTART_SHIFT = 2.0
#: The shift search scores this many occupied cells of each grid (a random sample) per shift.
SHIFT_SAMPLES = 20_000
#: The shift search scores this many shifts at once (a batch's lookups take some 20 MB).
SHIFT_BATCH = 128
#: Point-to-plane fits use at most this many points (a fixed random sample): seven unknowns need no
#: more, and a tripod set's registration runs some 60 fits of up to 15 steps each.
FIT_SAMPLES = 20_000
#: The registration works on at most this many points of the cloud (a fixed random sample, after the
#: crop to the cameras' reach); its result's fit is measured on the whole cloud. Each of its steps
#: samples fewer still (:data:`FIT_SAMPLES`, :data:`SCORE_SAMPLES`), so more points only cost time:
#: every pose tried moves the cloud, and moving a 640 x 480 tripod set's 1.8 M points hundreds of times
#: would be most of the registration's time.
REGISTRATION_POINTS = 400_000
#: Scores and fits judge at most this many points (a fixed random sample): a share of 200 000
#: points has a standard error of at most 0.11 percentage points.
SCORE_SAMPLES = 200_000
#: A point-to-plane fit has converged when a step moves no point of the fit by more than this share
#: of the pairing distance (a rotation of this many radians per unit of the points' radius).
CONVERGED_STEP = 1e-3
#: :func:`_scaled_icp`'s rounds, coarse to fine: (correspondence distance, sampling) in feature voxels.
ICP_ROUNDS = ((3.0, 1.0), (1.0, 0.5), (0.3, 0.25))
#: Nearest-neighbour queries use every core (-1): their answers do not depend on the number of threads.
QUERY_WORKERS = -1
#: Hypotheses scoring at least this fraction of the best are offered as alternatives. Low on
#: purpose: on a tripod set of cmu_corner built through step 6, the pose within 4 cm of the truth
#: scores 0.31 of a pose 3.9 m away that lays the built L onto the plan's other arm.
ALTERNATIVE_SCORE_RATIO = 0.2
#: Poses this many degrees apart (or a voxel apart) are distinct alternatives.
DISTINCT_ANGLE_DEG = 10.0
#: A pose turned away from the chosen one that scores this share of it makes the pose ambiguous.
AMBIGUOUS_SCORE_RATIO = 0.9


class _IcpTarget:
    """Plan-side samples ``(k, 3)`` that hypotheses are refined against, with what every refinement needs of
    them built on first use and shared: their Open3D clouds with normals at :func:`_scaled_icp`'s spacings,
    and a KD-tree for :func:`_scaled_point_to_plane`, which also takes their given unit ``normals`` ``(k, 3)``.

    A registration refines a few dozen poses against the same target (the hypotheses, their slides and
    restarts), so these are built once per target, not once per pose.
    """

    def __init__(self, points: np.ndarray, voxel_size: float, normals: np.ndarray | None = None):
        self.points, self.voxel_size, self.normals = points, voxel_size, normals

    @cached_property
    def tree(self):
        from scipy.spatial import cKDTree

        return cKDTree(self.points)

    @cached_property
    def icp_clouds(self) -> tuple:
        """The Open3D clouds with normals of :data:`ICP_ROUNDS`, one per round."""
        full = _point_cloud(self.points, self.voxel_size / 4)
        return tuple(full if spacing == 0.25 else full.voxel_down_sample(spacing * self.voxel_size)
                     for _, spacing in ICP_ROUNDS)


def align_automatically(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                        estimate_scale: bool = True, voxel_size: float | None = None,
                        max_distance: float = 0.05, seed: int = 0, camera_centres: np.ndarray | None = None,
                        restarts: int = RESTARTED_HYPOTHESES, elements: Sequence[PlannedElement] | None = None,
                        scale_reference: np.ndarray | None = None,
                        progress: ProgressCallback | None = None) -> AlignmentResult:
    """Register an as-built cloud to the as-planned surface: coarse hypotheses, then scaled ICP on the plan's
    neighbourhood.

    Two sources of coarse hypotheses, all refined and the best kept:

    * a levelled search (:func:`~workface.core.registration.levelled_search.levelled_hypotheses`): the cloud's
      dominant plane is taken for the ground or a slab, which puts "up" and one height; the scale
      comes from the heights of the cloud's horizontal surfaces matched to the plan's upward faces;
      yaw and plan position are then searched exhaustively by correlating voxel grids. This
      handles an SfM cloud of unknown scale that holds far more ground and site than plan;
    * FPFH features + fast global registration (RANSAC as fallback) at a few scales around the
      ratio of the clouds' spreads, for clouds without a ground plane.

    Each hypothesis is refined by ICP on the points it puts within a few voxels of the plan's box,
    so the ground and the site around do not drag the scale, and scored by the plan area it
    covers times its precision squared (:func:`_hypothesis_score`; a cloud shrunk into the plan
    gains nothing). The :data:`SLID_HYPOTHESES` best levelled ones get two more chances
    (:func:`_slid_refinement`), which catch ICP settling a few centimetres off, and the ``restarts``
    best levelled ones after that four more each (:func:`restarted_refinement`), which catch them
    settling in the next basin.

    Parameters
    ----------
    points : (n, 3) float64
        As-built cloud in its own frame (metric if ``estimate_scale`` is False).
    vertices : (v, 3) float64, faces : (m, 3) int64
        As-planned surface in the BIM frame (z up).
    estimate_scale : bool
        The source is an SfM model of unknown scale.
    voxel_size : float, optional
        Feature scale in the BIM frame; default :func:`feature_voxel_size`.
    max_distance : float
        Inlier distance for the reported fitness and RMSE, metres.
    camera_centres : (k, 3) float64, optional
        For a metric cloud: the centres of the cameras that took it, in the cloud's frame. Points
        farther than :data:`~workface.core.cameras.rigs.VISIBILITY_DISTANCE` from every camera are then left
        out of the registration: detection sees nothing there, and a photographed site reaches to
        the horizon, whose ground and clutter outweigh the plan in every search.
    restarts : int
        How many of the best levelled poses are refined again from shifted starts (four more
        refinements each; registrations that only offer hypotheses to choose from, such as the
        plan's prefixes, take 0).
    elements : sequence of PlannedElement, optional
        The plan's elements with a plan step. With them, of the poses scoring at least
        :data:`ALTERNATIVE_SCORE_RATIO` of the best, those whose covered elements are further from a
        built prefix of the plan than another's
        (:func:`~workface.core.registration.symmetry.plan_order_disorder`) are restarted and ranked after
        the rest: the geometric score alone can prefer a pose that lays the built part, rescaled, onto
        the plan's unbuilt parts.
    scale_reference : (r, 3) float64, optional
        With ``estimate_scale``: samples of the surface whose spread, against the cloud's, gives the
        first guess of the cloud's scale, around which the searches try theirs; default the samples of
        ``vertices`` and ``faces``. The photos of a site take in its surroundings whatever is built, so a
        registration to a built part of the plan guesses from the whole plan.

    Notes
    -----
    When only a symmetric part of the plan is built (a straight row of equal blocks), the geometry
    fixes the pose only up to that symmetry; the result then carries a warning.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    vertices, faces = np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)
    if camera_centres is not None and estimate_scale:
        raise WorkfaceError("camera centres bound the registration of a metric cloud only")
    registered = _registration_points(points, camera_centres)
    if len(registered) < 100:
        where = "" if camera_centres is None else " near the cameras"
        raise WorkfaceError(f"the as-built cloud has only {len(registered)} points{where}; too few to align")
    voxel_size = voxel_size or feature_voxel_size(vertices, faces)
    ranked = _register(registered, vertices, faces, estimate_scale, voxel_size, seed, camera_centres, restarts,
                       elements, scale_reference, progress)
    report(progress, 0.97, "alignment: measuring fit")
    result = verify_alignment(points, vertices, faces, ranked[0][0], "automatic", max_distance)
    report(progress, 1.0, "alignment: done")
    return replace(result, warnings=ambiguity_warnings(ranked),
                   alternatives=_alternatives(ranked, registered, voxel_size))


def feature_voxel_size(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The default feature scale of a registration to this surface: 1/40 of its bounding-box diagonal."""
    return float(np.linalg.norm(np.ptp(vertices[np.unique(faces)], axis=0))) / 40.0


def _register(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, estimate_scale: bool,
              voxel_size: float, seed: int, camera_centres: np.ndarray | None, restarts: int,
              elements: Sequence[PlannedElement] | None, scale_reference: np.ndarray | None,
              progress: ProgressCallback | None) -> list[tuple[Similarity, float]]:
    """The refined hypotheses for ``points`` with their scores, best first (see :func:`align_automatically`;
    with ``elements``, out of plan order ones after the rest, :func:`_out_of_order`).

    With ``camera_centres``, a hypothesis is scored against the plan faces whose front one of its
    moved cameras faces: a photographed point cannot lie on a face turned away from every camera,
    so what a pose puts on such faces does not count for it.
    """
    target = surface_samples(vertices, faces)
    report(progress, 0.02, "alignment: levelled search")
    reference = target if scale_reference is None else scale_reference
    hypotheses = levelled_hypotheses(points, vertices, faces, target, voxel_size, estimate_scale, seed,
                                      subrange(progress, 0.02, 0.5), reference)
    report(progress, 0.5, "alignment: FPFH registration")
    hypotheses.append((_fpfh_hypothesis(points, target, voxel_size, estimate_scale, seed, reference), None))
    seen_from_above = surface_samples(vertices, faces_not_facing_down(vertices, faces))
    ground_targets = {ground: _ground_target(seen_from_above, target, ground, voxel_size)
                      for ground in {ground for _, ground in hypotheses if ground is not None}}
    refined = []
    for number, (initial, ground) in enumerate(hypotheses):
        report(progress, 0.6 + 0.25 * number / len(hypotheses),
               f"alignment: ICP on hypothesis {number + 1} of {len(hypotheses)}")
        refined.append(_refine(points, target, initial, voxel_size, estimate_scale, ground_targets.get(ground)))

    score = _pose_scorer(points, vertices, faces, target, voxel_size, camera_centres)
    scores = [score(t) for t in refined]

    def ranking() -> list[int]:
        out_of_order = _out_of_order(points, refined, scores, elements)
        return sorted(range(len(refined)), key=lambda index: (out_of_order[index], -scores[index]))

    def best_levelled(count: int) -> list[int]:
        return [index for index in np.argsort(scores)[::-1] if hypotheses[index][1] is not None][:count]

    slid = best_levelled(SLID_HYPOTHESES)
    for number, index in enumerate(slid):
        report(progress, 0.85 + 0.04 * number, f"alignment: sliding hypothesis {number + 1} of {len(slid)}")
        initial, ground = hypotheses[index]
        refined[index] = _slid_refinement(points, target, initial, refined[index], voxel_size, estimate_scale,
                                          ground_targets[ground])
        scores[index] = score(refined[index])
    # The restarts go to the best in plan order: on the cmu_corner row, the pose laid onto the unbuilt
    # arm at twice the scale and the row's half turn took both, and the true pose, left 5.9 cm off
    # without one, lost to its half turn; restarted, it scores above both.
    restarted = [index for index in ranking() if hypotheses[index][1] is not None][:restarts]
    for number, index in enumerate(restarted):
        report(progress, 0.95 + 0.02 * number, f"alignment: restarting pose {number + 1} of {len(restarted)} "
                                               f"from shifted starts")
        refined[index], scores[index] = _restarted(points, target, refined[index], scores[index], voxel_size,
                                                   estimate_scale, ground_targets[hypotheses[index][1]], score)
    return [(refined[index], scores[index]) for index in ranking()]


def _out_of_order(points: np.ndarray, poses: list[Similarity], scores: list[float],
                  elements: Sequence[PlannedElement] | None) -> list[bool]:
    """For each pose, whether it ranks after the others: it scores less than
    :data:`ALTERNATIVE_SCORE_RATIO` of the best, or its covered elements are further from a built prefix
    of the plan than those of another pose that scores that much
    (:func:`~workface.core.registration.symmetry.plan_order_disorder`). Without ``elements`` none is."""
    if not elements:
        return [False] * len(poses)
    # symmetry builds on this module, so it is imported when used.
    from workface.core.registration.symmetry import plan_order_disorder

    best = max(scores)
    contenders = [index for index, score in enumerate(scores) if best > 0 and score >= ALTERNATIVE_SCORE_RATIO * best]
    if not contenders:
        return [False] * len(poses)
    disorder = dict(zip(contenders, plan_order_disorder(points, elements, [poses[i] for i in contenders])))
    least = min(disorder.values())
    return [index not in disorder or disorder[index] > least for index in range(len(poses))]


def restarted_refinement(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, transform: Similarity,
                         ground: float, estimate_scale: bool = True, voxel_size: float | None = None,
                         camera_centres: np.ndarray | None = None) -> Similarity:
    """``transform``, or the best-scoring of its refinements restarted from four shifted starts.

    A levelled registration can settle in the next basin: on a 12-image tripod set of cmu_corner
    built through step 10, it can settle 16 cm along one wall and 4 cm down from the truth (fitness 0.99,
    RMSE 10 mm, both within the quality gate, and step 9 reported), a shift no slide
    (:func:`_slid_refinement`, up to :data:`SHIFT_REACH` voxels sideways and one cell in height)
    reaches. Started :data:`RESTART_SHIFT` feature voxels away along each of the plan's +x, -x, +y
    and -y, refitted on the ground and slid, one start lands in the true basin, which scores twice
    as high; from the true pose every start comes back to it.

    Parameters
    ----------
    transform : Similarity
        The registration to restart.
    ground : float
        The plan level the cloud's ground stands on under ``transform``.
    points, vertices, faces, estimate_scale, voxel_size, camera_centres
        As for :func:`align_automatically`.
    """
    points = _registration_points(np.asarray(points, dtype=np.float64).reshape(-1, 3), camera_centres)
    voxel_size = voxel_size or feature_voxel_size(vertices, faces)
    target = surface_samples(vertices, faces)
    seen_from_above = surface_samples(vertices, faces_not_facing_down(vertices, faces))
    score = _pose_scorer(points, vertices, faces, target, voxel_size, camera_centres)
    return _restarted(points, target, transform, score(transform), voxel_size, estimate_scale,
                      _ground_target(seen_from_above, target, ground, voxel_size), score)[0]


def _restarted(points: np.ndarray, target: np.ndarray, transform: Similarity, transform_score: float,
               voxel_size: float, estimate_scale: bool, ground_target: _IcpTarget,
               score) -> tuple[Similarity, float]:
    """The best of ``transform`` (scoring ``transform_score``) and its restarts, with its ``score``
    (see :func:`restarted_refinement`)."""
    best = (transform, transform_score)
    for direction in ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)):
        shift = RESTART_SHIFT * voxel_size * np.array([*direction, 0.0])
        start = Similarity(1.0, np.eye(3), shift) @ transform
        refined = _refine(points, target, start, voxel_size, estimate_scale, ground_target)
        candidate = _slid_refinement(points, target, start, refined, voxel_size, estimate_scale, ground_target)
        candidate_score = score(candidate)
        if candidate_score > best[1]:
            best = (candidate, candidate_score)
    return best


def _pose_scorer(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, target: np.ndarray,
                 voxel_size: float, camera_centres: np.ndarray | None):
    """``score(transform) -> float``: :func:`_hypothesis_score` of the moved ``points``.

    With ``camera_centres``, a pose is scored against the plan faces whose front one of its moved
    cameras faces (see :func:`_register`).
    """
    # The facing faces are sampled as densely as the whole plan, so coverages compare.
    density = surface_sample_density(vertices, faces)
    # Nearby poses turn the same faces to the cameras: they share those faces' samples and KD-tree.
    samples_by_faces: dict[bytes, np.ndarray] = {}

    def score(transform: Similarity) -> float:
        seen = None
        if camera_centres is not None:
            facing = _facing_faces(vertices, faces, transform.apply(camera_centres))
            key = np.packbits(facing).tobytes()
            if key not in samples_by_faces:
                samples_by_faces[key] = (sample_surface(vertices, faces[facing], density) if facing.any()
                                         else np.empty((0, 3)))
            seen = samples_by_faces[key]
        return _hypothesis_score(transform.apply(points), target, voxel_size, seen)

    return score


def _fpfh_hypothesis(points: np.ndarray, target: np.ndarray, voxel_size: float, estimate_scale: bool,
                     seed: int, scale_reference: np.ndarray) -> Similarity:
    """FPFH registration at a few scales around the ratio of the spreads of ``scale_reference`` and the cloud
    (the ratio alone is a guess when the photos saw part of the plan)."""
    initial_scale = spread(scale_reference) / spread(points) if estimate_scale else 1.0
    scales = initial_scale * np.array([1.0, 0.8, 1.25, 0.64, 1.5625]) if estimate_scale else np.array([1.0])
    best = None
    for scale in scales:
        coarse = _coarse_registration(points, scale, target, voxel_size, seed)
        coarse = Similarity(coarse.scale * scale, coarse.rotation, coarse.translation)
        fitness, _ = _cloud_fit(coarse.apply(points), target, 1.5 * voxel_size)
        if best is None or fitness > best[0]:
            best = (fitness, coarse)
        if fitness >= COARSE_MIN_FITNESS:
            break
    return best[1]


#: The last cloud :func:`_registration_points` prepared, by the digest of the cloud and the cameras.
_LAST_REGISTRATION_POINTS: dict[bytes, np.ndarray] = {}


def _registration_points(points: np.ndarray, camera_centres: np.ndarray | None) -> np.ndarray:
    """The ``(k, 3)`` points of the ``(n, 3)`` cloud that a registration works on: those within
    :data:`~workface.core.cameras.rigs.VISIBILITY_DISTANCE` of one of the ``(c, 3)`` cameras when they are
    given, and of those :data:`REGISTRATION_POINTS` at most (:func:`fixed_sample`).

    The plan-order registration registers one cloud to the whole plan and to each of its built
    prefixes, and restarts poses of it, each from the whole cloud: the last cloud's points are kept.
    """
    key = hashlib.blake2b(np.ascontiguousarray(points, dtype=np.float64)).digest() + (
        b"" if camera_centres is None else np.ascontiguousarray(camera_centres, dtype=np.float64).tobytes())
    prepared = _LAST_REGISTRATION_POINTS.get(key)
    if prepared is None:
        reached = points if camera_centres is None else points[within_reach(points, camera_centres,
                                                                             VISIBILITY_DISTANCE)]
        prepared = fixed_sample(reached, REGISTRATION_POINTS)
        # One entry: registrations running side by side (threads of a batch) only prepare theirs again.
        _LAST_REGISTRATION_POINTS.clear()
        _LAST_REGISTRATION_POINTS[key] = prepared
    return prepared


def fixed_sample(points: np.ndarray, count: int) -> np.ndarray:
    """``points`` ``(n, ...)``, or ``count`` of them drawn at random without replacement when there are more,
    in their order; the draw is seeded, so the same points give the same sample on every call."""
    if len(points) <= count:
        return points
    return points[np.sort(np.random.default_rng(0).choice(len(points), count, replace=False))]


def _near_plan(moved: np.ndarray, target: np.ndarray, margin: float) -> np.ndarray:
    """``(n,) bool``: moved points inside the plan's box grown by ``margin``."""
    return in_box(moved, target.min(axis=0) - margin, target.max(axis=0) + margin)


def _fitted_points(points: np.ndarray, target: np.ndarray, initial: Similarity,
                   voxel_size: float) -> np.ndarray | None:
    """``(k, 3)``: the points a refinement of ``initial`` fits, those it puts within 3 voxels of the plan's box.

    None when fewer than :data:`MIN_POINTS_NEAR_PLAN`.
    """
    near = _near_plan(initial.apply(points), target, 3.0 * voxel_size)
    return points[near] if near.sum() >= MIN_POINTS_NEAR_PLAN else None


def _refine(points: np.ndarray, target: np.ndarray, initial: Similarity, voxel_size: float,
            estimate_scale: bool, ground_target: _IcpTarget | None = None) -> Similarity:
    """ICP on the points ``initial`` puts near the plan.

    With a ``ground_target`` (:func:`_ground_target`: the levelled search put the cloud's dominant
    plane on a plan level) rigid ICP comes first, then the scale from close point-to-plane pairs:
    scaled point-to-point ICP drifts here, pulled by the plan's unbuilt parts. ``initial`` comes
    back unchanged when too few points are near the plan, or when ICP changed the scale by more
    than :data:`MAX_ICP_RESCALE`.
    """
    points = _fitted_points(points, target, initial, voxel_size)
    if points is None:
        return initial
    if ground_target is None:
        refined = _scaled_icp(points, _IcpTarget(target, voxel_size), initial, voxel_size, estimate_scale)
    else:
        refined = _scaled_icp(points, ground_target, initial, voxel_size, False)
        if estimate_scale:
            refined = _scaled_point_to_plane(points, ground_target, refined, 0.25 * voxel_size)
    return refined if abs(np.log(refined.scale / initial.scale)) <= np.log(MAX_ICP_RESCALE) else initial


def _slid_refinement(points: np.ndarray, target: np.ndarray, initial: Similarity, refined: Similarity,
                     voxel_size: float, estimate_scale: bool, ground_target: _IcpTarget) -> Similarity:
    """The best-scoring of ``refined`` (ICP from the levelled hypothesis ``initial``) and two slid restarts.

    On a levelled site cloud ICP can settle a few centimetres off, or turn a degree or two: the
    ground and the tops of the units hold most pairs, and a slide along them costs nothing. So
    ``refined`` and ``initial`` are each slid by the shift that most raises the score
    (:func:`_best_shift`) and refitted point-to-plane on close pairs; the candidate with the
    highest :func:`_hypothesis_score` wins (one that changed the scale by more than
    :data:`MAX_ICP_RESCALE` does not take part).
    """
    points = _fitted_points(points, target, initial, voxel_size)
    if points is None:
        return refined
    candidates = [refined]
    for start in (refined, initial):
        slid = Similarity(1.0, np.eye(3), _best_shift(points, target, start, voxel_size)) @ start
        fitted = _scaled_point_to_plane(points, ground_target, slid, 0.25 * voxel_size, with_scale=estimate_scale)
        if abs(np.log(fitted.scale / initial.scale)) <= np.log(MAX_ICP_RESCALE):
            candidates.append(fitted)
    return max(candidates, key=lambda candidate: _hypothesis_score(candidate.apply(points), target, voxel_size))


def _best_shift(points: np.ndarray, target: np.ndarray, transform: Similarity, voxel_size: float) -> np.ndarray:
    """``(3,) float64`` translation of the levelled, moved ``points`` that most raises the score, or zeros.

    ICP loses the points of a wall face that is a few centimetres off: paired only within a
    quarter voxel, they drop out instead of pulling back. The score counts them, so the shift is
    searched directly, on grids of eighth-voxel cells: the plan's and the cloud's occupancy grown
    by two cells (about the score's pairing distance), sideways shifts up to :data:`SHIFT_REACH`
    voxels in steps of two cells, then one cell around the best. The cloud stands on its ground,
    so its height moves one cell at most: searched wider, a spurious peak a centimetre up beat the
    true sideways shift on one SfM cloud.
    """
    cell = 0.125 * voxel_size
    moved = transform.apply(points)
    moved = moved[_near_plan(moved, target, voxel_size)]
    if len(moved) < MIN_POINTS_NEAR_PLAN:
        return np.zeros(3)
    reach = int(np.ceil(SHIFT_REACH * voxel_size / cell))
    reach = np.array([reach, reach, 0])
    low = np.minimum(moved.min(axis=0), target.min(axis=0)) - (reach + 3) * cell
    shape = np.ceil((np.maximum(moved.max(axis=0), target.max(axis=0)) + (reach + 3) * cell - low) / cell).astype(int)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    plan_near = _grown(occupancy_grid(target, low, cell, tuple(shape), dtype=bool), 2).ravel()
    cloud_near = _grown(occupancy_grid(moved, low, cell, tuple(shape), dtype=bool), 2).ravel()
    rng = np.random.default_rng(0)
    cloud_cells, counts = np.unique(np.floor((moved - low) / cell).astype(np.int64) @ strides, return_counts=True)
    # The samples are taken in cell order: the lookups of each shift then walk the grids forwards.
    kept = np.sort(rng.permutation(len(cloud_cells))[:SHIFT_SAMPLES])
    cloud_cells, counts = cloud_cells[kept], counts[kept]
    plan_cells = np.unique(np.floor((target - low) / cell).astype(np.int64) @ strides)
    plan_cells = plan_cells[np.sort(rng.permutation(len(plan_cells))[:SHIFT_SAMPLES])]

    def scores(steps: np.ndarray) -> np.ndarray:
        offsets = steps @ strides
        values = np.empty(len(steps))
        for first in range(0, len(offsets), SHIFT_BATCH):
            batch = offsets[first:first + SHIFT_BATCH, None]
            precision = plan_near[cloud_cells + batch] @ counts / counts.sum()
            values[first:first + SHIFT_BATCH] = (np.count_nonzero(cloud_near[plan_cells - batch], axis=1)
                                                 / len(plan_cells) * precision ** 2)
        return values

    coarse = np.stack(np.meshgrid(*[np.arange(-r, r + 1, 2) for r in reach], indexing="ij"), axis=-1).reshape(-1, 3)
    around = coarse[np.argmax(scores(coarse))] + np.indices((3, 3, 3)).reshape(3, -1).T - 1
    steps = np.vstack([np.zeros((1, 3), dtype=np.int64), around])
    values = scores(steps)
    return steps[np.argmax(values)] * cell


def _grown(occupied: np.ndarray, cells: int) -> np.ndarray:
    """The ``occupied`` grid (bool, any shape) grown by ``cells`` cells along every axis: a cell is set when
    one within ``cells`` of it along each axis is (a cube of side ``2 * cells + 1``).

    The same as a maximum filter of that size, a few times faster on a boolean grid: one shifted
    ``or`` per axis and offset.
    """
    grown = occupied
    for axis in range(occupied.ndim):
        source, grown = grown, grown.copy()
        for offset in range(1, cells + 1):
            ahead = [slice(None)] * occupied.ndim
            behind = [slice(None)] * occupied.ndim
            ahead[axis], behind[axis] = slice(offset, None), slice(None, -offset)
            grown[tuple(ahead)] |= source[tuple(behind)]
            grown[tuple(behind)] |= source[tuple(ahead)]
    return grown


def _ground_target(seen_from_above: np.ndarray, target: np.ndarray, ground: float,
                   voxel_size: float) -> _IcpTarget:
    """ICP target for a cloud whose ground is at ``ground``, with unit normals.

    The samples of the plan's faces that do not face down (photos taken from the ground never see
    those, and the bottoms of an unbuilt upper course would pull on the tops of the course below),
    plus the ground plane around the plan, so that the ground points next to the plan pull towards
    their true place instead of shrinking the cloud; thinned to a quarter voxel.
    """
    import open3d as o3d

    samples = np.vstack([seen_from_above, _ground_samples(target, ground, 3.0 * voxel_size)])
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(samples)).voxel_down_sample(voxel_size / 4)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(12))
    return _IcpTarget(np.asarray(cloud.points), voxel_size, np.asarray(cloud.normals))


def _scaled_point_to_plane(points: np.ndarray, target: _IcpTarget, initial: Similarity, distance: float,
                           iterations: int = 15, with_scale: bool = True) -> Similarity:
    """Similarity ICP minimising point-to-plane distances (Open3D's point-to-plane is rigid only).

    Each step linearises ``x' = s R (x - c) + c + t`` about the current pose (small rotation
    vector, translation, log-scale unless ``with_scale`` is False) for the pairs closer than
    ``distance`` and solves the least-squares system; it stops when a step moves the points by less
    than :data:`CONVERGED_STEP` of ``distance``. ``target`` has normals.
    At most :data:`FIT_SAMPLES` points take part (a fixed random sample): seven unknowns need no more.
    """
    from scipy.spatial.transform import Rotation

    points = fixed_sample(points, FIT_SAMPLES)
    tree, target, normals = target.tree, target.points, target.normals
    transform = initial
    for _ in range(iterations):
        moved = transform.apply(points)
        gaps, nearest = tree.query(moved, distance_upper_bound=distance, workers=QUERY_WORKERS)
        paired = np.isfinite(gaps)
        if paired.sum() < MIN_POINTS_NEAR_PLAN:
            break
        x, y, n = moved[paired], target[nearest[paired]], normals[nearest[paired]]
        centre = x.mean(axis=0)
        offsets = x - centre
        system = np.column_stack([np.cross(offsets, n), n] + ([(offsets * n).sum(axis=1)] if with_scale else []))
        solution = np.linalg.lstsq(system, -((x - y) * n).sum(axis=1), rcond=None)[0]
        rotation = Rotation.from_rotvec(solution[:3]).as_matrix()
        scale = float(np.exp(solution[6])) if with_scale else 1.0
        step = Similarity(scale, rotation, centre + solution[3:6] - scale * rotation @ centre)
        transform = step @ transform
        radius = float(np.sqrt((offsets ** 2).sum(axis=1).max()))
        moved_by = np.linalg.norm(solution[3:6]) + radius * np.linalg.norm(
            np.append(solution[:3], solution[6:]))
        if moved_by < CONVERGED_STEP * distance:
            break
    return transform


def _facing_faces(vertices: np.ndarray, faces: np.ndarray, camera_centres: np.ndarray) -> np.ndarray:
    """``(m,) bool``: the ``(m, 3)`` faces whose outward side faces one of the ``(k, 3)`` cameras."""
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    normals = np.cross(b - a, c - a)
    towards = camera_centres[None, :, :] - ((a + b + c) / 3.0)[:, None, :]
    return np.any(np.einsum("mj,mkj->mk", normals, towards) > 0, axis=1)


def faces_not_facing_down(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``(k, 3) int64``: the faces whose outward normal is not within 60 degrees of straight down."""
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    normals = np.cross(b - a, c - a)
    return faces[normals[:, 2] >= -0.5 * np.linalg.norm(normals, axis=1)]


def _ground_samples(target: np.ndarray, ground: float, margin: float, spacing: float = 0.01) -> np.ndarray:
    """``(k, 3) float64`` grid at height ``ground`` over the plan's footprint grown by ``margin``."""
    low, high = target.min(axis=0)[:2] - margin, target.max(axis=0)[:2] + margin
    xs, ys = np.arange(low[0], high[0], spacing), np.arange(low[1], high[1], spacing)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    return np.column_stack([grid, np.full(len(grid), ground)])


def _hypothesis_score(moved: np.ndarray, target: np.ndarray, voxel_size: float,
                      seen: np.ndarray | None = None) -> float:
    """Plan area covered times precision squared, in BIM units so that no scale is favoured.

    ``coverage`` is the share of the plan's surface samples with a moved point within a quarter
    voxel, ``precision`` the share of the moved points near the plan's box that lie that close
    to the plan. A cloud shrunk into the plan covers little; one blown up lies beside it.
    ``seen`` (a subset of ``target``, the samples the cameras could see) is then what counts
    as the plan, still as a share of all of ``target``. Of the points near the plan's box,
    :data:`SCORE_SAMPLES` at most take part (:func:`fixed_sample`).
    """
    from scipy.spatial import cKDTree

    seen = target if seen is None else seen
    near = _near_plan(moved, target, voxel_size)
    if near.sum() < MIN_POINTS_NEAR_PLAN or len(seen) == 0:
        return 0.0
    distance = 0.25 * voxel_size
    judged = fixed_sample(moved[near], SCORE_SAMPLES)
    precision, _ = _cloud_fit(judged, seen, distance)
    # A tree queried once: an unbalanced one builds in half the time, and its answers are the same.
    covered, _ = cKDTree(judged, balanced_tree=False, compact_nodes=False).query(
        seen, distance_upper_bound=distance, workers=QUERY_WORKERS)
    return float(np.isfinite(covered).sum() / len(target)) * precision ** 2


def ambiguity_warnings(ranked: list[tuple[Similarity, float]]) -> tuple[str, ...]:
    """A warning when a clearly different pose scores nearly as well as the chosen one.

    Parameters
    ----------
    ranked : list of (Similarity, float)
        Refined poses and their scores, best first; the first is the chosen pose.

    Returns
    -------
    One warning when a pose turned more than :data:`DISTINCT_ANGLE_DEG` from the chosen one scores
    at least :data:`AMBIGUOUS_SCORE_RATIO` of it, else none. Poses that differ only by a shift
    are left to :func:`_alternatives`.
    """
    best, best_score = ranked[0]
    for transform, score in ranked[1:]:
        if score < AMBIGUOUS_SCORE_RATIO * best_score:
            break
        angle = (transform @ best.inverse()).rotation_angle_deg()
        if angle > DISTINCT_ANGLE_DEG:
            return (f"the pose is ambiguous: one {angle:.0f} degrees away fits almost as well "
                    f"(score {score / best_score:.2f} of the best); check the cameras or give --transform",)
    return ()


def _alternatives(ranked: list[tuple[Similarity, float]], points: np.ndarray,
                  voxel_size: float) -> tuple[Similarity, ...]:
    """The poses after the best that score at least :data:`ALTERNATIVE_SCORE_RATIO` of it and
    differ from the ones before (:func:`distinct_poses`)."""
    best_score = ranked[0][1]
    scored = [transform for transform, score in ranked
              if best_score > 0 and score >= ALTERNATIVE_SCORE_RATIO * best_score]
    return tuple(distinct_poses(scored, points, voxel_size)[1:])


def distinct_poses(poses: list[Similarity], points: np.ndarray, voxel_size: float) -> list[Similarity]:
    """``poses`` without those that repeat an earlier one (the first of each group is kept, in order).

    Two poses differ when one turns ``points`` (``(n, 3)``, the cloud they move) more than
    :data:`DISTINCT_ANGLE_DEG` from the other or moves their centroid more than ``voxel_size``.
    """
    centroid = np.mean(points, axis=0)[None]
    kept = []
    for transform in poses:
        if all((transform @ other.inverse()).rotation_angle_deg() > DISTINCT_ANGLE_DEG
               or np.linalg.norm(transform.apply(centroid)[0] - other.apply(centroid)[0]) > voxel_size
               for other in kept):
            kept.append(transform)
    return kept


def _point_cloud(points: np.ndarray, voxel_size: float):
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud = cloud.voxel_down_sample(voxel_size)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.5 * voxel_size, max_nn=30))
    return cloud


def _coarse_registration(points: np.ndarray, scale: float, target: np.ndarray, voxel_size: float,
                         seed: int) -> Similarity:
    """FPFH features + fast global registration, RANSAC if that fits poorly, of ``points * scale``; rigid."""
    import open3d as o3d

    registration = o3d.pipelines.registration
    o3d.utility.random.seed(seed)
    source_cloud, source_features = _source_features(points, scale, voxel_size)
    target_cloud, target_features = _fpfh_features(target, voxel_size)
    # Open3D warns on the terminal whenever few features survive its mutual filter, which is
    # routine for a cloud mostly of ground; the hypothesis is scored like any other.
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        result = registration.registration_fgr_based_on_feature_matching(
            source_cloud, target_cloud, source_features, target_features,
            registration.FastGlobalRegistrationOption(maximum_correspondence_distance=1.5 * voxel_size))
        if result.fitness < COARSE_MIN_FITNESS:
            result = registration.registration_ransac_based_on_feature_matching(
                source_cloud, target_cloud, source_features, target_features, True, 1.5 * voxel_size,
                registration.TransformationEstimationPointToPoint(False), 3,
                [registration.CorrespondenceCheckerBasedOnEdgeLength(0.9),
                 registration.CorrespondenceCheckerBasedOnDistance(1.5 * voxel_size)],
                registration.RANSACConvergenceCriteria(RANSAC_ITERATIONS, 0.999))
    return Similarity.from_matrix(result.transformation)


def _fpfh_features(points: np.ndarray, voxel_size: float) -> tuple:
    """The Open3D cloud of ``(n, 3)`` points thinned to ``voxel_size``, with normals, and its FPFH features."""
    import open3d as o3d

    cloud = _point_cloud(points, voxel_size)
    parameters = o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel_size, max_nn=100)
    return cloud, o3d.pipelines.registration.compute_fpfh_feature(cloud, parameters)


#: The last cloud :func:`_source_features` described, with its scale, feature scale and description.
_LAST_SOURCE_FEATURES: list[tuple[np.ndarray, float, float, tuple]] = []


def _source_features(points: np.ndarray, scale: float, voxel_size: float) -> tuple:
    """:func:`_fpfh_features` of ``points * scale``, kept for the next call on the same array: a metric
    cloud is described alike for the whole plan and each built prefix."""
    for cached, cached_scale, cached_voxel, features in tuple(_LAST_SOURCE_FEATURES):
        if cached is points and cached_scale == scale and cached_voxel == voxel_size:
            return features
    features = _fpfh_features(points * scale, voxel_size)
    _LAST_SOURCE_FEATURES[:] = [(points, scale, voxel_size, features)]
    return features


#: KD-trees of the last :data:`TARGET_TREES_KEPT` targets :func:`_target_tree` was asked for, with the
#: targets themselves.
_TARGET_TREES: list[tuple[np.ndarray, object]] = []
TARGET_TREES_KEPT = 4


def _target_tree(target: np.ndarray):
    """A KD-tree of the ``(k, 3)`` ``target``, kept for the next calls on the same array: a registration
    scores its poses against one plan sample over and over (the arrays are never changed in place)."""
    from scipy.spatial import cKDTree

    for cached, tree in tuple(_TARGET_TREES):
        if cached is target:
            return tree
    tree = cKDTree(target)
    _TARGET_TREES[:] = [*_TARGET_TREES[-(TARGET_TREES_KEPT - 1):], (target, tree)]
    return tree


def _cloud_fit(points: np.ndarray, target: np.ndarray, distance: float) -> tuple[float, float]:
    """The share of ``(n, 3)`` points within ``distance`` of ``(k, 3)`` target points and their RMS distance,
    judged on :data:`SCORE_SAMPLES` of them at most (:func:`fixed_sample`)."""
    points = fixed_sample(points, SCORE_SAMPLES)
    nearest, _ = _target_tree(target).query(points, distance_upper_bound=distance, workers=QUERY_WORKERS)
    inliers = np.isfinite(nearest)
    if not inliers.any():
        return 0.0, float("nan")
    return float(inliers.mean()), float(np.sqrt(np.mean(nearest[inliers] ** 2)))


def _scaled_icp(points: np.ndarray, target: _IcpTarget, initial: Similarity, voxel_size: float,
                estimate_scale: bool) -> Similarity:
    """Refine with ICP, shrinking the correspondence distance (:data:`ICP_ROUNDS`); the scale is refined
    point-to-point.

    Open3D's point-to-plane estimation is rigid only, so each round first refines the scale (and
    pose) point-to-point with scaling, then the pose point-to-plane (which needs the target's
    normals only).
    """
    import open3d as o3d

    registration = o3d.pipelines.registration
    transform = initial.matrix
    for (distance, spacing), target_cloud in zip(ICP_ROUNDS, target.icp_clouds):
        source_cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points)).voxel_down_sample(
            spacing * voxel_size / max(Similarity.from_matrix(transform).scale, 1e-12))
        criteria = registration.ICPConvergenceCriteria(max_iteration=30)
        if estimate_scale:
            transform = registration.registration_icp(
                source_cloud, target_cloud, distance * voxel_size, transform,
                registration.TransformationEstimationPointToPoint(True), criteria).transformation
        scale = Similarity.from_matrix(transform).scale
        scaled = o3d.geometry.PointCloud(source_cloud)
        scaled.scale(scale, center=np.zeros(3))
        rigid_initial = transform.copy()
        rigid_initial[:3, :3] /= scale
        rigid = registration.registration_icp(
            scaled, target_cloud, distance * voxel_size, rigid_initial,
            registration.TransformationEstimationPointToPlane(), criteria).transformation
        transform = rigid.copy()
        transform[:3, :3] *= scale
    return Similarity.from_matrix(transform)
