"""Progress detection from files: the IFC plan, an as-built cloud and its cameras, to a report folder.

This is the ifc_tools -> core path: the model is read with ``workface.ifc_tools``, turned
into :class:`~workface.core.planned.PlannedElement` arrays, checked, and handed to
:func:`workface.core.detection.pipeline.detect_progress`; the board becomes the report folder
(:mod:`workface.core.io.report`). The CLI, the add-on and the evaluation all call
:func:`run_detection`.

Problems that do not stop detection (untagged elements, cameras that see nothing) are
issued as :class:`DetectionWarning` through :mod:`warnings` and listed in report.json.
"""

import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workface.core.cameras.camera import Camera
from workface.core.detection.delivery import Delivery, plan_delivery
from workface.core.detection.input_checks import (
    check_cameras_see_model,
    check_cloud_alignment,
    check_cloud_points,
    check_plan,
)
from workface.core.detection.pipeline import DetectionParameters, ProgressBoard, detect_progress
from workface.core.io.camera_files import read_cameras
from workface.core.io.cloud_files import PointCloud, read_cloud
from workface.core.io.output_folders import check_output_folder
from workface.core.io.report import n_steps, write_report
from workface.core.planned import PlannedElement
from workface.core.progress import ProgressCallback, report, subrange
from workface.core.stage_timer import StageTimer

#: Material of elements whose model gives none; they are still delivered, under this name.
UNKNOWN_MATERIAL = "unknown material"
#: How many ids a warning lists before "and N more".
_LISTED_IDS = 5


class DetectionWarning(UserWarning):
    """Input that detection works around, e.g. elements without a plan step."""


@dataclass
class DetectionResult:
    """What :func:`run_detection` produced.

    Attributes
    ----------
    board : ProgressBoard
    report : dict
        The content of report.json.
    out_dir : Path
    delivery : Delivery
    elements : list of PlannedElement
        The elements detection ran on.
    """

    board: ProgressBoard
    report: dict
    out_dir: Path
    delivery: Delivery
    elements: list[PlannedElement]


def planned_elements(element_set) -> list[PlannedElement]:
    """The tagged elements of an ``ifc_tools.elements.ElementSet`` as PlannedElements.

    Elements without a plan step, and tagged elements without geometry, are left out with a
    :class:`DetectionWarning`; assemblies whose parts carry the geometry are skipped silently.
    """
    skipped_assemblies = {element.global_id for element in element_set
                          if not element.has_geometry} - {element.global_id for element in element_set.without_geometry}
    untagged = [element for element in element_set
                if element.step is None and element.global_id not in skipped_assemblies]
    no_geometry = [element for element in element_set
                   if element.step is not None and not element.has_geometry
                   and element.global_id not in skipped_assemblies]
    if untagged:
        _warn(f"{len(untagged)} of {len(element_set)} elements have no plan step and are ignored", untagged)
    if no_geometry:
        _warn(f"{len(no_geometry)} elements with a plan step have no geometry and are ignored", no_geometry)
    return [PlannedElement(id=element.global_id, name=element.name, material=element.material or UNKNOWN_MATERIAL,
                           step=element.step, vertices=element.vertices, faces=element.faces,
                           location=element.storey or "")
            for element in element_set if element.step is not None and element.has_geometry]


def load_planned_elements(model, progress: ProgressCallback | None = None) -> list[PlannedElement]:
    """Read an IFC model (path or ``ifcopenshell.file``) and return its planned elements; raise if there are none."""
    from workface.ifc_tools.elements import load_elements

    elements = planned_elements(load_elements(model, progress=progress))
    check_plan(elements)
    return elements


def run_detection(model, cloud: str | os.PathLike | PointCloud, cameras: str | os.PathLike | Sequence[Camera],
                  out_dir: str | os.PathLike, parameters: DetectionParameters = DetectionParameters(),
                  progress: ProgressCallback | None = None) -> DetectionResult:
    """Detect the current step of ``model`` from an as-built cloud and write the report folder.

    Parameters
    ----------
    model : path-like or ifcopenshell.file
        The plan, with elements tagged with steps.
    cloud : path-like or PointCloud
        As-built cloud in the model's frame.
    cameras : path-like or sequence of Camera
        COLMAP model folder or Workface cameras JSON, or the cameras themselves.
    out_dir : path-like
        Report folder (report.json, board.csv, board.png, voxels.ply).
    parameters : DetectionParameters
    progress : ProgressCallback, optional

    Returns
    -------
    DetectionResult
    """
    check_output_folder(out_dir, "report folder")
    timer = StageTimer()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DetectionWarning)
        with timer.stage("load_model"):
            elements = load_planned_elements(model, progress=subrange(progress, 0.0, 0.15))

        with timer.stage("load_cloud_and_cameras"):
            report(progress, 0.15, "reading the cloud and cameras")
            cloud_path = None if isinstance(cloud, PointCloud) else str(cloud)
            cloud = cloud if isinstance(cloud, PointCloud) else read_cloud(cloud)
            cameras = read_cameras(cameras) if isinstance(cameras, (str, os.PathLike)) else list(cameras)

        check_cloud_points(cloud.points)
        # The whole model's box, not --bounds: a site cloud is expected to reach beyond a focus region.
        near_fraction = check_cloud_alignment(cloud.points, _elements_bounds(elements),
                                              np.array([camera.centre_world for camera in cameras]),
                                              parameters.max_distance)
        for message in check_cameras_see_model(cameras, elements, parameters.max_distance, parameters.min_distance):
            warnings.warn(message, DetectionWarning, stacklevel=2)

        board = detect_progress(elements, cameras, cloud.points, parameters, progress=subrange(progress, 0.2, 0.95))
    delivery = plan_delivery(elements, board.current_step, n_steps(board))
    report(progress, 0.95, "writing the report")
    content = write_report(out_dir, board, elements, delivery, extra={
        "inputs": {"model": str(model) if isinstance(model, (str, os.PathLike)) else None, "cloud": cloud_path,
                   "n_points": len(cloud), "fraction_near_model": near_fraction,
                   "n_cameras": len(cameras), "n_elements": len(elements)},
        "warnings": [str(warning.message) for warning in caught if issubclass(warning.category, DetectionWarning)],
        "timings": timer.timings,
    })
    # Hand the recorded warnings on to whoever called us (the CLI prints them).
    for warning in caught:
        warnings.warn_explicit(warning.message, warning.category, warning.filename, warning.lineno)
    report(progress, 1.0, f"current step {board.current_step}")
    return DetectionResult(board=board, report=content, out_dir=Path(out_dir), delivery=delivery, elements=elements)


def _warn(message: str, elements) -> None:
    ids = ", ".join(f"{element.global_id} ({element.name or element.ifc_class})" for element in elements[:_LISTED_IDS])
    more = f" and {len(elements) - _LISTED_IDS} more" if len(elements) > _LISTED_IDS else ""
    warnings.warn(f"{message}: {ids}{more}", DetectionWarning, stacklevel=3)


def _elements_bounds(elements: Sequence[PlannedElement]) -> np.ndarray:
    boxes = np.array([element.bbox for element in elements])
    return np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])
