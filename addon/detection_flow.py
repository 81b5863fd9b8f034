"""The Detect panel's work: reconstruct the photos, detect progress, and apply the result to the scene.

Split in three so that the middle part can run off the main thread:

1. ``prepare`` (main thread) copies the model with its current tags and gathers paths and
   parameters into a :class:`DetectionInputs` of values only the job reads;
2. ``run`` (any thread, no bpy) calls ``workface.jobs.reconstruct``, then ``detect`` calls
   ``workface.jobs.detect`` on the cloud (with the Detect panel's Write BCF, also ``progress.bcf``);
3. ``apply`` (main thread) writes the verdicts onto the objects, colours them, writes the
   ``Workface_Progress`` pset into the IFC, saves it as the report folder's ``model.ifc``, keeps
   the task states for the Tasks panel and loads the progress board image.

``start`` runs the three from the panel's inputs as a ``background_job``. Nothing of the scene or
the report folder changes before the job completes (the report's files switch as one set when it
is written, ``workface.core.io.file_sets``), so a cancelled or failed re-run leaves the earlier
result shown, coloured and on disk. The functions that touch the model take the session's
:class:`~workface.addon.ifc_model.IfcModel` as ``ifc``.
"""

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import bpy
import numpy as np
from mathutils import Vector

from workface.core.cameras.camera import Camera
from workface.core.progress import ProgressCallback, subrange
from workface.errors import WorkfaceError
from workface.ifc_tools import model_io, progress_pset

from . import background_job, colmap_log, coloring, legend, photos, results, tag_sync, task_states_view

if TYPE_CHECKING:
    from workface.core.detection.pipeline import DetectionParameters

RECONSTRUCTION_SHARE = 0.6
#: Metres added around the model's box to bound the stereo search: keeps the ground far off
#: out of the cloud while leaving room for elements built slightly off their planned place.
REGION_MARGIN = 0.3
BOARD_IMAGE = "Workface progress board"
#: The model with the detected progress (the ``Workface_Progress`` pset), in the report folder.
MODEL_NAME = "model.ifc"
CANCELLED = "cancelled: the earlier result is kept"


@dataclass(frozen=True)
class DetectionInputs:
    """Everything the detection job needs (safe to hand to a thread: nothing else holds them).

    ``model`` is a copy of the session's ``ifcopenshell.file`` with the current tags; ``region``
    is the (2, 3) float64 world-frame (min, max) box that bounds the stereo search; ``write_bcf``
    asks for ``progress.bcf`` in the report folder, its snapshots drawn over the photos.
    """

    model: object
    photos_dir: Path
    cameras: tuple[Camera, ...]
    out_dir: Path
    parameters: "DetectionParameters"
    region: np.ndarray
    write_bcf: bool


def default_report_dir(ifc, scene) -> str:
    """``<ifc stem>_workface`` next to the IFC (or the photos folder), when the user chose no report folder."""
    path = ifc.get_path(scene)
    source = Path(path) if path else Path(bpy.path.abspath(scene.workface.photos_dir))
    return str(source.parent / f"{source.stem}_workface")


def parameters_from(props):
    """The method's ``DetectionParameters`` from the Detect panel's ``WorkfaceDetectionProperties``."""
    # Imported on use, like the jobs below, to keep enabling the add-on quick.
    from workface.core.detection.pipeline import DetectionParameters

    return DetectionParameters(
        voxel_size=props.voxel_size, density=props.density, threshold=props.threshold, max_distance=props.max_distance,
        max_distance_from_cameras=props.distance_from_cameras, occlusion_aware=props.occlusion_aware,
        nearest_surface=props.nearest_surface,
    )


def prepare(ifc, scene, photos_dir: str | os.PathLike, cameras_path: str | os.PathLike | None,
            out_dir: str | os.PathLike) -> DetectionInputs:
    """Check the inputs and copy the tagged model for the job; nothing is written yet."""
    model = ifc.require(scene)
    tag_sync.sync_model_from_objects(ifc, scene)
    if not any(o.workface.step for o in ifc.element_objects(scene)):
        raise WorkfaceError("no element has a plan step: tag them or derive the plan first")
    cameras, _ = photos.load_photo_cameras(photos_dir, cameras_path)
    return DetectionInputs(
        # A copy: the job reads it on its thread while the planner may go on tagging the session's model.
        model=model_io.copy_model(model),
        photos_dir=Path(photos_dir),
        cameras=tuple(cameras),
        out_dir=Path(out_dir),
        parameters=parameters_from(scene.workface.detection),
        region=model_region(ifc.element_objects(scene), REGION_MARGIN),
        write_bcf=scene.workface.detection.write_bcf,
    )


def model_region(objects, margin: float) -> np.ndarray:
    """(2, 3) float64 world-frame (min, max) box around ``objects``, grown by ``margin`` metres."""
    corners = np.array([tuple(obj.matrix_world @ Vector(corner)) for obj in objects for corner in obj.bound_box])
    return np.stack([corners.min(axis=0) - margin, corners.max(axis=0) + margin])


