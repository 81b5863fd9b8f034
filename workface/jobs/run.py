"""Photos to progress report in one go: reconstruct, align to the plan, detect.

:func:`align_to_model` is also what ``workface align`` runs.
"""

import os
from dataclasses import dataclass, replace

import numpy as np

from workface.core.io.cloud_files import PointCloud
from workface.core.io.output_folders import check_output_folder
from workface.core.planned import merged_surface
from workface.core.progress import ProgressCallback, report, subrange
from workface.core.registration.alignment import (
    AlignmentResult,
    Similarity,
    meets_quality,
    require_quality,
    verify_alignment,
)
from workface.core.registration.automatic import (
    align_automatically,
    distinct_poses,
    feature_voxel_size,
    restarted_refinement,
)
from workface.core.registration.levelled_search import ground_level, ground_plane, ground_tilt_deg
from workface.errors import WorkfaceError

#: A pose that stands the cloud's ground (its dominant plane) further than this from level is not
#: chosen while another one keeps it nearer: sites slope, but they are not built on cliffs.
MAX_GROUND_TILT_DEG = 30.0
#: A turn of a symmetric built part explains the plan order about as well as the chosen pose: its
#: board's fit falls short of the chosen one's by at most this share of it. On tripod sets of
#: cmu_corner, half turns of the built row fitted 0.91 to 0.98 of the chosen pose; a 102-degree
#: turn of the built L through step 6 that lay on two thirds of the same elements fitted 0.37.
SYMMETRIC_FIT_SHORTFALL = 0.2


@dataclass
class RunResult:
    """What ``workface run`` produced: the reconstruction summary, the alignment and the detection."""

    reconstruction: object
    alignment: AlignmentResult
    detection: object


