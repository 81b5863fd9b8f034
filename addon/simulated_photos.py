"""The Photos panel's simulated site photos: the cameras to render from, the model, the render job.

The site simulator (:func:`workface.addon.simulator.site.render_site`) renders the model built
through a step from the selected camera objects or from a rig preset around the model; it runs
as the background job, and the photos it writes are imported as cameras when it ends.
"""

from pathlib import Path

import bpy
import numpy as np

from workface.core.cameras import blender_frames
from workface.errors import WorkfaceError

from . import background_job, photos, tag_sync

SNAPSHOT_NAME = ".workface-model.ifc"
CANCELLED = "cancelled: no photos imported"


def blender_camera_of(obj, scene):
    """The ``BlenderCamera`` settings of camera object ``obj`` at the scene's render resolution."""
    data = obj.data
    return blender_frames.BlenderCamera(
        matrix_world=np.array(obj.matrix_world),
        lens=data.lens,
        sensor_width=data.sensor_width,
        sensor_fit=data.sensor_fit,
        shift_x=data.shift_x,
        shift_y=data.shift_y,
        width=scene.render.resolution_x * scene.render.resolution_percentage // 100,
        height=scene.render.resolution_y * scene.render.resolution_percentage // 100,
    )


def simulation_cameras(ifc, scene, selected, use_selected: bool, rig_name: str, preset: str) -> list:
    """Cameras to render from: the camera objects among ``selected``, or a rig preset around the model."""
    if use_selected:
        cameras = [o for o in selected if o.type == "CAMERA"]
        if not cameras:
            raise WorkfaceError("select one or more camera objects, or render from a rig preset")
        return [blender_frames.camera_from_blender(blender_camera_of(o, scene), f"{o.name}.png") for o in cameras]
    from workface.core.cameras.rigs import rig_preset

    elements = ifc.element_objects(scene)
    if not elements:
        raise WorkfaceError("the scene has no IFC elements: open an IFC first")
    corners = np.array([obj.matrix_world @ v.co for obj in elements for v in obj.data.vertices])
    return rig_preset(rig_name, np.vstack([corners.min(axis=0), corners.max(axis=0)])).cameras(preset)


def snapshot_model(ifc, scene, out_dir: Path) -> Path:
    """The model with its current tags, saved as ``out_dir/.workface-model.ifc`` for the simulator to read."""
    from workface.ifc_tools import model_io

    tag_sync.sync_model_from_objects(ifc, scene)
    out_dir.mkdir(parents=True, exist_ok=True)
    return model_io.save_ifc_atomic(ifc.require(scene), out_dir / SNAPSHOT_NAME, backup=False)


def start(ifc, scene, selected, echo: bool = False) -> None:
    """Render the Photos panel's simulated photos as the background job, then import them.

    The job's progress and outcome show as the panel's stage. ``echo`` prints each stage
    (headless runs). In background mode (``blender -b``) the job has ended when this returns.
    """
    # The simulator renders in worker processes, so it is safe off the main thread.
    from workface.addon.simulator.site import render_site

    props = scene.workface
    if not ifc.get_path(scene):
        raise WorkfaceError("the site simulator renders an IFC file: open or save the IFC first")
    if not props.simulate_dir:
        raise WorkfaceError("choose an output folder for the rendered photos")
    cameras = simulation_cameras(ifc, scene, selected, props.use_selected_cameras, props.rig_preset,
                                 props.render_preset)
    model_path = snapshot_model(ifc, scene, Path(bpy.path.abspath(props.simulate_dir)))
    out_dir = Path(bpy.path.abspath(props.simulate_dir))
    step, preset = props.simulate_step, props.render_preset
    props.stage, props.stage_kind = "rendering site photos", background_job.RENDER
    background_job.start(
        lambda progress: render_site(model_path, step, cameras, out_dir, preset=preset, progress=progress),
        on_done=lambda folder: _import_rendered(scene, folder),
        on_error=lambda message: setattr(props, "stage", f"error: {message}"),
        on_cancel=lambda: setattr(props, "stage", CANCELLED),
        echo=echo, kind=background_job.RENDER,
    )


def _import_rendered(scene, folder) -> None:
    props = scene.workface
    props.photos_dir = str(folder)
    props.cameras_path = ""
    count = len(photos.import_photos(scene, folder))
    props.stage = f"{count} site photos rendered"
