"""Detect panel operators: run reconstruction and detection in the background, cancel it, reset colours."""

from pathlib import Path

import bpy

from workface.errors import WorkfaceError

from . import background_job, detection_flow, results


def default_report_dir(props) -> str:
    """``<ifc stem>_workface`` next to the IFC, when the user chose no report folder."""
    ifc = Path(bpy.path.abspath(props.ifc_path)) if props.ifc_path else Path(bpy.path.abspath(props.photos_dir))
    return str(ifc.parent / f"{ifc.stem}_workface")


class WORKFACE_OT_run_detection(bpy.types.Operator):
    """Reconstruct the imported photos and detect which plan steps are built (runs in the background)"""

    bl_idname = "workface.run_detection"
    bl_label = "Detect Progress"

    @classmethod
    def poll(cls, context):
        return not background_job.is_running()

    def execute(self, context):
        scene = context.scene
        props = scene.workface
        if not props.photos_dir:
            self.report({"ERROR"}, "import photos first (Photos panel)")
            return {"CANCELLED"}
        if not props.report_dir:
            props.report_dir = default_report_dir(props)
        cameras_path = bpy.path.abspath(props.cameras_path) if props.cameras_path else None
        try:
            inputs = detection_flow.prepare(scene, bpy.path.abspath(props.photos_dir), cameras_path,
                                            bpy.path.abspath(props.report_dir))
            props.has_result = False
            props.stage = "starting"
            background_job.start(
                lambda progress: detection_flow.run(inputs, progress),
                on_done=lambda result: _on_done(scene, result),
                on_error=lambda message: _on_error(scene, message),
                echo=bpy.app.background,
            )
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        if bpy.app.background and not props.has_result:
            self.report({"ERROR"}, props.stage)
            return {"CANCELLED"}
        return {"FINISHED"}


def _on_done(scene, result) -> None:
    props = scene.workface
    try:
        detection_flow.apply(scene, result)
    except WorkfaceError as error:
        props.stage = f"error: {error}"
        return
    props.stage = results.describe_current_step(props.current_step, props.step_count)


def _on_error(scene, message: str) -> None:
    props = scene.workface
    props.has_result = False
    props.stage = f"error: {message}"


class WORKFACE_OT_cancel_job(bpy.types.Operator):
    """Stop the running detection at its next stage"""

    bl_idname = "workface.cancel_job"
    bl_label = "Cancel"

    @classmethod
    def poll(cls, context):
        return background_job.is_running()

    def execute(self, context):
        background_job.cancel()
        context.scene.workface.stage = "cancelling..."
        return {"FINISHED"}


class WORKFACE_OT_color_by_probability(bpy.types.Operator):
    """Colour elements by their detected probability (red, yellow, green; grey = not visible)"""

    bl_idname = "workface.color_by_probability"
    bl_label = "Colour by Probability"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        from . import coloring, model_session

        coloring.color_by_probability(model_session.element_objects(context.scene))
        coloring.use_object_colors(context.scene)
        return {"FINISHED"}


CLASSES = (WORKFACE_OT_run_detection, WORKFACE_OT_cancel_job, WORKFACE_OT_color_by_probability)
