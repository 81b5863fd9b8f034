"""Detect panel operators: run reconstruction and detection in the background, cancel it, colour by probability."""

import bpy
from bpy.props import StringProperty

from workface.errors import WorkfaceError

from . import background_job, coloring, detection_flow, legend, model_session, polls, step_view


class WORKFACE_OT_run_detection(bpy.types.Operator):
    """Reconstruct the imported photos and detect which plan steps are built (runs in the background)"""

    bl_idname = "workface.run_detection"
    bl_label = "Detect Progress"

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.tagged_elements(context) or polls.photos_folder(context))

    def execute(self, context):
        try:
            detection_flow.start(model_session.current(), context.scene, echo=bpy.app.background)
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        # In background mode the job has already ended: a failure is this operator's.
        if bpy.app.background and context.scene.workface.stage.startswith("error"):
            self.report({"ERROR"}, context.scene.workface.stage)
            return {"CANCELLED"}
        return {"FINISHED"}


class WORKFACE_OT_cancel_job(bpy.types.Operator):
    """Stop the running job at its next stage; the scene and the report folder keep the earlier result"""

    bl_idname = "workface.cancel_job"
    bl_label = "Cancel"

    @classmethod
    def poll(cls, context):
        if background_job.is_cancelling():
            return polls.needs(cls, "cancelling: the job stops at its next stage")
        return polls.needs(cls, None if background_job.is_running() else "no Workface job runs")

    def execute(self, context):
        background_job.cancel()
        return {"FINISHED"}


class WORKFACE_OT_color_by_probability(bpy.types.Operator):
    """Colour elements by their detected probability (red, yellow, green; white = not visible, as on board.png)"""

    bl_idname = "workface.color_by_probability"
    bl_label = "By Probability"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.result(context))

    def execute(self, context):
        coloring.color_by_probability(model_session.current().element_objects(context.scene))
        coloring.use_object_colors(context.scene)
        legend.show(context.scene, legend.BY_PROBABILITY)
        return {"FINISHED"}


class WORKFACE_OT_select_delivery(bpy.types.Operator):
    """Select the elements to deliver next of a material, and frame them in the 3D view"""

    bl_idname = "workface.select_delivery"
    bl_label = "Select Delivery"
    bl_options = {"REGISTER", "UNDO"}

    material: StringProperty(name="Material", description="The delivery list's material")

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.result(context))

    def execute(self, context):
        item = next((d for d in context.scene.workface.deliveries if d.material == self.material), None)
        if item is None:
            self.report({"ERROR"}, f"nothing of {self.material!r} is to be delivered")
            return {"CANCELLED"}
        count = step_view.select_global_ids(model_session.current(), context.scene, context.view_layer,
                                            item.global_ids.split())
        if count and context.area is not None and context.area.type == "VIEW_3D":
            bpy.ops.view3d.view_selected()
        self.report({"INFO"}, f"{count} x {self.material} to deliver")
        return {"FINISHED"}


class WORKFACE_OT_show_board(bpy.types.Operator):
    """Show the progress board (board.png) in an Image Editor window, large enough to read"""

    bl_idname = "workface.show_board"
    bl_label = "Show Board"

    @classmethod
    def poll(cls, context):
        props = context.scene.workface
        return polls.needs(cls, None if props.board_image in bpy.data.images else "detect progress first")

    def execute(self, context):
        image = bpy.data.images[context.scene.workface.board_image]
        before = set(context.window_manager.windows[:])
        # A new window with one area: the preferences' window, turned into an Image Editor.
        bpy.ops.screen.userpref_show("INVOKE_DEFAULT")
        opened = [window for window in context.window_manager.windows if window not in before]
        if not opened:
            self.report({"ERROR"}, "Blender opened no window for the board")
            return {"CANCELLED"}
        area = opened[0].screen.areas[0]
        area.type = "IMAGE_EDITOR"
        area.spaces.active.image = image
        return {"FINISHED"}


CLASSES = (WORKFACE_OT_run_detection, WORKFACE_OT_cancel_job, WORKFACE_OT_color_by_probability,
           WORKFACE_OT_select_delivery, WORKFACE_OT_show_board)
