"""The pose whose progress board follows the plan order best, among poses that fit the plan's surface alike.

A partly built plan often fits turned or shifted as well as in place (a row of equal blocks, an L
seen from inside, a pallet of blocks laid onto unbuilt courses), but only in place are its
detections the first steps of the plan, clearly present, and the rest clearly absent. So the
cloud is registered to the whole plan and to the plan as built through each step
(:mod:`workface.core.registration.prefixes`), every pose that passes the quality gate moves the
cloud and its cameras onto the plan, and the pose whose board a built prefix of the plan explains
best (:meth:`~workface.core.detection.pipeline.ProgressBoard.plan_order_fit`) is taken
(:func:`choose_by_plan_order`). Those of the other poses that are turns of a symmetric built part
are recorded with it (:func:`with_symmetric_poses`).

Everything here works on arrays: the cloud ``(n, 3) float64`` and its cameras in the cloud's own
frame, the plan's :class:`~workface.core.planned.PlannedElement` s and its surface (vertices
``(v, 3) float64``, faces ``(m, 3) int64``) in the BIM frame. The surface is every element with
geometry; the elements are those with a plan step.
"""

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from workface.core.cameras.camera import Camera
from workface.core.detection.evidence import Evidence, assess_evidence
from workface.core.detection.pipeline import DetectionParameters, ProgressBoard, detect_progress
from workface.core.planned import PlannedElement
from workface.core.progress import ProgressCallback, report, subrange
from workface.core.registration.alignment import AlignmentResult, meets_quality, require_quality, verify_alignment
from workface.core.registration.automatic import (
    align_automatically,
    distinct_poses,
    feature_voxel_size,
    restarted_refinement,
)
from workface.core.registration.levelled_search import ground_level, ground_plane, ground_tilt_deg
from workface.core.registration.prefixes import register_to_prefixes
from workface.core.registration.symmetry import symmetric_poses
from workface.core.transforms import Similarity
from workface.errors import WorkfaceError

#: A pose that stands the cloud's ground (its dominant plane) further than this from level is not
#: chosen while another one keeps it nearer: sites slope, but they are not built on cliffs.
MAX_GROUND_TILT_DEG = 30.0
#: A turn of a symmetric built part explains the plan order about as well as the chosen pose: its
#: board's fit falls short of the chosen one's by at most this share of it. On tripod sets of
#: cmu_corner, half turns of the built row fit 0.91 to 0.98 of the chosen pose; a 102-degree
#: turn of the built L through step 6 that lies on two thirds of the same elements fits 0.37.
SYMMETRIC_FIT_SHORTFALL = 0.2
#: A restart of the chosen pose (:func:`_restarted`) whose fit to the whole plan has at most this
#: share of the chosen pose's RMSE, at a fitness as high (:data:`FITNESS_TOLERANCE`), is that pose
#: found more precisely, and is taken whatever its board reads: on a group4 SfM set of cmu_corner
#: built through step 6, the chosen prefix pose stands 18 cm along a wall (RMSE 10.2 mm, fitness
#: 0.985) and its board reads step 3 for 7 with a plan-order fit of 2.54, more than the truth's 2.06
#: (a built block hidden behind later ones reads absent there), while its restart reaches the truth
#: (4.0 mm, 0.999; cameras 5 mm off).
REFINED_RMSE_RATIO = 0.8
#: Two poses judged over numbers of points within this factor of each other are compared over all of them
#: (:func:`fits_more_precisely`); beyond it, over as many points, which trims the roughest points of the pose
#: judging more: so trimming poses judged over much the same points would favour the one judging a few more.
#: Trimmed at any ratio, the 45 kept clouds of the unknown-pose grid of cmu_corner read 2 sets refused that
#: this ratio reads right (8 SfM photos around it built through step 1 at noon, 12 tripod photos built through
#: step 3 at evening light).
JUDGED_POINTS_RATIO = 2.0
#: Fitnesses this close are alike (a pose laid on the plan's faces a few millimetres more loosely keeps
#: nearly every point within the fitness's distance).
FITNESS_TOLERANCE = 0.01
#: A pose whose board reads another step than the chosen one's rivals it when its plan-order fit falls
#: short of the chosen one's by at most this share (:func:`_step_rival_warnings`). On the tripod sets of
#: cmu_corner the right pose leads the best pose reading another step by 7 to 13 % (2.63 against 2.45
#: built through step 1, 3.57 against 3.11 through step 3); on a group4 SfM set built through step 6
#: the pose taken (step 4 for 7, RMSE 15.8 mm) led a half turn reading step 3 by 2 % (2.57 against 2.52).
RIVAL_FIT_SHORTFALL = 0.05
#: A pose is passed over for another whose board follows the plan order nearly as well
#: (:data:`RIVAL_FIT_SHORTFALL`) and whose state lays more than this many times as many of the cloud's
#: points onto what it places (:func:`outweighed`). The count depends on the state: a pose reading nothing
#: built lays none. On 8 SfM photos around cmu_corner built through step 1 at evening light, a pose 9 m off
#: that lays part of the site onto four blocks reads step 4 at a fit of 2.50, against 2.40 for a pose 9 cm
#: from the truth, which lays 2.3 times as many points onto its two.
NEAR_POINTS_RATIO = 2.0
#: A pose is also passed over for another that lays the cloud into more than this many times as many of the
#: plan's element voxels (:attr:`~workface.core.detection.pipeline.ProgressBoard.n_occupied_voxels`, counted
#: whatever the board reads) and whose board follows the plan order less closely but still
#: :data:`OUTWEIGHING_FIT_SHORTFALL` near (:func:`outweighed`). The plan-order fit credits a block read
#: absent as much as a built one read at P of 0.5, and a thin cloud leaves built blocks at P of 0.25 to
#: 0.6, so a pose that lays the cloud beside the built part can follow the plan order better than the
#: truth: on 8 SfM photos around cmu_corner built through step 8 at morning light, the true pose reads
#: step 9 at a fit of 1.63 with 1,481 voxels filled, and poses 1.9 to 3.8 m off read steps 2 to 5 at fits
#: up to 2.20 with 209 to 316; the one reading step 5 still lays 17,767 points near the four elements it
#: places, against 21,840 for the true pose.
OCCUPIED_VOXELS_RATIO = 2.0
#: How far short of a pose's plan-order fit another's may fall and still outweigh it by the voxels it fills:
#: more than the 26 % of the morning set above, less than the 40 % by which poses laying the site's clutter
#: onto the plan fall short of the true pose on 4 SfM photos of the lone block of step 1 at evening light,
#: though they fill three times its voxels (803 to 849 against 279).
OUTWEIGHING_FIT_SHORTFALL = 0.3
#: The fewest occupied voxels that outweigh another pose: about half of what a lone cmu_corner block fills
#: under the true pose in these sets (280 to 460), so that a few voxels filled by clutter do not.
MIN_OUTWEIGHING_VOXELS = 200
#: A pose reading another step than the chosen one rivals it while its plan-order fit falls short by at most
#: this share, when it outweighs the chosen pose by both counts at once: more than :data:`NEAR_POINTS_RATIO`
#: times its near points and :data:`OCCUPIED_VOXELS_RATIO` times its voxels (:func:`_step_rival_warnings`).
#: Clutter laid onto the plan fills voxels but lays few points near what the board places; a thin cloud laid
#: beside the built part lays few of either. On 8 SfM photos around cmu_corner built through step 6 at evening
#: light, the true pose reads step 7 at a fit of 1.18, 41 % short of a pose 0.4 m off reading step 3 at 2.00,
#: which lays 2,669 points near what it places and fills 339 voxels, against 11,087 and 829. Taking such a pose
#: instead of refusing takes poses laying the whole cloud turned onto the plan over those laying part of it:
#: in the same set, one 4.5 m off reading every step built.
BOTH_COUNTS_FIT_SHORTFALL = 0.5


