"""The Workface tab of the 3D View sidebar: Model, Plan, Photos, Detect (with its parameters and tasks).

The panels only draw: the counts come from ``tagging.summarize`` and ``task_states_view``, the
element objects from the session's model (``model_session.current()``), the job's stage from
``background_job``.
"""

import textwrap

import bpy

from workface.core.io.task_chart import STATE_LABELS

from . import background_job, model_session, results, schedule_progress, tagging, task_states_view

CATEGORY = "Workface"
MAX_LISTED_STEPS = 30
WRAP_CHARACTERS = 26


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


def _draw_wrapped(layout, text: str, icon: str) -> None:
    """``text`` as labels of a few words each: a sidebar label cuts a long line off."""
    for index, line in enumerate(textwrap.wrap(text, WRAP_CHARACTERS)):
        layout.label(text=line, icon=icon if index == 0 else "BLANK1")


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
        colours = box.column(align=True)
        colours.operator("workface.color_by_probability", icon="COLOR")
        if props.tasks:
            colours.operator("workface.color_by_task_state", icon="COLOR")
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


class WORKFACE_PT_tasks(_WorkfacePanel, bpy.types.Panel):
    bl_label = "Tasks"
    bl_idname = "WORKFACE_PT_tasks"
    bl_parent_id = "WORKFACE_PT_detect"

    @classmethod
    def poll(cls, context):
        props = context.scene.workface
        return props.has_result and len(props.tasks) > 0

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        source = "work schedule" if props.task_graph_source == task_states_view.SCHEDULE else "plan steps"
        layout.label(text=f"{len(props.tasks)} tasks ({source})")
        counts = task_states_view.state_counts(item.state for item in props.tasks)
        column = layout.column(align=True)
        for state, count in counts.items():
            column.label(text=f"{count} {STATE_LABELS[state]}", icon=task_states_view.STATE_ICONS[state])
        layout.template_list("WORKFACE_UL_tasks", "", props, "tasks", props, "active_task_index", rows=6)
        layout.label(text="Next to work on", icon=task_states_view.FRONTIER_ICON)
        layout.operator("workface.select_task_elements", icon="RESTRICT_SELECT_OFF")

        row = layout.row()
        row.alert = props.out_of_sequence_count > 0
        row.label(text=f"{props.out_of_sequence_count} out of sequence")
        sub = row.row()
        sub.enabled = props.out_of_sequence_count > 0
        sub.operator("workface.select_out_of_sequence", text="", icon="RESTRICT_SELECT_OFF")

        layout.operator("workface.write_task_progress", icon="TIME")
        reason = schedule_progress.unavailable_reason(props)
        if reason is not None:
            _draw_wrapped(layout.column(align=True), reason, icon="INFO")


CLASSES = (
    WORKFACE_PT_model,
    WORKFACE_PT_plan,
    WORKFACE_PT_photos,
    WORKFACE_PT_detect,
    WORKFACE_PT_detect_parameters,
    WORKFACE_PT_tasks,
)
