"""The Workface tab of the 3D View sidebar: Model, Plan, Photos, Detect and Results, each with folding sub-panels.

The panels only draw: the counts come from ``tagging.summarize``, the step list and legend from
the scene's properties (``step_list``, ``legend``), the task states from ``task_states_view``, the
element objects from the session's model (``model_session.current()``), a job's stage from
``background_job``. Each job shows in its own panel: a detection under Detect, a render under
Simulate; the other panel says only that a job runs. Labels are short, or wrapped, so that they
fit Blender's default sidebar width.
"""

import datetime

import bpy

from workface.core.io.task_chart import STATE_LABELS
from workface.errors import WorkfaceError

from . import (
    background_job,
    legend,
    model_check_view,
    model_session,
    photos,
    results,
    schedule_progress,
    schedule_status,
    tagging,
    task_states_view,
)
from .wrapped_labels import draw_wrapped

CATEGORY = "Workface"
STEP_ROWS = 8


class _WorkfacePanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = CATEGORY


def _draw_job(layout, props, kind: str, operator: str, icon: str) -> None:
    """The job of ``kind`` with its stage and Cancel while it runs, else its button and the last outcome."""
    if background_job.is_running(kind):
        fraction, stage = background_job.current_stage()
        draw_wrapped(layout, f"{stage} ({100 * fraction:.0f} %)", icon="SORTTIME")
        layout.operator("workface.cancel_job", icon="CANCEL")
        return
    if background_job.is_running():
        layout.label(text="Another job runs", icon="SORTTIME")
    layout.operator(operator, icon=icon)
    _draw_outcome(layout, props, kind)


def _draw_outcome(layout, props, kind: str) -> None:
    """The last job's error or cancel, under the panel of its kind."""
    if props.stage_kind != kind:
        return
    if props.stage.startswith("error"):
        column = layout.column(align=True)
        column.alert = True
        draw_wrapped(column, props.stage, icon="ERROR")
    elif props.stage.startswith("cancelled"):
        draw_wrapped(layout, props.stage, icon="CANCEL")


def _draw_legend(layout, props) -> None:
    """The rows of the colour legend: the exact colour of each kind of element, and what it means."""
    if not props.legend:
        return
    box = layout.box()
    box.label(text=legend.TITLES.get(props.color_mode, "Colours"), icon="COLOR")
    column = box.column(align=True)
    for item in props.legend:
        row = column.split(factor=0.25, align=True)
        row.prop(item, "color", text="")
        row.label(text=item.name)


def _draw_step_task(layout, item) -> None:
    """The chosen step's task and dates, when the schedule has them."""
    if not item.task_name:
        return
    column = layout.column(align=True)
    draw_wrapped(column, f"Step {item.step}: {item.task_name}", icon="TIME")
    if item.start or item.finish:
        column.label(text=f"{item.start or '?'} to {item.finish or '?'}", icon="BLANK1")


def _draw_look_ahead(layout, props) -> None:
    """The steps from the current one on, with their materials, each selectable."""
    box = layout.box()
    box.prop(props, "look_ahead")
    coming = [item for item in props.steps if props.current_step <= item.step < props.current_step + props.look_ahead]
    for item in coming:
        row = box.row()
        row.label(text=f"{item.step}: {item.materials}")
        row.operator("workface.select_step", text="", icon="RESTRICT_SELECT_OFF").step = item.step
    if not coming:
        box.label(text="No steps left")


def _draw_schedule(layout, props) -> None:
    """The tasks against their dates on the capture date: how many are behind, on time, not yet due, ahead."""
    if not any(task.start or task.finish for task in props.tasks):
        return
    box = layout.box()
    box.label(text="Against the schedule", icon="TIME")
    box.prop(props, "capture_date")
    try:
        date = schedule_progress.capture_date(props.capture_date, datetime.date.today())
    except WorkfaceError as error:
        draw_wrapped(box, str(error), icon="ERROR")
        return
    column = box.column(align=True)
    for status, count in schedule_status.counts(schedule_status.statuses(props.tasks, date).values()).items():
        if count:
            column.label(text=f"{count} {schedule_status.LABELS[status].lower()}")
    box.operator("workface.color_by_schedule", icon="COLOR")