def register_by_plan_order(points: np.ndarray, cameras: Sequence[Camera], metric: bool,
                           elements: Sequence[PlannedElement], vertices: np.ndarray, faces: np.ndarray,
                           parameters: DetectionParameters | None = None,
                           progress: ProgressCallback | None = None) -> AlignmentResult:
    """The automatic registration of a cloud to the plan, its pose chosen by the plan order.

    The cloud is registered to the whole plan's surface (rigid when ``metric``), and, when there
    are ``elements``, to the plan as built through each step
    (:func:`~workface.core.registration.prefixes.register_to_prefixes`). Of all the poses found,
    the one :func:`choose_by_plan_order` picks is taken; those of the others that are turns of a
    symmetric built part are recorded with it (:func:`with_symmetric_poses`). The quality gate,
    applied to the pose taken, raises WorkfaceError.

    Parameters
    ----------
    points : (n, 3) float64
        As-built cloud in its own frame.
    cameras : sequence of Camera
        The cameras that took it, in its frame.
    metric : bool
        Whether the cloud is in metres (only a rigid motion then separates it from the plan).
    elements : sequence of PlannedElement
        The plan's elements with a plan step, in the BIM frame.
    vertices : (v, 3) float64, faces : (m, 3) int64
        The plan's surface in the BIM frame: every element with geometry.
    parameters : DetectionParameters, optional
        For the detections that compare alternative poses.
    """
    centres = _registration_centres(cameras, metric)
    voxel_size = feature_voxel_size(vertices, faces)
    # Not gated yet: where little is built, the whole plan is the wrong target, and a built
    # prefix's pose may pass the gate where this one fails it.
    alignment = align_automatically(points, vertices, faces, estimate_scale=not metric, camera_centres=centres,
                                    progress=subrange(progress, 0.0, 0.2))
    if elements:
        prefix_poses = register_to_prefixes(points, elements, voxel_size, estimate_scale=not metric,
                                            camera_centres=centres, max_distance=alignment.max_distance,
                                            progress=subrange(progress, 0.2, 0.8))
        alignment = replace(alignment, alternatives=alignment.alternatives + prefix_poses)
    poses = (alignment.bim_from_cloud, *alignment.alternatives)
    alignment = (choose_by_plan_order(alignment, points, cameras, metric, elements, vertices, faces, parameters,
                                      subrange(progress, 0.8, 1.0))
                 if alignment.alternatives else require_quality(alignment))
    alignment = with_symmetric_poses(alignment, points, elements, poses, voxel_size, cameras, parameters)
    report(progress, 1.0, f"alignment: fitness {alignment.fitness:.2f}, RMSE {alignment.rmse * 1000:.1f} mm")
    return alignment


