"""Photos to progress report in one go: reconstruct, align to the plan, detect.

The IFC side of the registration lives here: the model is read, and its surface and planned
elements are handed to :mod:`workface.core.registration`. :func:`align_to_model` and
:func:`write_aligned` are also what ``workface align`` runs.
"""

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workface.core.io.atomic_files import staged_path
from workface.core.io.cloud_files import PointCloud, write_cloud
from workface.core.io.output_folders import check_output_folder
from workface.core.planned import merged_surface
from workface.core.progress import ProgressCallback, report, subrange
from workface.core.registration.alignment import AlignmentResult, require_quality, verify_alignment
from workface.core.registration.automatic import align_automatically, feature_voxel_size
from workface.core.registration.plan_order import (
    register_by_plan_order,
    with_symmetric_poses,
    with_turns_restarted,
)
from workface.core.stage_timer import StageTimer
from workface.core.transforms import Similarity
from workface.errors import WorkfaceError, listing

#: The as-built cloud in ``workface run``'s folder (its sparse model, cameras and summary beside it).
ASBUILT_NAME = "asbuilt.ply"


@dataclass
class RunResult:
    """What ``workface run`` produced: the reconstruction, the alignment, the detection, and report.json's
    ``registration`` (:func:`registration_summary`)."""

    reconstruction: object
    alignment: AlignmentResult
    detection: object
    registration: dict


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
        Register automatically (FPFH + RANSAC, then scaled point-to-plane ICP; poses whose covered
        elements follow the plan order rank first); alternatives that are turns of a symmetric built part are recorded
        (:func:`~workface.core.registration.plan_order.with_symmetric_poses`).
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
        # Without cameras no board can be read, so the plan order is judged by the elements a pose covers.
        elements = _planned_elements_quietly(element_set)
        result = align_automatically(cloud.points, vertices, faces, estimate_scale=estimate_scale,
                                     max_distance=max_distance, camera_centres=camera_centres, elements=elements,
                                     progress=progress)
        result = with_symmetric_poses(result, cloud.points, elements, result.alternatives,
                                      feature_voxel_size(vertices, faces))
        result = with_turns_restarted(result, cloud.points, vertices, faces, estimate_scale, camera_centres)
    else:
        given = transform if isinstance(transform, Similarity) or transform is None else read_transform(transform)
        result = verify_alignment(cloud.points, vertices, faces, given, "given" if given else "identity", max_distance)
    require_quality(result, MIN_FITNESS if min_fitness is None else min_fitness,
                    MAX_RMSE if max_rmse is None else max_rmse)
    report(progress, 1.0, f"alignment: fitness {result.fitness:.2f}, RMSE {result.rmse * 1000:.1f} mm")
    return cloud.transformed(result.bim_from_cloud.matrix), result


def write_aligned(cloud: PointCloud, alignment: AlignmentResult, output: str | os.PathLike) -> Path:
    """Write what ``workface align`` produced: the aligned cloud to ``output`` and, next to it,
    the alignment as ``OUTPUT.alignment.json``; returns the cloud's path."""
    output = Path(output)
    write_cloud(output, cloud)
    write_alignment(alignment, output.with_suffix(".alignment.json"))
    return output


def write_alignment(alignment: AlignmentResult, path: str | os.PathLike) -> None:
    """Write ``alignment`` as JSON, atomically
    (:meth:`~workface.core.registration.alignment.AlignmentResult.to_dict`)."""
    with staged_path(path) as temporary:
        temporary.write_text(json.dumps(alignment.to_dict(), indent=1))


