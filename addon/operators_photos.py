"""Photos panel operators: import photos as cameras, or render simulated site photos."""

from pathlib import Path

import bpy
import numpy as np

from workface.core.cameras import blender_frames
from workface.errors import WorkfaceError

from . import background_job, model_session, photos


class WORKFACE_OT_import_photos(bpy.types.Operator):
    """Import a folder of photos: one camera object per photo at its pose, the photo as its background"""

    bl_idname = "workface.import_photos"
    bl_label = "Import Photos"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        props = context.scene.workface
        if not props.photos_dir:
            self.report({"ERROR"}, "choose the photos folder first")
            return {"CANCELLED"}
        cameras_path = bpy.path.abspath(props.cameras_path) if props.cameras_path else None
        try:
            objects = photos.import_photos(context.scene, bpy.path.abspath(props.photos_dir), cameras_path)
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{len(objects)} photos imported as cameras")
        return {"FINISHED"}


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


def simulation_cameras(context, use_selected: bool, rig_name: str, preset: str) -> list:
    """Cameras to render from: the selected camera objects, or a rig preset around the model."""
    scene = context.scene
    if use_selected:
        selected = [o for o in context.selected_objects if o.type == "CAMERA"]
        if not selected:
            raise WorkfaceError("select one or more camera objects, or render from a rig preset")
        return [blender_frames.camera_from_blender(blender_camera_of(o, scene), f"{o.name}.png") for o in selected]
    from workface.core.cameras.rigs import rig_preset

    elements = model_session.element_objects(scene)
    if not elements:
        raise WorkfaceError("the scene has no IFC elements: open an IFC first")
    corners = np.array([obj.matrix_world @ v.co for obj in elements for v in obj.data.vertices])
    return rig_preset(rig_name, np.vstack([corners.min(axis=0), corners.max(axis=0)])).cameras(preset)


class WORKFACE_OT_render_photos(bpy.types.Operator):
    """Render simulated site photos of the model built through a step (in the background), then import them"""

    bl_idname = "workface.render_photos"
    bl_label = "Render Site Photos"

    @classmethod
    def poll(cls, context):
        return not background_job.is_running()

    def execute(self, context):
        # The simulator renders in worker processes, so it is safe off the main thread.
        from workface.addon.simulator import render_site

        scene = context.scene
        props = scene.workface
        try:
            if not props.ifc_path:
                raise WorkfaceError("the site simulator renders an IFC file: open or save the IFC first")
            if not props.simulate_dir:
                raise WorkfaceError("choose an output folder for the rendered photos")
            cameras = simulation_cameras(context, props.use_selected_cameras, props.rig_preset, props.render_preset)
            model_path = snapshot_model(scene, Path(bpy.path.abspath(props.simulate_dir)))
            out_dir = Path(bpy.path.abspath(props.simulate_dir))
            step, preset = props.simulate_step, props.render_preset
            props.stage = "rendering site photos"
            background_job.start(
                lambda progress: render_site(model_path, step, cameras, out_dir, preset=preset, progress=progress),
                on_done=lambda folder: _import_rendered(scene, folder),
                on_error=lambda message: setattr(props, "stage", f"error: {message}"),
                echo=bpy.app.background,
            )
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        if props.stage.startswith("error"):
            self.report({"ERROR"}, props.stage)
            return {"CANCELLED"}
        return {"FINISHED"}


def snapshot_model(scene, out_dir: Path) -> Path:
    """The model with its current tags, saved as ``out_dir/.workface-model.ifc`` for the simulator to read."""
    from workface.ifc_tools import model_io

    model_session.sync_model_from_objects(scene)
    out_dir.mkdir(parents=True, exist_ok=True)
    return model_io.save_ifc_atomic(model_session.require_model(scene), out_dir / ".workface-model.ifc", backup=False)


def _import_rendered(scene, folder) -> None:
    props = scene.workface
    props.photos_dir = str(folder)
    props.cameras_path = ""
    count = len(photos.import_photos(scene, folder))
    props.stage = f"{count} site photos rendered"


CLASSES = (WORKFACE_OT_import_photos, WORKFACE_OT_render_photos)