class WORKFACE_PT_model(_WorkfacePanel, bpy.types.Panel):
    bl_label = "Model"
    bl_idname = "WORKFACE_PT_model"

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        ifc = model_session.current()
        if ifc.owns_objects:
            layout.prop(props, "ifc_path", text="")
            layout.operator("workface.open_ifc", icon="IMPORT")
        else:
            layout.label(text="Bonsai's IFC", icon="LINKED")
            layout.operator("workface.open_ifc", text="Read Tags", icon="FILE_REFRESH")
        objects = ifc.element_objects(context.scene)
        if not objects:
            layout.label(text="No IFC elements yet", icon="INFO")
            return
        summary = tagging.summarize(objects)
        box = layout.box()
        box.label(text=f"{len(objects)} elements, {len(summary.by_step)} steps")
        for material, count in sorted(summary.by_material.items()):
            box.label(text=f"{material}: {count}", icon="MATERIAL")
        if summary.untagged:
            box.label(text=f"{summary.untagged} without a step", icon="ERROR")
        layout.operator("workface.save_ifc", icon="FILE_TICK")


class WORKFACE_PT_model_check(_WorkfacePanel, bpy.types.Panel):
    """The IDS check of what detection needs: each specification passed, or how many elements fail it."""

    bl_label = "Check"
    bl_idname = "WORKFACE_PT_model_check"
    bl_parent_id = "WORKFACE_PT_model"

    @classmethod
    def poll(cls, context):
        return bool(model_session.current().element_objects(context.scene))

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        layout.operator("workface.check_model", icon="VIEWZOOM")
        if not props.model_checked:
            return
        failing = [item for item in props.model_check if item.failure_count]
        draw_wrapped(layout, f"The model {model_check_view.verdict(context.scene)}",
                     icon="ERROR" if failing else "CHECKMARK")
        if model_check_view.is_stale(model_session.current(), context.scene):
            draw_wrapped(layout, "The tags changed since: check again", icon="INFO")
        for item in props.model_check:
            column = layout.column(align=True)
            if not item.failure_count:
                draw_wrapped(column, f"{item.name}: {item.applicable}", icon="CHECKMARK")
                continue
            column.alert = True
            draw_wrapped(column, item.name, icon="ERROR")
            row = column.row()
            row.label(text=f"{item.failure_count} of {item.applicable} fail", icon="BLANK1")
            select = row.operator("workface.select_check_failures", text="", icon="RESTRICT_SELECT_OFF")
            select.specification = item.name
        for item in failing:
            draw_wrapped(layout, f"{item.name}: {item.instructions or item.reason}", icon="INFO")
        if failing:
            layout.operator("workface.select_check_failures", icon="RESTRICT_SELECT_OFF").specification = ""


class WORKFACE_PT_plan(_WorkfacePanel, bpy.types.Panel):
    """Tagging the selection, and colouring by step."""

    bl_label = "Plan"
    bl_idname = "WORKFACE_PT_plan"

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        if not model_session.current().element_objects(context.scene):
            layout.label(text="Open an IFC first", icon="INFO")
            return
        col = layout.column(align=True)
        col.label(text="Tag the selection")
        col.prop(props, "material_choice", text="")
        col.prop(props, "new_material", text="", icon="ADD")
        col.operator("workface.set_material", icon="MATERIAL")
        row = col.row(align=True)
        sub = row.row(align=True)
        sub.enabled = not props.use_next_step
        sub.prop(props, "step_value")
        row.prop(props, "use_next_step", text="Next", toggle=True)
        col.operator("workface.set_step", icon="SORTSIZE")

        row = layout.row(align=True)
        row.prop(props, "use_built_through", text="")
        sub = row.row(align=True)
        sub.enabled = props.use_built_through
        sub.prop(props, "built_through", text="Built to", slider=True)
        layout.label(text="Colour")
        row = layout.row(align=True)
        row.operator("workface.color_by_step", icon="COLOR")
        row.operator("workface.highlight_untagged", icon="ERROR")
        if props.color_mode in (legend.BY_STEP, legend.UNTAGGED):
            _draw_legend(layout, props)