def register_to_plan(reconstruction, model, parameters=None, progress: ProgressCallback | None = None):
    """A ``ReconstructionResult`` moved into the plan's frame, and the ``AlignmentResult`` that moved it.

    In the plan's frame already (known cameras), the alignment is the verified identity; otherwise it
    is automatic (rigid when the cloud is metric), its pose chosen by the plan order
    (:func:`~workface.core.registration.plan_order.register_by_plan_order`), and the cameras follow the
    cloud. The quality gate, applied to the pose taken, raises WorkfaceError.

    Parameters
    ----------
    parameters : DetectionParameters, optional
        For the detections that compare alternative poses.
    """
    from workface.ifc_tools.elements import load_elements
    from workface.jobs.reconstruct import apply_similarity

    element_set = load_elements(model)
    if reconstruction.frame == "bim":
        _, alignment = align_to_model(reconstruction.cloud, model, progress=progress, element_set=element_set)
        return apply_similarity(reconstruction, alignment.bim_from_cloud), alignment
    vertices, faces = plan_surface(model, element_set)
    alignment = register_by_plan_order(reconstruction.cloud.points, reconstruction.cameras, reconstruction.metric,
                                       _planned_elements_quietly(element_set), vertices, faces, parameters, progress)
    return apply_similarity(reconstruction, alignment.bim_from_cloud), alignment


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
                 rig_config: str | os.PathLike | None = None, task_graph: str = "auto",
                 schedule_name: str | None = None, capture_date=None, bcf: bool = False,
                 started: float | None = None) -> RunResult:
    """Reconstruct the photos, align the cloud to the model, detect progress, write everything to ``out_dir``.

    ``out_dir`` receives ``asbuilt.ply`` (+ sparse model and cameras next to it), ``alignment.json``
    and the detection report, whose ``registration`` says how well the photos registered and the cloud
    fitted the plan (:func:`registration_summary`); a sparse model folder there that holds the user's files is refused
    before reconstructing. With known cameras the alignment is the verified identity; without,
    it is automatic, and the cameras follow the cloud into the BIM frame. ``rig_config``: see
    :func:`workface.jobs.reconstruct.run_reconstruction`. ``task_graph``, ``schedule_name``,
    ``capture_date`` and ``bcf`` (the photos are drawn behind its snapshots): see
    :func:`workface.jobs.detect.run_detection`. The three stages are also
    callable one by one (:func:`reconstruct_stage`, :func:`align_stage`, then ``run_detection``), as
    ``workface batch`` runs them. The report's timings also hold ``reconstruct`` (with opening the model) and
    ``align``; ``started``: see ``run_detection``.
    """
    from workface.core.detection.pipeline import DetectionParameters
    from workface.ifc_tools.model_io import open_ifc
    from workface.jobs.detect import run_detection

    timer = StageTimer()
    with timer.stage("reconstruct"):
        model = open_ifc(model_path)
        reconstruction = reconstruct_stage(model, photo_dir, out_dir, cameras, dense, quality,
                                           subrange(progress, 0.0, 0.6), rig_config)
    with timer.stage("align"):
        reconstructed = reconstruction
        reconstruction, alignment = align_stage(reconstruction, model, out_dir, parameters,
                                                subrange(progress, 0.6, 0.7))
        registration = registration_summary(reconstructed, alignment, photo_dir, cameras is not None, rig_config)
    detection = run_detection(model_path, reconstruction.cloud, reconstruction.cameras, out_dir,
                              parameters or DetectionParameters(), progress=subrange(progress, 0.7, 1.0),
                              task_graph=task_graph, schedule_name=schedule_name, capture_date=capture_date,
                              bcf=bcf, photo_dir=photo_dir, started=started, earlier_timings=timer.timings,
                              registration=registration)
    report(progress, 1.0, f"written to {out_dir}")
    return RunResult(reconstruction, alignment, detection, registration)


def reconstruct_stage(model, photo_dir: str | os.PathLike, out_dir: str | os.PathLike,
                      cameras: str | os.PathLike | None = None, dense: str = "sgbm", quality: str = "low",
                      progress: ProgressCallback | None = None, rig_config: str | os.PathLike | None = None):
    """The first stage of ``workface run``: the ``ReconstructionResult`` of the photos, not yet written.

    ``model`` (path-like or ``ifcopenshell.file``) bounds the stereo search by its box; ``out_dir`` is
    checked first (:func:`~workface.jobs.reconstruct.check_reconstruction_output`), so that minutes of
    reconstruction are not lost to a folder :func:`align_stage` could not write.
    """
    from workface.ifc_tools.model_io import open_ifc
    from workface.jobs.reconstruct import check_reconstruction_output, run_reconstruction

    out_dir = check_output_folder(out_dir)
    check_reconstruction_output(out_dir / ASBUILT_NAME)
    model = open_ifc(model) if isinstance(model, (str, os.PathLike)) else model
    return run_reconstruction(photo_dir, cameras, dense, quality, progress, region=model_box(model),
                              rig_config=rig_config)


def align_stage(reconstruction, model, out_dir: str | os.PathLike, parameters=None,
                progress: ProgressCallback | None = None):
    """The second stage of ``workface run``: ``reconstruction`` moved into the plan's frame
    (:func:`register_to_plan`) and written to ``out_dir`` (``asbuilt.ply`` with its sparse model and
    cameras, ``alignment.json``); returns the moved ``ReconstructionResult`` and the ``AlignmentResult``."""
    from workface.jobs.reconstruct import write_reconstruction

    reconstruction, alignment = register_to_plan(reconstruction, model, parameters, progress)
    write_reconstruction(reconstruction, Path(out_dir) / ASBUILT_NAME)
    write_alignment(alignment, Path(out_dir) / "alignment.json")
    return reconstruction, alignment