def choose_by_plan_order(alignment: AlignmentResult, points: np.ndarray, cameras: Sequence[Camera], metric: bool,
                         elements: Sequence[PlannedElement], vertices: np.ndarray, faces: np.ndarray,
                         parameters: DetectionParameters | None = None,
                         progress: ProgressCallback | None = None) -> AlignmentResult:
    """Of the automatic alignment's pose and its alternatives, the one whose detections best follow the plan.

    Poses that repeat an earlier one are dropped; each other one that passes the quality gate
    (the geometric best included: registered to the whole plan, a few placed blocks can fail it
    where their own built prefix fits them well) moves the cloud and the cameras onto the plan, the
    progress board is computed, and the pose whose board a built prefix of the plan explains best
    (:meth:`~workface.core.detection.pipeline.ProgressBoard.plan_order_fit`) wins; ties go to the earlier
    pose (the geometric ranking first, then the prefixes' poses). Poses that stand the cloud's ground
    more than :data:`MAX_GROUND_TILT_DEG` off level are left out while another one remains, and so are
    poses whose state does not account for the cloud
    (:attr:`~workface.core.detection.evidence.Evidence.explains_cloud`, :func:`pose_evidence`) and those
    another pose outweighs (:func:`outweighed`). A winner
    other than the geometric best (whose registration restarted it already) is refined again from
    shifted starts (:func:`_restarted`), and the refined pose taken if it holds against the others as the
    winner did and its board follows the plan
    order better or it fits the plan clearly more closely (:func:`fits_more_precisely`: a pose a few
    centimetres off can read built blocks absent, which a board credits as much as present ones). A
    plan without elements keeps the geometric choice. When no pose passes the gate, it raises
    WorkfaceError about the geometric best. A pose whose board reads another step and that fits the plan
    clearly more closely is taken instead (:func:`_most_precise_rival`). Another pose whose board reads
    another step and follows the plan order as well is warned about, or refused where the chosen pose
    does not fit the plan clearly more closely than it (:func:`_step_rival_warnings`).

    Parameters
    ----------
    alignment : AlignmentResult
        The automatic registration, with its ``alternatives``.
    points : (n, 3) float64
        As-built cloud in its own frame.
    cameras : sequence of Camera
        The cameras that took it, in its frame.
    metric : bool
        Whether the cloud is in metres.
    elements : sequence of PlannedElement
        The plan's elements with a plan step, in the BIM frame.
    vertices : (v, 3) float64, faces : (m, 3) int64
        The plan's surface in the BIM frame.
    parameters : DetectionParameters, optional
    """
    if not elements:
        return replace(require_quality(alignment), alternatives=())
    candidates = [alignment] if meets_quality(alignment) else []
    # A prefix's registration often lands where the whole plan's did: such repeats are not choices.
    poses = distinct_poses([alignment.bim_from_cloud, *alignment.alternatives], points,
                           feature_voxel_size(vertices, faces))
    for bim_from_cloud in poses[1:]:
        checked = verify_alignment(points, vertices, faces, bim_from_cloud, "automatic", alignment.max_distance)
        if meets_quality(checked):
            candidates.append(checked)
    if not candidates:
        require_quality(alignment)
    # A pose standing the site's ground on its edge is no answer, however well the built part fits:
    # on one tripod set of a lone block, one pose turns the ground vertical and lays the pallet beside
    # the block onto the plan, and its board follows the plan order better than the true pose's.
    plane = ground_plane(points)
    tilts = [0.0 if plane is None else ground_tilt_deg(candidate.bim_from_cloud, plane) for candidate in candidates]
    geometric_tilt = tilts[0] if candidates[0] is alignment and tilts[0] > MAX_GROUND_TILT_DEG else None
    if min(tilts) <= MAX_GROUND_TILT_DEG:
        candidates = [candidate for candidate, tilt in zip(candidates, tilts) if tilt <= MAX_GROUND_TILT_DEG]

    def board(bim_from_cloud: Similarity) -> ProgressBoard:
        return pose_board(elements, points, cameras, bim_from_cloud, parameters)

    boards = []
    for number, candidate in enumerate(candidates):
        report(progress, 0.8 * number / len(candidates),
               f"alignment: plan order of pose {number + 1} of {len(candidates)}")
        boards.append(board(candidate.bim_from_cloud))
    evidences = [pose_evidence(candidate_board, elements, points, cameras, candidate.bim_from_cloud)
                 for candidate, candidate_board in zip(candidates, boards)]
    explained = [evidence.explains_cloud for evidence in evidences]
    geometric_unexplained = False
    if any(explained) and not all(explained):
        geometric_unexplained = candidates[0] is alignment and not explained[0]
        candidates, boards, evidences = _kept(explained, candidates, boards, evidences)
    fits = [candidate_board.plan_order_fit() for candidate_board in boards]
    occupied = [candidate_board.n_occupied_voxels for candidate_board in boards]
    kept = [not weighed for weighed in outweighed(fits, evidences, occupied, candidates)]
    geometric_outweighed = candidates[0] is alignment and not kept[0]
    candidates, boards, evidences, fits, occupied = _kept(kept, candidates, boards, evidences, fits, occupied)
    best = int(np.argmax(fits))
    if candidates[best] is not alignment and plane is not None:
        report(progress, 0.8, "alignment: restarting the chosen pose from shifted starts")
        restarted = _restarted(points, cameras, metric, vertices, faces, candidates[best], plane)
        if restarted is not None:
            restarted_board = board(restarted.bim_from_cloud)
            restarted_fit = restarted_board.plan_order_fit()
            # A restart slides as freely as the registration did: it must hold against the other poses as
            # the pose it refines did.
            restarted_evidence = pose_evidence(restarted_board, elements, points, cameras, restarted.bim_from_cloud)
            holds = ((restarted_evidence.explains_cloud or not any(explained))
                     and not outweighed([*fits, restarted_fit], [*evidences, restarted_evidence],
                                        [*occupied, restarted_board.n_occupied_voxels], [*candidates, restarted])[-1])
            if holds and (restarted_fit > fits[best] or fits_more_precisely(restarted, candidates[best])):
                candidates[best], boards[best], evidences[best] = restarted, restarted_board, restarted_evidence
                fits[best] = restarted_fit
    report(progress, 1.0, "alignment: plan order compared")
    precise = _most_precise_rival(candidates, boards, best)
    notes = _step_rival_warnings(candidates, boards, evidences, best if precise is None else precise)
    if precise is not None:
        notes = (f"chose the pose that fits the plan clearly more closely ("
                 f"{_closeness_note(candidates[precise], candidates[best])}), reading step "
                 f"{boards[precise].current_step}, over one whose detections follow the plan order better (fit "
                 f"{fits[best]:.2f} against {fits[precise]:.2f}), reading step {boards[best].current_step}", *notes)
        best = precise
    elif candidates[best] is not alignment:
        notes = (_plan_order_note(alignment, candidates[0] is alignment, fits, best, geometric_tilt,
                                  geometric_unexplained, geometric_outweighed), *notes)
    return replace(candidates[best], warnings=(*alignment.warnings, *notes), alternatives=(),
                   plan_order_fit=fits[best])


