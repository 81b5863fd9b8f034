"""Photos panel operators: import photos as cameras, or render simulated site photos."""

import bpy

from workface.errors import WorkfaceError

from . import model_session, photos, polls, simulated_photos


class WORKFACE_OT_import_photos(bpy.types.Operator):
    """Import a folder of photos: one camera object per photo at its pose, the photo as its background"""

    bl_idname = "workface.import_photos"
    bl_label = "Import Photos"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.photos_folder(context))

    def execute(self, context):
        try:
            objects = photos.import_chosen_photos(context.scene)
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{len(objects)} photos imported as cameras")
        return {"FINISHED"}


class WORKFACE_OT_render_photos(bpy.types.Operator):
    """Render simulated site photos of the model built through a step (in the background), then import them"""

    bl_idname = "workface.render_photos"
    bl_label = "Render Site Photos"

    @classmethod
    def poll(cls, context):
        missing = polls.elements(context)
        if missing is None and not context.scene.workface.simulate_dir:
            missing = "choose an output folder for the photos"
        return polls.needs(cls, missing)

    def execute(self, context):
        try:
            simulated_photos.start(model_session.current(), context.scene, context.selected_objects,
                                   echo=bpy.app.background)
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        # In background mode the job has already ended: a failure is this operator's.
        if context.scene.workface.stage.startswith("error"):
            self.report({"ERROR"}, context.scene.workface.stage)
            return {"CANCELLED"}
        return {"FINISHED"}


CLASSES = (WORKFACE_OT_import_photos, WORKFACE_OT_render_photos)
