"""Model panel operators: open an IFC (or read the tags of Bonsai's), save it back atomically, check it
against ``workface.ids`` and select the elements that fail.

What opening and saving do is the session model's (``model_session.current()``): the add-on's
own file and objects, or Bonsai's.
"""

import os
from pathlib import Path

import bpy
from bpy.props import BoolProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from workface.errors import WorkfaceError

from . import model_check_view, model_session, plan_derivation, polls, step_list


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
        model_check_view.clear(context.scene)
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


class WORKFACE_OT_check_model(bpy.types.Operator):
    """Check that every element has what detection needs: body geometry, a material, and a plan step (1 or more)
    or a task output (workface.ids, run with ifctester)"""

    bl_idname = "workface.check_model"
    bl_label = "Check Model"

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.model_open(context))

    def execute(self, context):
        try:
            result = model_check_view.check(model_session.current(), context.scene)
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        for line in result.summary_lines():
            self.report({"INFO"}, line)
        self.report({"INFO"} if result.passed else {"WARNING"},
                    f"the model {model_check_view.verdict(context.scene)} of workface.ids")
        return {"FINISHED"}


class WORKFACE_OT_select_check_failures(bpy.types.Operator):
    """Select the elements that fail the model check (of one specification, or of any)"""

    bl_idname = "workface.select_check_failures"
    bl_label = "Select Failing"
    bl_options = {"REGISTER", "UNDO"}

    specification: StringProperty(name="Specification", description="The specification's name; empty = any")

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.check_failures(context))

    def execute(self, context):
        failing = len(model_check_view.failing_global_ids(context.scene, self.specification))
        count = model_check_view.select_failures(model_session.current(), context.scene, context.view_layer,
                                                 self.specification)
        message = f"{failing} elements fail {self.specification or 'the check'}"
        if count < failing:
            # Elements without body geometry have no object to select.
            message += f"; {failing - count} of them have no object in the scene"
        self.report({"INFO"}, message)
        return {"FINISHED"}


CLASSES = (WORKFACE_OT_open_ifc, WORKFACE_OT_save_ifc, WORKFACE_OT_check_model, WORKFACE_OT_select_check_failures)
