"""The Detect panel's work: reconstruct the photos, detect progress, and apply the result to the scene.

Split in three so that the middle part can run off the main thread:

1. ``prepare`` (main thread) snapshots the model with its current tags into the output folder
   and gathers paths and parameters into a :class:`DetectionInputs` of plain values;
2. ``run`` (any thread, no bpy) calls ``workface.jobs.reconstruct`` and ``workface.jobs.detect``;
3. ``apply`` (main thread) writes the verdicts onto the objects, colours them, writes the
   ``Workface_Progress`` pset into the IFC and loads the progress board image.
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

from . import coloring, model_session, photos, results

if TYPE_CHECKING:
    from workface.core.detection.pipeline import DetectionParameters

RECONSTRUCTION_SHARE = 0.6
#: Metres added around the model's box to bound the stereo search: keeps the ground far off
#: out of the cloud while leaving room for elements built slightly off their planned place.
REGION_MARGIN = 0.3
BOARD_IMAGE = "Workface progress board"


@dataclass(frozen=True)
class DetectionInputs:
    """Everything the detection job needs, as plain values (safe to hand to a thread).

    ``region`` is the (2, 3) float64 world-frame (min, max) box that bounds the stereo search.
    """

    model_path: Path
    photos_dir: Path
    cameras: tuple[Camera, ...]
    out_dir: Path
    parameters: "DetectionParameters"
    region: np.ndarray


def parameters_from(props):
    """The method's ``DetectionParameters`` from the Detect panel's ``WorkfaceDetectionProperties``."""
    # Imported on use, like the jobs below, to keep enabling the add-on quick.
    from workface.core.detection.pipeline import DetectionParameters

    return DetectionParameters(
        voxel_size=props.voxel_size, density=props.density, threshold=props.threshold, max_distance=props.max_distance,
        occlusion_aware=props.occlusion_aware, nearest_surface=props.nearest_surface,
    )


def prepare(scene, photos_dir: str | os.PathLike, cameras_path: str | os.PathLike | None, out_dir: str | os.PathLike) -> DetectionInputs:
    """Check the inputs and snapshot the tagged model as ``out_dir/model.ifc``."""
    model = model_session.require_model(scene)
    model_session.sync_model_from_objects(scene)
    if not any(o.workface.step for o in model_session.element_objects(scene)):
        raise WorkfaceError("no element has a plan step: tag them or derive the plan first")
    cameras, _ = photos.load_photo_cameras(photos_dir, cameras_path)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    model_path = model_io.save_ifc_atomic(model, out_dir / "model.ifc", backup=False)
    return DetectionInputs(
        model_path=model_path,
        photos_dir=Path(photos_dir),
        cameras=tuple(cameras),
        out_dir=out_dir,
        parameters=parameters_from(scene.workface.detection),
        region=model_region(model_session.element_objects(scene), REGION_MARGIN),
    )


def model_region(objects, margin: float) -> np.ndarray:
    """(2, 3) float64 world-frame (min, max) box around ``objects``, grown by ``margin`` metres."""
    corners = np.array([tuple(obj.matrix_world @ Vector(corner)) for obj in objects for corner in obj.bound_box])
    return np.stack([corners.min(axis=0) - margin, corners.max(axis=0) + margin])


def run(inputs: DetectionInputs, progress: ProgressCallback | None = None):
    """Reconstruct and detect; returns ``workface.jobs.detect.DetectionResult``. Touches no bpy data."""
    from workface.jobs.detect import run_detection
    from workface.jobs.reconstruct import reconstruct

    cloud, cameras = reconstruct(
        inputs.photos_dir, cameras=list(inputs.cameras), progress=subrange(progress, 0.0, RECONSTRUCTION_SHARE),
        region=inputs.region,
    )
    return run_detection(
        inputs.model_path, cloud, cameras, inputs.out_dir, inputs.parameters,
        progress=subrange(progress, RECONSTRUCTION_SHARE, 1.0),
    )


def apply(scene, result) -> list[tuple[str, int]]:
    """Show ``result`` in the scene and the IFC; return the deliveries for the current step."""
    board = result.board
    verdicts = results.element_progress(board)
    objects = model_session.objects_by_global_id(scene)
    for verdict in verdicts:
        obj = objects.get(verdict.global_id)
        if obj is None:
            continue
        obj.workface.probability = -1.0 if math.isnan(verdict.probability) else verdict.probability
        obj.workface.detected = verdict.detected
        obj.workface.evaluated_step = verdict.evaluated_step
    coloring.color_by_probability(objects.values())
    coloring.use_object_colors(scene)
    progress_pset.write_progress(model_session.require_model(scene), verdicts)

    props = scene.workface
    props.has_result = True
    props.current_step = int(board.current_step)
    props.step_count = len(board.steps)
    props.report_dir = str(result.out_dir)
    deliveries = results.delivery_lines(result.delivery)
    props.deliveries.clear()
    for material, count in deliveries:
        item = props.deliveries.add()
        item.material, item.count = material, count
    props.board_image = _load_board_image(Path(result.out_dir) / "board.png")
    return deliveries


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
