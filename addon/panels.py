"""The Workface tab of the 3D View sidebar: Model, Plan, Photos, Detect (with its parameters).

The panels only draw: the counts come from ``tagging.summarize``, the element objects from the
session's model (``model_session.current()``), the job's stage from ``background_job``.
"""

import bpy

from . import background_job, model_session, results, tagging

CATEGORY = "Workface"
MAX_LISTED_STEPS = 30


class _WorkfacePanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = CATEGORY


def _draw_job_status(layout, props) -> bool:
    """The running job's stage, or the last job's error; True while a job runs."""
    if background_job.is_running():
        fraction, stage = background_job.current_stage()
        layout.label(text=f"{stage} ({100 * fraction:.0f} %)", icon="SORTTIME")
        layout.operator("workface.cancel_job", icon="CANCEL")
        return True
    if props.stage.startswith("error"):
        row = layout.row()
        row.alert = True
        row.label(text=props.stage, icon="ERROR")
    return False


class WORKFACE_PT_model(_WorkfacePanel, bpy.types.Panel):
    bl_label = "Model"
    bl_idname = "WORKFACE_PT_model"

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        ifc = model_session.current()
        if ifc.owns_objects:
            layout.prop(props, "ifc_path")
            layout.operator("workface.open_ifc", icon="IMPORT")
        else:
            layout.label(text="Working on Bonsai's IFC", icon="LINKED")
            layout.operator("workface.open_ifc", text="Read Tags from Bonsai", icon="FILE_REFRESH")
        objects = ifc.element_objects(context.scene)
        if not objects:
            layout.label(text="No IFC elements in the scene")
            return
        summary = tagging.summarize(objects)
        box = layout.box()
        box.label(text=f"{len(objects)} elements, {len(summary.by_step)} steps")
        for material, count in sorted(summary.by_material.items()):
            box.label(text=f"{material}: {count}", icon="MATERIAL")
        if summary.untagged:
            box.label(text=f"{summary.untagged} without a step", icon="ERROR")
        layout.operator("workface.save_ifc", icon="FILE_TICK")


class WORKFACE_PT_plan(_WorkfacePanel, bpy.types.Panel):
    bl_label = "Plan"
    bl_idname = "WORKFACE_PT_plan"

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        objects = model_session.current().element_objects(context.scene)

        col = layout.column(align=True)
        col.label(text="Tag selected elements")
        row = col.row(align=True)
        row.prop(props, "material_choice", text="")
        row.prop(props, "new_material", text="")
        col.operator("workface.set_material", icon="MATERIAL")
        row = col.row(align=True)
        sub = row.row(align=True)
        sub.enabled = not props.use_next_step
        sub.prop(props, "step_value")
        row.prop(props, "use_next_step", toggle=True)
        col.operator("workface.set_step", icon="SORTSIZE")

        summary = tagging.summarize(objects)
        box = layout.box()
        box.label(text="Steps")
        for step in sorted(summary.by_step)[:MAX_LISTED_STEPS]:
            row = box.row()
            row.label(text=f"{step}: {summary.by_step[step]}  ({summary.materials_line(step)})")
            row.operator("workface.select_step", text="", icon="RESTRICT_SELECT_OFF").step = step
        if len(summary.by_step) > MAX_LISTED_STEPS:
            box.label(text=f"... {len(summary.by_step) - MAX_LISTED_STEPS} more steps")
        if summary.untagged:
            row = box.row()
            row.alert = True
            row.label(text=f"Untagged: {summary.untagged}", icon="ERROR")
            row.operator("workface.select_step", text="", icon="RESTRICT_SELECT_OFF").step = 0

        row = layout.row(align=True)
        row.prop(props, "use_built_through", text="")
        sub = row.row(align=True)
        sub.enabled = props.use_built_through
        sub.prop(props, "built_through", slider=True)
        row = layout.row(align=True)
        row.operator("workface.color_by_step", icon="COLOR")
        row.operator("workface.highlight_untagged", icon="ERROR")

        box = layout.box()
        box.label(text="Derive plan")
        box.prop(props, "plan_source")
        if props.plan_source == "MS_PROJECT":
            box.prop(props, "msproject_path")
            box.prop(props, "msproject_map_path")
        box.operator("workface.derive_plan", icon="SEQ_STRIP_DUPLICATE")
        box.operator("workface.write_work_schedule", icon="TIME")


class WORKFACE_PT_photos(_WorkfacePanel, bpy.types.Panel):
    bl_label = "Photos"
    bl_idname = "WORKFACE_PT_photos"

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        layout.prop(props, "photos_dir")
        layout.prop(props, "cameras_path")
        layout.operator("workface.import_photos", icon="OUTLINER_OB_CAMERA")

        box = layout.box()
        box.label(text="Simulate site photos")
        box.prop(props, "simulate_step")
        box.prop(props, "use_selected_cameras")
        if not props.use_selected_cameras:
            box.prop(props, "rig_preset")
        box.prop(props, "render_preset")
        box.prop(props, "simulate_dir")
        if not _draw_job_status(box, props):
            box.operator("workface.render_photos", icon="RENDER_STILL")


class WORKFACE_PT_detect(_WorkfacePanel, bpy.types.Panel):
    bl_label = "Detect"
    bl_idname = "WORKFACE_PT_detect"

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        layout.prop(props, "report_dir")
        if not _draw_job_status(layout, props):
            layout.operator("workface.run_detection", icon="VIEWZOOM")
        if not props.has_result:
            return
        box = layout.box()
        box.label(text=results.describe_current_step(props.current_step, props.step_count), icon="CHECKMARK")
        if props.deliveries:
            box.label(text="Deliver next:")
            for item in props.deliveries:
                box.label(text=f"{item.count} x {item.material}", icon="PACKAGE")
        box.operator("workface.color_by_probability", icon="COLOR")
        image = bpy.data.images.get(props.board_image) if props.board_image else None
        if image is not None:
            box.label(text=f"Progress board: {image.name}", icon="IMAGE_DATA")
            if image.preview is not None:
                box.template_icon(icon_value=image.preview.icon_id, scale=8.0)


class WORKFACE_PT_detect_parameters(_WorkfacePanel, bpy.types.Panel):
    bl_label = "Parameters"
    bl_idname = "WORKFACE_PT_detect_parameters"
    bl_parent_id = "WORKFACE_PT_detect"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        parameters = context.scene.workface.detection
        layout.use_property_split = True
        for name in ("voxel_size", "density", "threshold", "max_distance", "occlusion_aware", "nearest_surface"):
            layout.prop(parameters, name)


CLASSES = (WORKFACE_PT_model, WORKFACE_PT_plan, WORKFACE_PT_photos, WORKFACE_PT_detect, WORKFACE_PT_detect_parameters)