def pose_evidence(board: ProgressBoard, elements: Sequence[PlannedElement], points: np.ndarray,
                  cameras: Sequence[Camera], bim_from_cloud: Similarity) -> Evidence:
    """The evidence of the ``(n, 3)`` cloud (in its own frame) and its cameras moved onto the plan by
    ``bim_from_cloud`` for the state ``board`` reads there
    (:func:`~workface.core.detection.evidence.assess_evidence`).

    A board's plan-order fit credits every visible element read absent, so a pose that shrinks the cloud,
    turns the cameras away from what is built or slides it out of the box can follow the plan order as
    well as the truth, or better. On 8 SfM photos around cmu_corner built through step 3, a pose at a
    quarter of the true scale read nothing built at a fit of 1.99, against 1.91 for the true pose, while
    three quarters of the points it put within the cameras' reach stood in the model's box on nothing
    placed. On 8 around it built through step 8, a pose slid by a block along the wall read step 3 at a
    fit of 2.40, against 1.44 for the true pose (whose built blocks read P of 0.26 to 0.58 only): the
    points it left in the box lay on the two blocks it placed, and 1.48 times as many stood beside the box.
    """
    return assess_evidence(board, elements, bim_from_cloud.apply(points),
                           [camera.in_frame(bim_from_cloud) for camera in cameras])


def outweighed(fits: Sequence[float], evidences: Sequence[Evidence], occupied_voxels: Sequence[int],
               alignments: Sequence[AlignmentResult]) -> list[bool]:
    """For each pose, of plan-order fit ``fits[i]``, evidence ``evidences[i]``, ``occupied_voxels[i]`` voxels
    of the plan's elements filled (:attr:`~workface.core.detection.pipeline.ProgressBoard.n_occupied_voxels`)
    and verified registration ``alignments[i]``, whether another one outweighs it by laying far more of the
    cloud onto the plan, among those it does not fit clearly more closely (:func:`fits_more_precisely`):

    - its state lays more than :data:`NEAR_POINTS_RATIO` times as many of the cloud's points onto what it
      places (:attr:`~workface.core.detection.evidence.Evidence.n_near_points`), and at least the evidence's
      ``min_points``, and its board falls short of this one's fit by at most :data:`RIVAL_FIT_SHORTFALL`;
    - or it fills more than :data:`OCCUPIED_VOXELS_RATIO` times as many voxels, and at least
      :data:`MIN_OUTWEIGHING_VOXELS`, and its board falls short by at most :data:`OUTWEIGHING_FIT_SHORTFALL`.

    The points depend on what each state places, so they weigh only between near fits; the voxels do not,
    and weigh over a wider margin. Neither outweighs a board that follows the plan order clearly better:
    the site's clutter, laid onto the plan, can fill more than the built part does, but its board reads holes.
    Nor does either outweigh a pose that fits the plan clearly more closely: on 12 tripod photos of cmu_corner's
    lone block of step 1 at evening light, a pose laying the loaded pallet onto six unbuilt blocks (P 0.55 to
    1.0) outweighed the geometric best and read step 10 with an RMSE of 15.1 mm; the poses read
    right on the morning and noon sets of the same grid fit at 8.8 and 7.1 mm.
    """
    return [any(not fits_more_precisely(alignment, other_alignment)
                and ((lays_more_points(other, evidence) and other_fit >= fit - RIVAL_FIT_SHORTFALL * abs(fit))
                     or (fills_more_voxels(other_voxels, voxels)
                         and other_fit >= fit - OUTWEIGHING_FIT_SHORTFALL * abs(fit)))
                for other_fit, other, other_voxels, other_alignment in zip(fits, evidences, occupied_voxels,
                                                                            alignments))
            for fit, evidence, voxels, alignment in zip(fits, evidences, occupied_voxels, alignments)]


