"""Detect panel operators: run reconstruction and detection in the background, cancel it, colour by probability."""

import bpy

from workface.errors import WorkfaceError

from . import background_job, coloring, detection_flow, model_session


class WORKFACE_OT_run_detection(bpy.types.Operator):
    """Reconstruct the imported photos and detect which plan steps are built (runs in the background)"""

    bl_idname = "workface.run_detection"
    bl_label = "Detect Progress"

    @classmethod
    def poll(cls, context):
        return not background_job.is_running()

    def execute(self, context):
        try:
            detection_flow.start(model_session.current(), context.scene, echo=bpy.app.background)
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        # In background mode the job has already ended: a failure is this operator's.
        if bpy.app.background and not context.scene.workface.has_result:
            self.report({"ERROR"}, context.scene.workface.stage)
            return {"CANCELLED"}
        return {"FINISHED"}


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
        coloring.color_by_probability(model_session.current().element_objects(context.scene))
        coloring.use_object_colors(context.scene)
        return {"FINISHED"}


CLASSES = (WORKFACE_OT_run_detection, WORKFACE_OT_cancel_job, WORKFACE_OT_color_by_probability)