def plan_surface(model, element_set=None) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(v, 3)`` and faces ``(m, 3)`` of every element with geometry, in the BIM frame.

    ``element_set``: the model's ``ifc_tools.elements.ElementSet`` when it has been read already.
    """
    from workface.ifc_tools.elements import load_elements

    elements = [e for e in (element_set if element_set is not None else load_elements(model)) if e.has_geometry]
    if not elements:
        raise WorkfaceError(f"{model} has no element with geometry to align to")
    return merged_surface(elements)


def align_to_model(cloud: PointCloud, model, transform: str | os.PathLike | Similarity | None = None,
                   automatic: bool = False, estimate_scale: bool = True, max_distance: float = 0.05,
                   min_fitness: float | None = None, max_rmse: float | None = None,
                   camera_centres: np.ndarray | None = None, progress: ProgressCallback | None = None,
                   element_set=None) -> tuple[PointCloud, AlignmentResult]:
    """Bring ``cloud`` into the plan's frame and check the fit (the quality gate raises WorkfaceError).

    Parameters
    ----------
    cloud : PointCloud
    model : path-like or ifcopenshell.file
    transform : path-like or Similarity, optional
        A given similarity (CloudCompare text or JSON file); without it and without
        ``automatic`` the cloud is taken to be in the BIM frame already (verified).
    automatic : bool
        Register automatically (FPFH + RANSAC, then scaled point-to-plane ICP); alternatives that
        are turns of a symmetric built part are recorded (:func:`with_symmetric_poses`).
    estimate_scale : bool
        With ``automatic``: the cloud's scale is unknown (an SfM model without metric poses).
    camera_centres : (k, 3) float64, optional
        With ``automatic`` and a metric cloud: where its cameras stood, which bounds the
        registration to what they could see (:func:`~workface.core.registration.automatic.align_automatically`).
    element_set : ifc_tools.elements.ElementSet, optional
        The model's elements when they have been read already.
    """
    from workface.core.registration.alignment import MAX_RMSE, MIN_FITNESS, read_transform
    from workface.ifc_tools.elements import load_elements

    if transform is not None and automatic:
        raise WorkfaceError("give either a transform or automatic alignment, not both")
    report(progress, 0.0, "alignment: reading the plan")
    element_set = element_set if element_set is not None else load_elements(model)
    vertices, faces = plan_surface(model, element_set)
    if automatic:
        result = align_automatically(cloud.points, vertices, faces, estimate_scale=estimate_scale,
                                     max_distance=max_distance, camera_centres=camera_centres, progress=progress)
        result = with_symmetric_poses(result, cloud.points, _planned_elements_quietly(element_set),
                                      result.alternatives, feature_voxel_size(vertices, faces))
    else:
        given = transform if isinstance(transform, Similarity) or transform is None else read_transform(transform)
        result = verify_alignment(cloud.points, vertices, faces, given, "given" if given else "identity", max_distance)
    require_quality(result, MIN_FITNESS if min_fitness is None else min_fitness,
                    MAX_RMSE if max_rmse is None else max_rmse)
    report(progress, 1.0, f"alignment: fitness {result.fitness:.2f}, RMSE {result.rmse * 1000:.1f} mm")
    return cloud.transformed(result.transform.matrix), result


def register_to_plan(reconstruction, model, parameters=None, progress: ProgressCallback | None = None):
    """A ``ReconstructionResult`` moved into the plan's frame, and the ``AlignmentResult`` that moved it.

    In the plan's frame already (known cameras), the alignment is the verified identity; otherwise it
    is automatic (rigid when the cloud is metric), and the cameras follow the cloud. When the model
    carries plan steps, the cloud is also registered to the plan as built through each step
    (:func:`~workface.core.registration.prefixes.register_to_prefixes`), and of all the poses found the
    one :func:`choose_by_plan_order` picks is taken; those of the others that are turns of a
    symmetric built part are recorded with it (:func:`with_symmetric_poses`). The quality gate,
    applied to the pose taken, raises WorkfaceError.

    Parameters
    ----------
    parameters : DetectionParameters, optional
        For the detections that compare alternative poses.
    """
    from workface.core.registration.prefixes import register_to_prefixes
    from workface.ifc_tools.elements import load_elements
    from workface.jobs.reconstruct import apply_similarity

    element_set = load_elements(model)
    if reconstruction.frame == "bim":
        _, alignment = align_to_model(reconstruction.cloud, model, progress=progress, element_set=element_set)
        return apply_similarity(reconstruction, alignment.transform), alignment
    centres = _registration_centres(reconstruction)
    vertices, faces = plan_surface(model, element_set)
    voxel_size = feature_voxel_size(vertices, faces)
    # Not gated yet: where little is built, the whole plan is the wrong target, and a built
    # prefix's pose may pass the gate where this one fails it.
    alignment = align_automatically(reconstruction.cloud.points, vertices, faces,
                                    estimate_scale=not reconstruction.metric, camera_centres=centres,
                                    progress=subrange(progress, 0.0, 0.2))
    elements = _planned_elements_quietly(element_set)
    if elements:
        prefix_poses = register_to_prefixes(
            reconstruction.cloud.points, elements, voxel_size,
            estimate_scale=not reconstruction.metric, camera_centres=centres,
            max_distance=alignment.max_distance, progress=subrange(progress, 0.2, 0.8))
        alignment = replace(alignment, alternatives=alignment.alternatives + prefix_poses)
    poses = (alignment.transform, *alignment.alternatives)
    alignment = (choose_by_plan_order(reconstruction, model, alignment, parameters, subrange(progress, 0.8, 1.0),
                                      element_set=element_set)
                 if alignment.alternatives else require_quality(alignment))
    alignment = with_symmetric_poses(alignment, reconstruction.cloud.points, elements, poses, voxel_size,
                                     reconstruction.cameras, parameters)
    report(progress, 1.0, f"alignment: fitness {alignment.fitness:.2f}, RMSE {alignment.rmse * 1000:.1f} mm")
    return apply_similarity(reconstruction, alignment.transform), alignment


def choose_by_plan_order(reconstruction, model, alignment: AlignmentResult, parameters=None,
                         progress: ProgressCallback | None = None, element_set=None) -> AlignmentResult:
    """Of the automatic alignment's pose and its alternatives, the one whose detections best follow the plan.

    Poses that repeat an earlier one are dropped; each other one that passes the quality gate
    (the geometric best included: registered to the whole plan, a few placed blocks can fail it
    where their own built prefix fits them well) moves the cloud and the cameras onto the plan, the
    progress board is computed, and the pose whose board a built prefix of the plan explains best
    (:meth:`~workface.core.detection.pipeline.ProgressBoard.plan_order_fit`) wins; ties go to the earlier
    pose (the geometric ranking first, then the prefixes' poses). A partly built plan often fits
    turned or shifted as well as in place (a row of equal blocks, an L seen from inside, a pallet
    of blocks laid onto unbuilt courses), but only in place are its detections the first steps of
    the plan, clearly present, and the rest clearly absent. Poses that stand the cloud's ground
    more than :data:`MAX_GROUND_TILT_DEG` off level are left out while another one remains. A winner
    other than the geometric best (whose registration restarted it already) is refined again from
    shifted starts (:func:`_restarted`), and the refined pose taken if its board follows the plan
    order better. A model without plan steps keeps the geometric choice. ``element_set``: the model's
    ``ifc_tools.elements.ElementSet`` when it has been read already. When no pose passes the gate,
    it raises WorkfaceError about the geometric best.
    """
    from workface.ifc_tools.elements import load_elements

    element_set = element_set if element_set is not None else load_elements(model)
    elements = _planned_elements_quietly(element_set)
    if not elements:
        return replace(require_quality(alignment), alternatives=())
    vertices, faces = plan_surface(model, element_set)
    candidates = [alignment] if meets_quality(alignment) else []
    # A prefix's registration often lands where the whole plan's did: such repeats are not choices.
    poses = distinct_poses([alignment.transform, *alignment.alternatives], reconstruction.cloud.points,
                           feature_voxel_size(vertices, faces))
    for transform in poses[1:]:
        checked = verify_alignment(reconstruction.cloud.points, vertices, faces, transform, "automatic",
                                   alignment.max_distance)
        if meets_quality(checked):
            candidates.append(checked)
    if not candidates:
        require_quality(alignment)
    # A pose standing the site's ground on its edge is no answer, however well the built part fits:
    # on one tripod set of a lone block, one turned the ground vertical and laid the pallet beside
    # the block onto the plan, and its board followed the plan order better than the true pose's.
    plane = ground_plane(reconstruction.cloud.points)
    tilts = [0.0 if plane is None else ground_tilt_deg(candidate.transform, plane) for candidate in candidates]
    geometric_tilt = tilts[0] if candidates[0] is alignment and tilts[0] > MAX_GROUND_TILT_DEG else None
    if min(tilts) <= MAX_GROUND_TILT_DEG:
        candidates = [candidate for candidate, tilt in zip(candidates, tilts) if tilt <= MAX_GROUND_TILT_DEG]

    def order_fit(transform: Similarity) -> float:
        return pose_plan_order_fit(elements, reconstruction.cloud.points, reconstruction.cameras, transform, parameters)

    fits = []
    for number, candidate in enumerate(candidates):
        report(progress, 0.8 * number / len(candidates),
               f"alignment: plan order of pose {number + 1} of {len(candidates)}")
        fits.append(order_fit(candidate.transform))
    best = int(np.argmax(fits))
    if candidates[best] is not alignment and plane is not None:
        report(progress, 0.8, "alignment: restarting the chosen pose from shifted starts")
        restarted = _restarted(reconstruction, vertices, faces, candidates[best], plane)
        if restarted is not None:
            restarted_fit = order_fit(restarted.transform)
            if restarted_fit > fits[best]:
                candidates[best], fits[best] = restarted, restarted_fit
    report(progress, 1.0, "alignment: plan order compared")
    if candidates[best] is alignment:
        return replace(alignment, alternatives=(), plan_order_fit=fits[best])
    if candidates[0] is alignment:
        note = (f"chose an alternative pose: its detections follow the plan order (fit {fits[best]:.2f}, against "
                f"{fits[0]:.2f} for the best geometric fit)")
    elif geometric_tilt is not None:
        note = (f"chose an alternative pose: the best geometric fit to the whole plan stood the site's ground "
                f"{geometric_tilt:.0f} degrees off horizontal; this one's detections follow the plan order best "
                f"(fit {fits[best]:.2f})")
    else:
        note = (f"chose an alternative pose: the best geometric fit to the whole plan failed the quality gate "
                f"(fitness {alignment.fitness:.2f}, RMSE {alignment.rmse * 1000:.1f} mm); this one's detections "
                f"follow the plan order best (fit {fits[best]:.2f})")
    return replace(candidates[best], warnings=(*alignment.warnings, note), alternatives=(), plan_order_fit=fits[best])


def _restarted(reconstruction, vertices: np.ndarray, faces: np.ndarray, chosen: AlignmentResult,
               plane: tuple[np.ndarray, float]) -> AlignmentResult | None:
    """``chosen`` refined again from shifted starts on the whole plan, verified; None if that left it
    where it was or the refined pose fails the quality gate.

    The whole plan's registration restarts its best poses
    (:func:`~workface.core.registration.automatic.restarted_refinement`), but a built prefix's are not restarted,
    and a prefix fits a cloud shifted along a wall nearly as well: on a ZED 2i tripod set of cmu_corner
    built through step 10 (before the whole plan's second-best pose was restarted too), the pose chosen
    stood 19.6 cm along a wall and step 9 was read for 11, while a restart from it reached the
    truth (0.7 cm), whose detections followed the plan order far better (fit 5.67 against 2.52).
    """
    ground = ground_level(chosen.transform, plane, vertices, faces)
    transform = restarted_refinement(reconstruction.cloud.points, vertices, faces, chosen.transform, ground,
                                     estimate_scale=not reconstruction.metric,
                                     voxel_size=feature_voxel_size(vertices, faces),
                                     camera_centres=_registration_centres(reconstruction))
    if transform is chosen.transform:
        return None
    checked = verify_alignment(reconstruction.cloud.points, vertices, faces, transform, "automatic",
                               chosen.max_distance)
    return checked if meets_quality(checked) else None


def _registration_centres(reconstruction) -> np.ndarray | None:
    """The ``(k, 3)`` camera centres that bound a metric cloud's registration to what they see
    (``camera_centres`` of :func:`~workface.core.registration.automatic.align_automatically`); None for an SfM
    cloud of unknown scale."""
    return np.array([camera.center_world for camera in reconstruction.cameras]) if reconstruction.metric else None


def pose_plan_order_fit(elements, points: np.ndarray, cameras, bim_from_cloud: Similarity, parameters=None) -> float:
    """How well a built prefix of the plan explains the progress board of the ``(n, 3)`` cloud and its
    cameras (both in the cloud's own frame) moved onto the plan by ``bim_from_cloud``
    (:meth:`~workface.core.detection.pipeline.ProgressBoard.plan_order_fit`)."""
    from workface.core.detection.pipeline import DetectionParameters, detect_progress

    board = detect_progress(elements, [bim_from_cloud.apply_to_camera(c) for c in cameras],
                            bim_from_cloud.apply(points), parameters or DetectionParameters())
    return board.plan_order_fit()


def with_symmetric_poses(alignment: AlignmentResult, points: np.ndarray, elements, poses, voxel_size: float,
                         cameras=None, parameters=None) -> AlignmentResult:
    """``alignment`` with those of ``poses`` that are turns of a symmetric built part recorded, and a warning.

    A turn lays the ``(n, 3)`` cloud (in its own frame) on the same ``elements`` as the chosen pose
    (:func:`~workface.core.registration.symmetry.symmetric_poses`). With the ``cameras`` that took the cloud
    (in its frame), its board must also follow the plan order nearly as well
    (:data:`SYMMETRIC_FIT_SHORTFALL`): with most of a plan built, a pose turned onto it lies on most
    of the built elements too, but its board reads holes and unbuilt blocks, as a true symmetry's
    does not (the chosen pose's own fit is taken from ``alignment.plan_order_fit`` when the plan
    order chose it). Repeats closer than ``voxel_size`` count once.
    """
    from workface.core.registration.symmetry import symmetric_poses

    turns = distinct_poses(list(symmetric_poses(points, elements, alignment.transform, poses)), points,
                           voxel_size) if elements else []
    if turns and cameras is not None:
        def fit(transform: Similarity) -> float:
            return pose_plan_order_fit(elements, points, cameras, transform, parameters)

        least_fit = alignment.plan_order_fit if alignment.plan_order_fit is not None else fit(alignment.transform)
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


def _planned_elements_quietly(element_set):
    """The model's planned elements; untagged ones are reported once, by the detection that follows."""
    import warnings

    from workface.jobs.detect import planned_elements

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return planned_elements(element_set)


def run_pipeline(model_path: str | os.PathLike, photo_dir: str | os.PathLike, out_dir: str | os.PathLike,
                 cameras: str | os.PathLike | None = None, dense: str = "sgbm", quality: str = "low",
                 parameters=None, progress: ProgressCallback | None = None,
                 rig_config: str | os.PathLike | None = None) -> RunResult:
    """Reconstruct the photos, align the cloud to the model, detect progress, write everything to ``out_dir``.

    ``out_dir`` receives ``asbuilt.ply`` (+ sparse model and cameras next to it), ``alignment.json``
    and the detection report. With known cameras the alignment is the verified identity; without,
    it is automatic, and the cameras follow the cloud into the BIM frame. ``rig_config``: see
    :func:`workface.jobs.reconstruct.run_reconstruction`.
    """
    import json

    from workface.core.detection.pipeline import DetectionParameters
    from workface.core.io.atomic_files import staged_path
    from workface.ifc_tools.model_io import open_ifc
    from workface.jobs.detect import run_detection
    from workface.jobs.reconstruct import run_reconstruction, write_reconstruction

    out_dir = check_output_folder(out_dir)
    model = open_ifc(model_path)
    reconstruction = run_reconstruction(photo_dir, cameras, dense, quality, subrange(progress, 0.0, 0.6),
                                        region=model_box(model), rig_config=rig_config)
    reconstruction, alignment = register_to_plan(reconstruction, model, parameters, subrange(progress, 0.6, 0.7))
    paths = write_reconstruction(reconstruction, out_dir / "asbuilt.ply")
    with staged_path(out_dir / "alignment.json") as temporary:
        temporary.write_text(json.dumps(alignment.to_dict(), indent=1))
    detection = run_detection(model_path, reconstruction.cloud, reconstruction.cameras, out_dir,
                              parameters or DetectionParameters(), progress=subrange(progress, 0.7, 1.0))
    report(progress, 1.0, f"written to {paths['cloud'].parent}")
    return RunResult(reconstruction, alignment, detection)


def model_box(model) -> np.ndarray:
    """``(2, 3) float64`` BIM-frame box (min, max) of the model's elements with geometry."""
    vertices, _ = plan_surface(model)
    return np.stack([vertices.min(axis=0), vertices.max(axis=0)])

