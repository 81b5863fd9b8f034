"""Model panel operators: open an IFC (or read the tags of Bonsai's), save it back atomically.

What opening and saving do is the session model's (``model_session.current()``): the add-on's
own file and objects, or Bonsai's.
"""

import os
from pathlib import Path

import bpy
from bpy.props import BoolProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from workface.errors import WorkfaceError

from . import model_session, plan_derivation, polls, step_list


def _typed_path(scene) -> Path | None:
    """The IFC path typed in the Model panel, absolute; None when the field is empty."""
    return Path(bpy.path.abspath(scene.workface.ifc_path)) if scene.workface.ifc_path else None


class WORKFACE_OT_open_ifc(bpy.types.Operator, ImportHelper):
    """Open the typed IFC file (or choose one) and import its elements (with Bonsai: read Workface tags from
    Bonsai's model)"""

    bl_idname = "workface.open_ifc"
    bl_label = "Open IFC"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".ifc"
    filter_glob: StringProperty(default="*.ifc", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.no_job())

    def invoke(self, context, event):
        if not model_session.current().owns_objects:  # the file is already open in Bonsai
            return self.execute(context)
        typed = _typed_path(context.scene)
        if typed is not None and typed.is_file():
            return self.execute(context)
        if typed is not None:
            # The browser opens where the typed path points, not at the home folder.
            self.filepath = str(typed if typed.is_dir() else typed.parent) + os.sep
            context.window_manager.fileselect_add(self)
            return {"RUNNING_MODAL"}
        return ImportHelper.invoke(self, context, event)

    def execute(self, context):
        ifc = model_session.current()
        typed = _typed_path(context.scene)
        try:
            count, without_geometry = ifc.load(context, self.filepath or (str(typed) if typed else ""))
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        step_list.refresh(ifc, context.scene)
        context.scene.workface.plan_source = plan_derivation.default_source(ifc.get(context.scene))
        message = f"{count} elements"
        if without_geometry:
            message += f" ({without_geometry} without geometry were skipped)"
        self.report({"INFO"}, message)
        return {"FINISHED"}


class WORKFACE_OT_save_ifc(bpy.types.Operator, ExportHelper):
    """Save the IFC with the Workface tags and results (written to a temporary file, then moved into place)"""

    bl_idname = "workface.save_ifc"
    bl_label = "Save IFC"

    filename_ext = ".ifc"
    filter_glob: StringProperty(default="*.ifc", options={"HIDDEN"})
    keep_backup: BoolProperty(name="Keep .bak", default=True, description="Keep the previous file as <name>.ifc.bak")

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.elements(context))

    def invoke(self, context, event):
        path = model_session.current().get_path(context.scene)
        if path and not self.filepath:
            self.filepath = path
        return ExportHelper.invoke(self, context, event)

    def execute(self, context):
        ifc = model_session.current()
        # Without any path save_ifc_atomic is given "" and says what is wrong with it.
        path = self.filepath or ifc.get_path(context.scene) or ""
        try:
            ifc.save(context.scene, path, keep_backup=self.keep_backup)
        except (WorkfaceError, OSError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        self.report({"INFO"}, f"saved {path}")
        return {"FINISHED"}


CLASSES = (WORKFACE_OT_open_ifc, WORKFACE_OT_save_ifc)