def lays_more_points(other: Evidence, evidence: Evidence) -> bool:
    """Whether the state of ``other`` lays more than :data:`NEAR_POINTS_RATIO` times as many of the cloud's
    points onto what it places as that of ``evidence``, and at least the evidence's ``min_points``."""
    return (other.n_near_points > NEAR_POINTS_RATIO * evidence.n_near_points
            and other.n_near_points >= other.thresholds.min_points)


def fills_more_voxels(other_voxels: int, voxels: int) -> bool:
    """Whether ``other_voxels`` occupied voxels of the plan's elements are more than :data:`OCCUPIED_VOXELS_RATIO`
    times ``voxels``, and at least :data:`MIN_OUTWEIGHING_VOXELS`."""
    return other_voxels > OCCUPIED_VOXELS_RATIO * voxels and other_voxels >= MIN_OUTWEIGHING_VOXELS


def _kept(keep: Sequence[bool], *columns: Sequence) -> tuple[list, ...]:
    """Each of ``columns`` (one entry per pose) with only the poses ``keep`` marks."""
    return tuple([entry for entry, kept in zip(column, keep) if kept] for column in columns)


def _plan_order_note(alignment: AlignmentResult, geometric_best_passed: bool, fits: Sequence[float], best: int,
                     geometric_tilt: float | None, geometric_unexplained: bool = False,
                     geometric_outweighed: bool = False) -> str:
    """Why the pose whose board follows the plan order best (``best``) was taken over the geometric best
    ``alignment``: it passed the quality gate (``geometric_best_passed``) with the plan-order fit ``fits[0]``,
    its board did not account for the cloud (``geometric_unexplained``), another pose outweighed it
    (``geometric_outweighed``, :func:`outweighed`), it stood the ground ``geometric_tilt`` degrees off level,
    or it failed the gate."""
    if geometric_unexplained:
        return (f"chose an alternative pose: the state detected under the best geometric fit to the whole plan does "
                f"not account for the cloud standing in the model's box; this one's detections follow the plan "
                f"order best (fit {fits[best]:.2f})")
    if geometric_outweighed:
        return (f"chose an alternative pose: another pose whose detections follow the plan order nearly as well "
                f"lays far more of the cloud onto the plan than the best geometric fit to the whole plan (more than "
                f"{NEAR_POINTS_RATIO:g} times the points on what its state places, or {OCCUPIED_VOXELS_RATIO:g} times "
                f"the plan's element voxels filled); this one's follow it best (fit {fits[best]:.2f})")
    if geometric_best_passed:
        return (f"chose an alternative pose: its detections follow the plan order (fit {fits[best]:.2f}, against "
                f"{fits[0]:.2f} for the best geometric fit)")
    if geometric_tilt is not None:
        return (f"chose an alternative pose: the best geometric fit to the whole plan stood the site's ground "
                f"{geometric_tilt:.0f} degrees off horizontal; this one's detections follow the plan order best "
                f"(fit {fits[best]:.2f})")
    return (f"chose an alternative pose: the best geometric fit to the whole plan failed the quality gate "
            f"(fitness {alignment.fitness:.2f}, RMSE {alignment.rmse * 1000:.1f} mm); this one's detections "
            f"follow the plan order best (fit {fits[best]:.2f})")


