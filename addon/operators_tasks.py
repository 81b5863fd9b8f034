"""Tasks panel operators: select a task's elements or those out of sequence, colour by task state, write the
states into the IFC's work schedule.

Each calls ``task_states_view``, ``coloring`` or ``schedule_progress`` with the session's model
(``model_session.current()``).
"""

import datetime

import bpy
from bpy.props import StringProperty

from workface.errors import WorkfaceError

from . import coloring, legend, model_session, polls, schedule_progress, schedule_status, task_states_view


class WORKFACE_OT_select_task_elements(bpy.types.Operator):
    """Select the elements of a task (by default the one chosen in the Tasks list)"""

    bl_idname = "workface.select_task_elements"
    bl_label = "Select Task Elements"
    bl_options = {"REGISTER", "UNDO"}

    task_id: StringProperty(name="Task", description="Task id; empty = the task chosen in the list")

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.tasks(context))

    def execute(self, context):
        props = context.scene.workface
        task_id = self.task_id
        if not task_id:
            task = task_states_view.active_task(props)
            if task is None:
                self.report({"ERROR"}, "choose a task in the list first")
                return {"CANCELLED"}
            task_id = task.id
        count = task_states_view.select_task_elements(model_session.current(), context.scene, context.view_layer,
                                                      task_id)
        self.report({"INFO"}, f"{count} elements in task {task_id}")
        return {"FINISHED"}


class WORKFACE_OT_select_out_of_sequence(bpy.types.Operator):
    """Select the elements detected while a predecessor of their task is not far enough"""

    bl_idname = "workface.select_out_of_sequence"
    bl_label = "Select Out of Sequence"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        count = context.scene.workface.out_of_sequence_count
        return polls.needs(cls, polls.tasks(context) or (None if count else "no element is out of sequence"))

    def execute(self, context):
        count = task_states_view.select_out_of_sequence(model_session.current(), context.scene, context.view_layer)
        self.report({"INFO"}, f"{count} elements out of sequence")
        return {"FINISHED"}


class WORKFACE_OT_color_by_task_state(bpy.types.Operator):
    """Colour elements by task state: green complete, amber in progress, red not started, magenta out of sequence"""

    bl_idname = "workface.color_by_task_state"
    bl_label = "By Task State"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.tasks(context))

    def execute(self, context):
        scene = context.scene
        outside = coloring.color_by_task_state(model_session.current().element_objects(scene),
                                               task_states_view.states_by_task(scene.workface))
        coloring.use_object_colors(scene)
        legend.show(scene, legend.BY_TASK_STATE)
        if outside:
            self.report({"WARNING"}, f"{outside} elements are in no task (dark grey)")
        return {"FINISHED"}


class WORKFACE_OT_color_by_schedule(bpy.types.Operator):
    """Colour elements by their task against its dates on the capture date: red due but not detected, green on
    time, light grey not yet due, blue ahead"""

    bl_idname = "workface.color_by_schedule"
    bl_label = "By Schedule"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        props = context.scene.workface
        missing = polls.tasks(context)
        if missing is None and not any(task.start or task.finish for task in props.tasks):
            missing = "the tasks have no scheduled dates"
        return polls.needs(cls, missing)

    def execute(self, context):
        scene = context.scene
        try:
            date = schedule_progress.capture_date(scene.workface.capture_date, datetime.date.today())
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        status_of_task = schedule_status.statuses(scene.workface.tasks, date)
        coloring.color_by_schedule(model_session.current().element_objects(scene), status_of_task)
        coloring.use_object_colors(scene)
        legend.show(scene, legend.BY_SCHEDULE)
        behind = sum(status == schedule_status.BEHIND for status in status_of_task.values())
        self.report({"INFO"}, f"{behind} tasks due by {date.isoformat()} are not detected complete")
        return {"FINISHED"}


class WORKFACE_OT_write_task_progress(bpy.types.Operator):
    """Write the detected task states into the IFC's work schedule (IfcTaskTime) and save the IFC"""

    bl_idname = "workface.write_task_progress"
    bl_label = "Write Task Progress"

    date: StringProperty(name="Date", description="Capture date, YYYY-MM-DD; empty = today", options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        reason = schedule_progress.unavailable_reason(context.scene.workface)
        if reason is not None:
            cls.poll_message_set(reason)
        return reason is None

    def invoke(self, context, event):
        if not self.date:
            self.date = datetime.date.today().isoformat()
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        try:
            date = schedule_progress.capture_date(self.date, datetime.date.today())
            written, path = schedule_progress.write_task_progress(model_session.current(), context.scene, date)
        except (WorkfaceError, OSError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        self.report({"INFO"}, f"progress of {written} tasks as of {date.isoformat()} saved in {path}")
        return {"FINISHED"}


CLASSES = (
    WORKFACE_OT_select_task_elements,
    WORKFACE_OT_select_out_of_sequence,
    WORKFACE_OT_color_by_task_state,
    WORKFACE_OT_color_by_schedule,
    WORKFACE_OT_write_task_progress,
)