def registration_summary(reconstruction, alignment: AlignmentResult, photo_dir: str | os.PathLike,
                         known_poses: bool, rig_config: str | os.PathLike | None = None) -> dict:
    """report.json's ``registration``: how well the photos registered and the cloud fitted the plan.

    Parameters
    ----------
    reconstruction : ReconstructionResult
        As reconstructed, before the alignment moved it (its ``metric`` says whether SfM came out in metres).
    alignment : AlignmentResult
        What moved it into the plan's frame.
    photo_dir : path-like
        The photos, for their EXIF focal lengths.
    known_poses : bool
        Whether the photos came with cameras (their intrinsics are then given).
    rig_config : path-like, optional
        The rig config the photos were reconstructed with.

    Returns
    -------
    dict
        ``poses`` (``given`` or ``sfm``), ``images`` and ``registered`` (counts), ``not_registered`` (names),
        ``reprojection_error_px`` (mean), ``sparse_points``, ``features`` (``sift``, ``affine-sift`` or
        ``affine-sift-equalized``: :data:`workface.core.reconstruction.sfm.FEATURE_NAMES`), ``metric``,
        ``cameras`` (per COLMAP camera of the model: ``camera_id``, ``images`` (its registered photos),
        ``focal_length_from`` (``given``, ``exif`` or ``estimated``), the refined ``focal_length_px`` and the
        ``exif_focal_length_px`` read from the photos), ``alignment`` (``method``, ``fitness``, ``rmse_m``,
        ``scale``, ``plan_order_fit``, ``symmetric_turns_deg``)
        and ``warnings``.
    """
    from workface.core.reconstruction import sfm

    stats = reconstruction.sparse.stats
    if known_poses:
        not_registered = []
    else:
        registered = set(stats.registered_images)
        not_registered = [name for name in sfm.list_images(photo_dir) if name not in registered]
    cameras, warnings = _focal_lengths(reconstruction.sparse.reconstruction, Path(photo_dir), known_poses,
                                       rig_config)
    if not_registered:
        warnings.insert(0, f"{len(not_registered)} of {stats.num_images} photos did not register: "
                           f"{listing(not_registered)}")
    if stats.structure_less_stopped_s is not None:
        warnings.insert(1 if not_registered else 0,
                        f"COLMAP's registration of the photos left out from their matches alone did not end "
                        f"within {stats.structure_less_stopped_s:.0f} s and was stopped")
    return {"poses": "given" if known_poses else "sfm", "images": stats.num_images,
            "registered": len(stats.registered_images), "not_registered": not_registered,
            "reprojection_error_px": stats.mean_reprojection_error, "sparse_points": stats.num_points,
            "features": stats.features, "metric": reconstruction.metric, "cameras": cameras,
            "alignment": {"method": alignment.method, "fitness": alignment.fitness, "rmse_m": alignment.rmse,
                          "scale": alignment.bim_from_cloud.scale, "plan_order_fit": alignment.plan_order_fit,
                          "symmetric_turns_deg": alignment.symmetric_turns_deg()},
            "warnings": warnings + list(alignment.warnings)}


def _focal_lengths(colmap_model, photo_dir: Path, known_poses: bool,
                   rig_config: str | os.PathLike | None) -> tuple[list[dict], list[str]]:
    """Per COLMAP camera of ``colmap_model`` where its focal length came from
    (:func:`~workface.core.reconstruction.sfm.camera_groups`), and the warnings of EXIF focal lengths ignored."""
    from workface.core.cameras.sensor_rig import read_rig_config
    from workface.core.reconstruction import sfm

    names_of: dict[int, list[str]] = {}
    for image in colmap_model.images.values():
        names_of.setdefault(image.camera_id, []).append(image.name)
    group_of = {}
    if not known_poses:
        rig_configs = read_rig_config(rig_config) if rig_config is not None else None
        names = sorted(name for names in names_of.values() for name in names)
        group_of = {name: group for group in sfm.camera_groups(photo_dir, names, None, rig_configs)
                    for name in group.image_names}
    entries, warnings = [], []
    for camera_id, names in sorted(names_of.items()):
        camera, names = colmap_model.cameras[camera_id], sorted(names)
        group = group_of.get(names[0])
        entries.append({"camera_id": int(camera_id), "images": len(names),
                        "focal_length_from": "given" if group is None else group.focal_source,
                        "focal_length_px": float(camera.mean_focal_length()),
                        "exif_focal_length_px": None if group is None else group.exif_focal_length})
        if group is not None and group.implausible_exif:
            warnings.append(f"the EXIF focal length of {listing(names)}, {group.exif_focal_length:.1f} px for a "
                            f"longest side of {max(camera.width, camera.height)} px, is implausible: structure "
                            "from motion estimated it instead")
    return entries, warnings


def model_box(model) -> np.ndarray:
    """``(2, 3) float64`` BIM-frame box (min, max) of the model's elements with geometry."""
    vertices, _ = plan_surface(model)
    return np.stack([vertices.min(axis=0), vertices.max(axis=0)])