def _step_rival_warnings(candidates: Sequence[AlignmentResult], boards: Sequence[ProgressBoard],
                         evidences: Sequence[Evidence], best: int) -> tuple[str, ...]:
    """Warnings about the poses whose boards read another current step than the chosen one's (``best``);
    WorkfaceError when the evidence cannot tell the step.

    Such a pose is a rival when its board follows the plan order as well (:data:`RIVAL_FIT_SHORTFALL`), it
    fits the plan clearly more closely than the chosen pose (:func:`fits_more_precisely`), or it lays far more
    of the cloud onto the plan by both counts of :func:`outweighed` and its fit is within
    :data:`BOTH_COUNTS_FIT_SHORTFALL`. A rival the chosen
    pose does not fit the plan clearly more closely than refuses the alignment, unless its board leaves seen
    elements of its completed steps undetected where the chosen one's has seen elements there and leaves none
    (:attr:`~workface.core.detection.evidence.Evidence.leaves_built_undetected`, ``evidences`` per pose): a
    board with a seen hole below its current step contradicts the plan order it was read by. On 4 SfM photos
    of cmu_corner's lone block of step 1 at morning light, a pose slid one block along reads step 3 with
    block 1 seen empty, at a fit of 2.29 against 2.40 and an RMSE of 6.6 mm against 6.4. The other rivals
    make one warning, which names the one whose board follows the plan order best and counts the rest: a
    nearly complete corner from 8 photos had 16 of them; those with seen holes make another.
    With few photos the fits are close, and built blocks hidden behind later ones read absent under the true
    pose: on group4 SfM sets of cmu_corner, built through step 6 a pose turned half way round reads step 4 at a
    fit of 2.25 against the true pose's 2.06, told apart only by its RMSE (8.4 mm, against 4.0).
    """
    chosen, chosen_board, chosen_evidence = candidates[best], boards[best], evidences[best]
    chosen_fit = chosen_board.plan_order_fit()
    least_fit = chosen_fit - RIVAL_FIT_SHORTFALL * abs(chosen_fit)
    # A board with nothing complete has no completed steps to hold against the plan order.
    chosen_holds = chosen_evidence.n_built_seen > 0 and not chosen_evidence.leaves_built_undetected
    rivals, holed = [], []
    for candidate, candidate_board, evidence in zip(candidates, boards, evidences):
        fit = candidate_board.plan_order_fit()
        closer = fits_more_precisely(candidate, chosen)
        heavier = (lays_more_points(evidence, chosen_evidence)
                   and fills_more_voxels(candidate_board.n_occupied_voxels, chosen_board.n_occupied_voxels)
                   and fit >= chosen_fit - BOTH_COUNTS_FIT_SHORTFALL * abs(chosen_fit))
        if candidate_board.current_step == chosen_board.current_step or (fit < least_fit and not closer
                                                                         and not heavier):
            continue
        angle = (candidate.bim_from_cloud @ chosen.bim_from_cloud.inverse()).rotation_angle_deg()
        rival = (f"a pose {angle:.0f} degrees from the chosen one reads step {candidate_board.current_step} "
                 f"(plan-order fit {fit:.2f}, RMSE {candidate.rmse * 1000:.1f} mm) where the chosen one reads step "
                 f"{chosen_board.current_step} (fit {chosen_fit:.2f}, RMSE {chosen.rmse * 1000:.1f} mm)")
        if chosen_holds and evidence.leaves_built_undetected:
            holed.append((fit, f"{rival}, but its detections leave {evidence.n_built_seen - evidence.n_built_detected} "
                               f"of the {evidence.n_built_seen} seen elements of its completed steps undetected",
                          candidate_board.current_step))
            continue
        if not fits_more_precisely(chosen, candidate):
            why = ("it fits the plan clearly more closely" if closer
                   else "neither fits the plan clearly more closely")
            if heavier and fit < least_fit:
                why += (f"; it lays {evidence.n_near_points:,} of the cloud's points onto what its state places and "
                        f"fills {candidate_board.n_occupied_voxels:,} of the plan's voxels, against "
                        f"{chosen_evidence.n_near_points:,} and {chosen_board.n_occupied_voxels:,}")
            raise WorkfaceError(f"the automatic alignment cannot tell the current step: {rival}, and {why}; give "
                                f"--transform, or add photos from other sides")
        rivals.append((fit, rival, candidate_board.current_step))
    return (*_rivals_note("the step rests on the fit to the plan", rivals,
                          "each fitting the plan clearly less closely than the chosen one"),
            *_rivals_note("the step rests on the plan order", holed,
                          "each leaving seen elements of its completed steps undetected"))


def _rivals_note(opening: str, rivals: Sequence[tuple[float, str, int]], rest: str) -> tuple[str, ...]:
    """One warning about ``rivals`` (plan-order fit, description, step read): it names the one of best fit,
    and counts the others, which are ``rest``, with the steps they read; none when there are no rivals."""
    if not rivals:
        return ()
    rivals = sorted(rivals, key=lambda entry: -entry[0])
    note = f"{opening}: {rivals[0][1]}"
    if len(rivals) > 1:
        steps = sorted({step for _, _, step in rivals[1:]})
        note += (f"; {len(rivals) - 1} more pose{'s' if len(rivals) > 2 else ''}, {rest}, "
                 f"read step{'s' if len(steps) > 1 else ''} {', '.join(str(step) for step in steps)}")
    return (note,)


def _most_precise_rival(candidates: Sequence[AlignmentResult], boards: Sequence[ProgressBoard],
                        best: int) -> int | None:
    """The index of the pose to take instead of the one whose board follows the plan order best (``best``):
    of the poses whose boards read another step and that fit the plan clearly more closely
    (:func:`fits_more_precisely`), the one of least RMSE; None when there is none.

    The plan-order fit favours a pose a few centimetres off or turned: under the true pose, built blocks
    hidden behind later ones read absent, which the fit counts against it, while a close fit to the
    plan's faces is only reached in place. On group4 SfM sets of cmu_corner, in every case where the two
    disagreed (built through step 6 twice and through step 8), the pose fitting the plan more closely
    (RMSE 4.1 to 5.6 mm against 8.3 to 9.7 mm) read the true step.
    """
    chosen, chosen_step = candidates[best], boards[best].current_step
    closer = [number for number, (candidate, board) in enumerate(zip(candidates, boards))
              if board.current_step != chosen_step and fits_more_precisely(candidate, chosen)]
    return min(closer, key=lambda number: candidates[number].rmse) if closer else None


