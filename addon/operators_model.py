"""Model panel operators: open an IFC (or read the tags of Bonsai's), save it back atomically.

What opening and saving do is the session model's (``model_session.current()``): the add-on's
own file and objects, or Bonsai's.
"""

import bpy
from bpy.props import BoolProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from workface.errors import WorkfaceError

from . import model_session


class WORKFACE_OT_open_ifc(bpy.types.Operator, ImportHelper):
    """Open an IFC file and import its elements (with Bonsai: read Workface tags from Bonsai's model)"""

    bl_idname = "workface.open_ifc"
    bl_label = "Open IFC"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".ifc"
    filter_glob: StringProperty(default="*.ifc", options={"HIDDEN"})

    def invoke(self, context, event):
        if not model_session.current().owns_objects:  # the file is already open in Bonsai
            return self.execute(context)
        return ImportHelper.invoke(self, context, event)

    def execute(self, context):
        try:
            count, without_geometry = model_session.current().load(context, self.filepath)
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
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
