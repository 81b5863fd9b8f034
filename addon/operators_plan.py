"""Plan panel operators: tag selected elements, select a step, colour, derive and write the plan.

Each gathers its input from the panel and calls ``tagging``, ``step_view``, ``coloring`` or
``plan_derivation`` with the session's model (``model_session.current()``).
"""

import bpy
from bpy.props import EnumProperty, IntProperty

from workface.errors import WorkfaceError

from . import coloring, legend, model_session, plan_derivation, polls, step_list, step_view, tagging
from .properties import NO_MATERIAL, PLAN_SOURCES


def _path_or_none(path: str) -> str | None:
    return bpy.path.abspath(path) if path else None


class WORKFACE_OT_set_step(bpy.types.Operator):
    """Tag the selected elements with the step (or with the step after the highest in use)"""

    bl_idname = "workface.set_step"
    bl_label = "Set Step"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.selected_elements(context))

    def execute(self, context):
        props = context.scene.workface
        try:
            count, step = tagging.tag_selected_with_step(model_session.current(), context.scene,
                                                         context.selected_objects,
                                                         None if props.use_next_step else props.step_value)
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        step_list.refresh(model_session.current(), context.scene)
        self.report({"INFO"}, f"{count} elements tagged with step {step}")
        return {"FINISHED"}


class WORKFACE_OT_set_material(bpy.types.Operator):
    """Associate the selected elements with the chosen IFC material (or the new name, if one is typed)"""

    bl_idname = "workface.set_material"
    bl_label = "Set Material"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        props = context.scene.workface
        missing = polls.selected_elements(context)
        if missing is None and not props.new_material.strip() and props.material_choice == NO_MATERIAL:
            missing = "type the name of a new material"
        return polls.needs(cls, missing)

    def execute(self, context):
        props = context.scene.workface
        name = props.new_material.strip() or props.material_choice
        try:
            count = tagging.tag_selected_with_material(model_session.current(), context.scene,
                                                       context.selected_objects, name)
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        props.new_material = ""
        step_list.refresh(model_session.current(), context.scene)
        self.report({"INFO"}, f"{count} elements are now {name}")
        return {"FINISHED"}


class WORKFACE_OT_select_step(bpy.types.Operator):
    """Select the elements of a plan step"""

    bl_idname = "workface.select_step"
    bl_label = "Select Step"
    bl_options = {"REGISTER", "UNDO"}

    step: IntProperty(name="Step", min=0, description="0 selects the untagged elements")

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.elements(context))

    def execute(self, context):
        count = step_view.select_step(model_session.current(), context.scene, context.view_layer, self.step)
        self.report({"INFO"}, f"{count} elements in step {self.step}")
        return {"FINISHED"}


class WORKFACE_OT_color_by_step(bpy.types.Operator):
    """Colour elements by plan step (blue first, red last); untagged ones magenta"""

    bl_idname = "workface.color_by_step"
    bl_label = "By Step"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.tagged_elements(context))

    def execute(self, context):
        untagged = coloring.color_by_step(model_session.current().element_objects(context.scene))
        coloring.use_object_colors(context.scene)
        legend.show(context.scene, legend.BY_STEP)
        if untagged:
            self.report({"WARNING"}, f"{untagged} elements have no step (magenta)")
        return {"FINISHED"}


class WORKFACE_OT_highlight_untagged(bpy.types.Operator):
    """Colour untagged elements magenta, tagged ones grey"""

    bl_idname = "workface.highlight_untagged"
    bl_label = "Untagged"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.elements(context))

    def execute(self, context):
        untagged = coloring.highlight_untagged(model_session.current().element_objects(context.scene))
        coloring.use_object_colors(context.scene)
        legend.show(context.scene, legend.UNTAGGED)
        self.report({"INFO"}, f"{untagged} untagged elements")
        return {"FINISHED"}


class WORKFACE_OT_derive_plan(bpy.types.Operator):
    """Tag every element with a step derived from the work schedule, an MS Project file or the geometry"""

    bl_idname = "workface.derive_plan"
    bl_label = "Derive Plan"
    bl_options = {"REGISTER", "UNDO"}

    source: EnumProperty(name="Source", items=PLAN_SOURCES, default="GEOMETRY")

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.elements(context))

    def invoke(self, context, event):
        self.source = context.scene.workface.plan_source
        return self.execute(context)

    def execute(self, context):
        scene = context.scene
        try:
            props = scene.workface
            tagged, step_count = plan_derivation.derive_plan(
                model_session.current(), scene, self.source, _path_or_none(props.msproject_path),
                _path_or_none(props.msproject_map_path),
            )
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        step_list.refresh(model_session.current(), scene)
        self.report({"INFO"}, f"{tagged} elements tagged in {step_count} steps")
        return {"FINISHED"}


class WORKFACE_OT_write_work_schedule(bpy.types.Operator):
    """Write the plan into the IFC as an IfcWorkSchedule (one task per step), for Bonsai and other 4D tools"""

    bl_idname = "workface.write_work_schedule"
    bl_label = "Write Work Schedule"

    @classmethod
    def poll(cls, context):
        return polls.needs(cls, polls.tagged_elements(context))

    def execute(self, context):
        try:
            step_count = plan_derivation.write_schedule(model_session.current(), context.scene)
        except WorkfaceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        self.report({"INFO"}, f"work schedule with {step_count} tasks written (save the IFC to keep it)")
        return {"FINISHED"}


CLASSES = (
    WORKFACE_OT_set_step,
    WORKFACE_OT_set_material,
    WORKFACE_OT_select_step,
    WORKFACE_OT_color_by_step,
    WORKFACE_OT_highlight_untagged,
    WORKFACE_OT_derive_plan,
    WORKFACE_OT_write_work_schedule,
)