def fits_more_precisely(first: AlignmentResult, second: AlignmentResult) -> bool:
    """Whether ``first`` fits the plan clearly more closely than ``second``: an RMSE at most
    :data:`REFINED_RMSE_RATIO` of its, on the plan and in the cloud's own units alike, measured over as many
    points when one pose judges more than :data:`JUDGED_POINTS_RATIO` times as many as the other
    (:func:`compared_rmses`), at a fitness at most :data:`FITNESS_TOLERANCE` lower over all the points each judges.

    The scale of an SfM cloud's pose is free, and each unit favours one way of using it: a pose that shrinks
    the cloud shrinks its residuals on the plan, and one that magnifies it shrinks them in the cloud's units
    (its inliers are those within ``max_distance`` on the plan). On 8 SfM photos around cmu_corner built
    through step 1 at morning light, a pose 10.2 m off at twice the true scale fits at 10.0 mm on the plan
    against the true pose's 6.8 mm, but at 5.2 mm against 7.3 in the cloud's units.

    A pose that lays a small part of the cloud onto one block fits those few points closely: on 8 SfM photos
    around cmu_corner built through step 10 at noon, a pose 3.9 m off at 0.19 of the true scale puts 4,158 points
    over the plan at an RMSE of 5.7 mm, against 7.4 mm for the true pose, which puts 24,738 there, the closest
    4,158 of them at 0.6 mm. The fitness stays each pose's own: the closest points of the larger are all inliers.
    On 12 tripod photos of the lone block of step 1 at evening light, a pose laying the loaded pallet onto unbuilt
    blocks puts 74,672 points over the plan at a fitness of 0.982 (RMSE 15.7 mm, its closest 27,467 at 3.8 mm),
    against 27,467 at 0.999 and 6.2 mm for a pose reading the true step, and is no closer fit.
    """
    first_rmse, second_rmse, _ = compared_rmses(first, second)
    return (first.fitness >= second.fitness - FITNESS_TOLERANCE
            and first_rmse <= REFINED_RMSE_RATIO * second_rmse
            and first_rmse / first.bim_from_cloud.scale
            <= REFINED_RMSE_RATIO * second_rmse / second.bim_from_cloud.scale)


def compared_rmses(first: AlignmentResult, second: AlignmentResult) -> tuple[float, float, int | None]:
    """The RMSEs of ``first`` and of ``second`` as :func:`fits_more_precisely` compares them, and the number of
    closest points each was measured over (None: all it judges)."""
    count = None
    if first.n_judged is not None and second.n_judged is not None:
        fewer, more = sorted((first.n_judged, second.n_judged))
        if more > JUDGED_POINTS_RATIO * fewer:
            count = fewer
    return first.rmse_of_closest(count), second.rmse_of_closest(count), count


def _closeness_note(first: AlignmentResult, second: AlignmentResult) -> str:
    """How much more closely ``first`` fits the plan than ``second``, in the figures compared."""
    first_rmse, second_rmse, count = compared_rmses(first, second)
    over = "" if count is None else f", each over its {count:,} points closest to the plan"
    return f"RMSE {first_rmse * 1000:.1f} mm against {second_rmse * 1000:.1f} mm{over}"


def _restarted(points: np.ndarray, cameras: Sequence[Camera], metric: bool, vertices: np.ndarray,
               faces: np.ndarray, chosen: AlignmentResult, plane: tuple[np.ndarray, float]) -> AlignmentResult | None:
    """``chosen`` refined again from shifted starts on the whole plan, verified; None if that left it
    where it was or the refined pose fails the quality gate.

    The whole plan's registration restarts its best poses
    (:func:`~workface.core.registration.automatic.restarted_refinement`), but a built prefix's are not restarted,
    and a prefix fits a cloud shifted along a wall nearly as well: on a ZED 2i tripod set of cmu_corner
    built through step 10, with only the whole plan's best pose restarted, the pose chosen stands
    19.6 cm along a wall and step 9 is read for 11, while a restart from it reaches the truth
    (0.7 cm), whose detections follow the plan order far better (fit 5.67 against 2.52).
    ``plane`` is the cloud's ground (:func:`~workface.core.registration.levelled_search.ground_plane`).
    """
    bim_from_cloud = _refined_from_shifted_starts(points, vertices, faces, chosen.bim_from_cloud, plane,
                                                  not metric, _registration_centres(cameras, metric))
    if bim_from_cloud is chosen.bim_from_cloud:
        return None
    checked = verify_alignment(points, vertices, faces, bim_from_cloud, "automatic", chosen.max_distance)
    return checked if meets_quality(checked) else None