class WORKFACE_PT_plan_steps(_WorkfacePanel, bpy.types.Panel):
    """Every step of the plan in a scrolling, filterable list; choosing one selects its elements."""

    bl_label = "Steps"
    bl_idname = "WORKFACE_PT_plan_steps"
    bl_parent_id = "WORKFACE_PT_plan"

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        layout.label(text=f"{len(props.steps)} steps")
        layout.template_list("WORKFACE_UL_steps", "", props, "steps", props, "active_step_index", rows=STEP_ROWS)
        if 0 <= props.active_step_index < len(props.steps):
            _draw_step_task(layout, props.steps[props.active_step_index])
        if props.untagged_count:
            row = layout.row()
            row.alert = True
            row.label(text=f"Untagged: {props.untagged_count}", icon="ERROR")
            row.operator("workface.select_step", text="", icon="RESTRICT_SELECT_OFF").step = 0


class WORKFACE_PT_plan_derive(_WorkfacePanel, bpy.types.Panel):
    bl_label = "Derive Plan"
    bl_idname = "WORKFACE_PT_plan_derive"
    bl_parent_id = "WORKFACE_PT_plan"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        layout.prop(props, "plan_source", text="")
        if props.plan_source == "MS_PROJECT":
            layout.prop(props, "msproject_path", text="XML")
            layout.prop(props, "msproject_map_path", text="CSV")
        layout.operator("workface.derive_plan", icon="SEQ_STRIP_DUPLICATE")
        layout.operator("workface.write_work_schedule", icon="TIME")


class WORKFACE_PT_photos(_WorkfacePanel, bpy.types.Panel):
    bl_label = "Photos"
    bl_idname = "WORKFACE_PT_photos"

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        layout.label(text="Photos folder")
        layout.prop(props, "photos_dir", text="")
        layout.label(text="Cameras (empty: in the folder)")
        layout.prop(props, "cameras_path", text="")
        layout.operator("workface.import_photos", icon="OUTLINER_OB_CAMERA")
        if photos.photo_objects(context.scene):
            layout.label(text="Check the alignment")
            layout.row(align=True).prop(props, "model_view", expand=True)
            layout.prop(props, "photo_in_front")


class WORKFACE_PT_photos_simulate(_WorkfacePanel, bpy.types.Panel):
    bl_label = "Simulate Photos"
    bl_idname = "WORKFACE_PT_photos_simulate"
    bl_parent_id = "WORKFACE_PT_photos"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        layout.prop(props, "simulate_step", text="Built to")
        layout.prop(props, "use_selected_cameras", text="Selected cameras")
        if not props.use_selected_cameras:
            layout.prop(props, "rig_preset", text="Rig")
        layout.prop(props, "render_preset", text="Camera")
        layout.prop(props, "simulate_dir", text="")
        _draw_job(layout, props, background_job.RENDER, "workface.render_photos", "RENDER_STILL")


class WORKFACE_PT_detect(_WorkfacePanel, bpy.types.Panel):
    bl_label = "Detect"
    bl_idname = "WORKFACE_PT_detect"

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        layout.label(text="Report folder")
        layout.prop(props, "report_dir", text="")
        layout.prop(props.detection, "write_bcf")
        _draw_job(layout, props, background_job.DETECT, "workface.run_detection", "VIEWZOOM")


class WORKFACE_PT_detect_parameters(_WorkfacePanel, bpy.types.Panel):
    bl_label = "Parameters"
    bl_idname = "WORKFACE_PT_detect_parameters"
    bl_parent_id = "WORKFACE_PT_detect"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        parameters = context.scene.workface.detection
        layout.use_property_split = True
        for name in ("voxel_size", "density", "threshold", "max_distance", "distance_from_cameras", "occlusion_aware",
                     "nearest_surface"):
            layout.prop(parameters, name)