def run(inputs: DetectionInputs, progress: ProgressCallback | None = None):
    """Reconstruct and detect; returns ``workface.jobs.detect.DetectionResult``. Touches no bpy data."""
    from workface.jobs.reconstruct import reconstruct

    cloud, cameras = reconstruct(
        inputs.photos_dir, cameras=list(inputs.cameras), progress=subrange(progress, 0.0, RECONSTRUCTION_SHARE),
        region=inputs.region,
    )
    return detect(inputs, cloud, cameras, progress=subrange(progress, RECONSTRUCTION_SHARE, 1.0))


def detect(inputs: DetectionInputs, cloud, cameras, progress: ProgressCallback | None = None):
    """Detect progress in the as-built ``cloud`` seen by ``cameras`` and write the report folder. Touches no bpy data.

    ``cloud`` is a ``workface.core.io.cloud_files.PointCloud`` with (N, 3) world-frame points; returns
    ``workface.jobs.detect.DetectionResult``.
    """
    from workface.jobs.detect import run_detection

    return run_detection(
        inputs.model, cloud, cameras, inputs.out_dir, inputs.parameters, progress=progress,
        bcf=inputs.write_bcf, photo_dir=inputs.photos_dir if inputs.write_bcf else None,
    )


def apply(ifc, scene, result) -> list[tuple[str, int]]:
    """Show ``result`` in the scene and the IFC, save the IFC as the report's ``model.ifc``; return the deliveries."""
    board = result.board
    verdicts = results.element_progress(board)
    # Saved first: should the save fail, the scene still shows the earlier result.
    progress_pset.write_progress(ifc.require(scene), verdicts)
    model_io.save_ifc_atomic(ifc.require(scene), Path(result.out_dir) / MODEL_NAME, backup=False)
    objects = ifc.objects_by_global_id(scene)
    for verdict in verdicts:
        obj = objects.get(verdict.global_id)
        if obj is None:
            continue
        obj.workface.probability = -1.0 if math.isnan(verdict.probability) else verdict.probability
        obj.workface.detected = verdict.detected
        obj.workface.evaluated_step = verdict.evaluated_step
    coloring.color_by_probability(objects.values())
    coloring.use_object_colors(scene)
    legend.show(scene, legend.BY_PROBABILITY)
    task_states_view.store_task_states(scene, objects, result.task_states, result.task_graph_source)

    props = scene.workface
    props.has_result = True
    props.current_step = int(board.current_step)
    props.step_count = len(board.steps)
    props.report_dir = str(result.out_dir)
    deliveries = results.delivery_lines(result.task_delivery)
    props.deliveries.clear()
    for material, global_ids in results.delivery_elements(result.task_delivery).items():
        item = props.deliveries.add()
        item.material, item.count, item.global_ids = material, len(global_ids), " ".join(global_ids)
    props.board_image = _load_board_image(Path(result.out_dir) / "board.png")
    bcf = result.report.get("bcf")
    props.bcf_path = str(Path(result.out_dir) / bcf["file"]) if bcf else ""
    props.bcf_topic_count = bcf["topics"] if bcf else 0
    return deliveries


def start(ifc, scene, echo: bool = False) -> None:
    """Check the Detect panel's inputs, then reconstruct and detect as the background job.

    When the job ends, its result is applied to the scene (``apply``), or its error is shown as
    the panel's stage. ``echo`` prints each stage (headless runs). In background mode (``blender
    -b``) the job has ended when this returns.
    """
    props = scene.workface
    if not props.photos_dir:
        raise WorkfaceError("import photos first (Photos panel)")
    if not props.report_dir:
        props.report_dir = default_report_dir(ifc, scene)
    cameras_path = bpy.path.abspath(props.cameras_path) if props.cameras_path else None
    inputs = prepare(ifc, scene, bpy.path.abspath(props.photos_dir), cameras_path, bpy.path.abspath(props.report_dir))
    colmap_log.route_to(inputs.out_dir)
    props.stage, props.stage_kind = "starting", background_job.DETECT
    background_job.start(
        lambda progress: run(inputs, progress),
        on_done=lambda result: _show_result(ifc, scene, result),
        on_error=lambda message: _show_error(scene, message),
        on_cancel=lambda: _show_cancelled(scene),
        echo=echo, kind=background_job.DETECT,
    )


def _show_result(ifc, scene, result) -> None:
    props = scene.workface
    try:
        apply(ifc, scene, result)
    except WorkfaceError as error:
        props.stage = f"error: {error}"
        return
    props.stage = results.describe_current_step(props.current_step, props.step_count)


def _show_error(scene, message: str) -> None:
    scene.workface.stage = f"error: {message}"


def _show_cancelled(scene) -> None:
    scene.workface.stage = CANCELLED


def _load_board_image(path: Path) -> str:
    if not path.is_file():
        return ""
    image = bpy.data.images.get(BOARD_IMAGE)
    if image is not None:
        bpy.data.images.remove(image)
    image = bpy.data.images.load(str(path))
    image.name = BOARD_IMAGE
    image.pack()
    image.preview_ensure()
    return image.name