def with_turns_restarted(alignment: AlignmentResult, points: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                         estimate_scale: bool, camera_centres: np.ndarray | None = None) -> AlignmentResult:
    """``alignment`` with each of its symmetric poses refined again from shifted starts, as the chosen pose was.

    A recorded turn is where the cameras may truly stand, so it must be as exact as the chosen pose:
    the registration restarts only its best poses, and on one SfM cloud of the cmu_corner row the true
    pose, recorded as the half turn of the chosen one, stood 7.9 cm off unrestarted.
    """
    plane = ground_plane(points) if alignment.symmetric else None
    if plane is None:
        return alignment
    turns = tuple(_refined_from_shifted_starts(points, vertices, faces, turn, plane, estimate_scale, camera_centres)
                  for turn in alignment.symmetric)
    return replace(alignment, symmetric=turns)


def _refined_from_shifted_starts(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                                 bim_from_cloud: Similarity, plane: tuple[np.ndarray, float], estimate_scale: bool,
                                 camera_centres: np.ndarray | None) -> Similarity:
    """:func:`~workface.core.registration.automatic.restarted_refinement` of one pose, on the ground
    ``plane`` of the cloud levelled as that pose stands it."""
    ground = ground_level(bim_from_cloud, plane, vertices, faces)
    return restarted_refinement(points, vertices, faces, bim_from_cloud, ground, estimate_scale=estimate_scale,
                                voxel_size=feature_voxel_size(vertices, faces), camera_centres=camera_centres)


def _registration_centres(cameras: Sequence[Camera], metric: bool) -> np.ndarray | None:
    """The ``(k, 3) float64`` camera centres that bound a metric cloud's registration to what they see
    (``camera_centres`` of :func:`~workface.core.registration.automatic.align_automatically`); None for an SfM
    cloud of unknown scale."""
    return np.array([camera.centre_world for camera in cameras]) if metric else None


def pose_plan_order_fit(elements: Sequence[PlannedElement], points: np.ndarray, cameras: Sequence[Camera],
                        bim_from_cloud: Similarity, parameters: DetectionParameters | None = None) -> float:
    """How well a built prefix of the plan explains the progress board of the ``(n, 3)`` cloud and its
    cameras (both in the cloud's own frame) moved onto the plan by ``bim_from_cloud``
    (:meth:`~workface.core.detection.pipeline.ProgressBoard.plan_order_fit`)."""
    return pose_board(elements, points, cameras, bim_from_cloud, parameters).plan_order_fit()


def pose_board(elements: Sequence[PlannedElement], points: np.ndarray, cameras: Sequence[Camera],
               bim_from_cloud: Similarity, parameters: DetectionParameters | None = None) -> ProgressBoard:
    """The progress board of the ``(n, 3)`` cloud and its cameras (both in the cloud's own frame) moved onto
    the plan by ``bim_from_cloud``."""
    return detect_progress(elements, [c.in_frame(bim_from_cloud) for c in cameras],
                           bim_from_cloud.apply(points), parameters or DetectionParameters())


def with_symmetric_poses(alignment: AlignmentResult, points: np.ndarray, elements: Sequence[PlannedElement],
                         poses: Sequence[Similarity], voxel_size: float, cameras: Sequence[Camera] | None = None,
                         parameters: DetectionParameters | None = None) -> AlignmentResult:
    """``alignment`` with those of ``poses`` that are turns of a symmetric built part recorded, and a warning.

    A turn lays the ``(n, 3)`` cloud (in its own frame) on the same ``elements`` as the chosen pose
    (:func:`~workface.core.registration.symmetry.symmetric_poses`). With the ``cameras`` that took the cloud
    (in its frame), its board must also follow the plan order nearly as well
    (:data:`SYMMETRIC_FIT_SHORTFALL`): with most of a plan built, a pose turned onto it lies on most
    of the built elements too, but its board reads holes and unbuilt blocks, as a true symmetry's
    does not (the chosen pose's own fit is taken from ``alignment.plan_order_fit`` when the plan
    order chose it). Repeats closer than ``voxel_size`` count once.
    """
    turns = distinct_poses(list(symmetric_poses(points, elements, alignment.bim_from_cloud, poses)), points,
                           voxel_size) if elements else []
    if turns and cameras is not None:
        def fit(bim_from_cloud: Similarity) -> float:
            return pose_plan_order_fit(elements, points, cameras, bim_from_cloud, parameters)

        least_fit = (alignment.plan_order_fit if alignment.plan_order_fit is not None
                     else fit(alignment.bim_from_cloud))
        least_fit -= SYMMETRIC_FIT_SHORTFALL * abs(least_fit)
        turns = [turn for turn in turns if fit(turn) >= least_fit]
    if not turns:
        return alignment
    alignment = replace(alignment, symmetric=tuple(turns))
    angles = ", ".join(f"{angle:.0f}" for angle in alignment.symmetric_turns_deg())
    note = (f"the built part is symmetric: turned by {angles} degrees the cloud lies on the same elements, so what "
            f"is detected holds, but the cameras may stand turned with it (\"symmetric_poses\" in the alignment "
            f"report; `workface align --transform` takes the right pose where the cameras matter)")
    return replace(alignment, warnings=(*alignment.warnings, note))