class WORKFACE_PT_results(_WorkfacePanel, bpy.types.Panel):
    """The last detection: the current step, what to deliver, the colours and their legend, the board."""

    bl_label = "Results"
    bl_idname = "WORKFACE_PT_results"

    @classmethod
    def poll(cls, context):
        return context.scene.workface.has_result

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        layout.label(text=results.describe_current_step(props.current_step, props.step_count), icon="CHECKMARK")
        if props.deliveries:
            box = layout.box()
            box.label(text="Deliver next")
            for item in props.deliveries:
                row = box.row()
                row.label(text=f"{item.count} x {item.material}", icon="PACKAGE")
                row.operator("workface.select_delivery", text="", icon="RESTRICT_SELECT_OFF").material = item.material
        _draw_look_ahead(layout, props)
        if props.bcf_path:
            count = props.bcf_topic_count
            draw_wrapped(layout, f"{count} BCF topic{'' if count == 1 else 's'} written: {props.bcf_path}",
                         icon="FILE_TEXT")
        layout.label(text="Colour")
        row = layout.row(align=True)
        row.operator("workface.color_by_probability", icon="COLOR")
        if props.tasks:
            row.operator("workface.color_by_task_state", icon="COLOR")
        if props.color_mode in (legend.BY_PROBABILITY, legend.BY_TASK_STATE, legend.BY_SCHEDULE):
            _draw_legend(layout, props)


class WORKFACE_PT_results_board(_WorkfacePanel, bpy.types.Panel):
    bl_label = "Progress Board"
    bl_idname = "WORKFACE_PT_results_board"
    bl_parent_id = "WORKFACE_PT_results"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        props = context.scene.workface
        return bool(props.board_image) and bpy.data.images.get(props.board_image) is not None

    def draw(self, context):
        layout = self.layout
        image = bpy.data.images[context.scene.workface.board_image]
        draw_wrapped(layout, "White: not visible, grey: not yet placed", icon="INFO")
        if image.preview is not None:
            layout.template_icon(icon_value=image.preview.icon_id, scale=10.0)
        layout.operator("workface.show_board", icon="IMAGE_DATA")


class WORKFACE_PT_tasks(_WorkfacePanel, bpy.types.Panel):
    bl_label = "Tasks"
    bl_idname = "WORKFACE_PT_tasks"
    bl_parent_id = "WORKFACE_PT_results"

    @classmethod
    def poll(cls, context):
        props = context.scene.workface
        return props.has_result and len(props.tasks) > 0

    def draw(self, context):
        layout = self.layout
        props = context.scene.workface
        source = "schedule" if props.task_graph_source == task_states_view.SCHEDULE else "plan steps"
        layout.label(text=f"{len(props.tasks)} tasks ({source})")
        counts = task_states_view.state_counts(item.state for item in props.tasks)
        column = layout.column(align=True)
        for state, count in counts.items():
            column.label(text=f"{count} {STATE_LABELS[state]}", icon=task_states_view.STATE_ICONS[state])
        layout.template_list("WORKFACE_UL_tasks", "", props, "tasks", props, "active_task_index", rows=6)
        layout.label(text="Next to work on", icon=task_states_view.FRONTIER_ICON)
        layout.operator("workface.select_task_elements", text="Select Task", icon="RESTRICT_SELECT_OFF")

        row = layout.row()
        row.alert = props.out_of_sequence_count > 0
        row.label(text=f"{props.out_of_sequence_count} out of sequence")
        row.operator("workface.select_out_of_sequence", text="", icon="RESTRICT_SELECT_OFF")

        _draw_schedule(layout, props)
        layout.operator("workface.write_task_progress", icon="TIME")
        reason = schedule_progress.unavailable_reason(props)
        if reason is not None:
            draw_wrapped(layout, reason, icon="INFO")


CLASSES = (
    WORKFACE_PT_model,
    WORKFACE_PT_model_check,
    WORKFACE_PT_plan,
    WORKFACE_PT_plan_steps,
    WORKFACE_PT_plan_derive,
    WORKFACE_PT_photos,
    WORKFACE_PT_photos_simulate,
    WORKFACE_PT_detect,
    WORKFACE_PT_detect_parameters,
    WORKFACE_PT_results,
    WORKFACE_PT_results_board,
    WORKFACE_PT_tasks,
)
