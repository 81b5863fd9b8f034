"""Model panel operators: open or import an IFC, save it back atomically."""

import bpy
from bpy.props import BoolProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from workface.errors import WorkfaceError
from workface.ifc_tools import elements as ifc_elements
from workface.ifc_tools import model_io

from . import bonsai_bridge, model_session, scene_import
from .ui_progress import WindowManagerProgress


def open_model(context, path: str) -> tuple[int, int]:
    """Open ``path`` and make its element objects (or, with Bonsai, read tags onto Bonsai's objects).

    Returns (objects, elements without geometry).
    """
    scene = context.scene
    if bonsai_bridge.is_bonsai_enabled():
        model = bonsai_bridge.bonsai_model()
        if model is None:
            raise WorkfaceError("Bonsai is enabled but has no IFC loaded: load it in Bonsai first")
        return model_session.read_tags_into_objects(scene, model), 0
    with WindowManagerProgress(context.window_manager) as progress:
        model = model_io.open_ifc(path)
        element_set = ifc_elements.load_elements(model, progress=progress)
        scene_import.remove_imported(scene)
        objects = scene_import.import_elements(scene, element_set, progress=progress)
    scene.workface.ifc_path = path
    model_session.set_model(model, bpy.path.abspath(path))
    return len(objects), len(element_set.without_geometry)


class WORKFACE_OT_open_ifc(bpy.types.Operator, ImportHelper):
    """Open an IFC file and import its elements (with Bonsai: read Workface tags from Bonsai's model)"""

    bl_idname = "workface.open_ifc"
    bl_label = "Open IFC"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".ifc"
    filter_glob: StringProperty(default="*.ifc", options={"HIDDEN"})

    def invoke(self, context, event):
        if bonsai_bridge.is_bonsai_enabled():
            return self.execute(context)
        return ImportHelper.invoke(self, context, event)

    def execute(self, context):
        try:
            count, without_geometry = open_model(context, self.filepath)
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
        if context.scene.workface.ifc_path and not self.filepath:
            self.filepath = bpy.path.abspath(context.scene.workface.ifc_path)
        return ExportHelper.invoke(self, context, event)

    def execute(self, context):
        scene = context.scene
        path = self.filepath or bpy.path.abspath(scene.workface.ifc_path)
        try:
            model = model_session.require_model(scene)
            model_session.sync_model_from_objects(scene)
            model_io.save_ifc_atomic(model, path, backup=self.keep_backup)
        except (WorkfaceError, OSError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        if not bonsai_bridge.is_bonsai_enabled():
            scene.workface.ifc_path = path
            model_session.set_model(model, bpy.path.abspath(path))
        self.report({"INFO"}, f"saved {path}")
        return {"FINISHED"}


CLASSES = (WORKFACE_OT_open_ifc, WORKFACE_OT_save_ifc)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
