"""The add-on's UI lists: ``WORKFACE_UL_steps``, the plan's steps, and ``WORKFACE_UL_tasks``, the task graph's
tasks with their detected state."""

import bpy
from bpy.props import EnumProperty

from workface.core.detection.task_states import TASK_STATES

from . import task_states_view
from .properties import TASK_STATE_ITEMS


class WORKFACE_UL_steps(bpy.types.UIList):
    """Plan steps in order: number and materials with their counts. Filter by step number or material"""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0, flt_flag=0):
        if self.layout_type == "GRID":
            layout.label(text=str(item.step))
            return
        columns = layout.split(factor=0.22)
        columns.label(text=str(item.step))
        # The materials with their counts: "Brick 3, CMU 2" is the step's 5 elements.
        columns.label(text=item.materials)


class WORKFACE_UL_tasks(bpy.types.UIList):
    """Tasks in plan order: state (icon), name and built share; the frontier marked. Filter by name and by state"""

    filter_states: EnumProperty(name="States", items=TASK_STATE_ITEMS, options={"ENUM_FLAG"}, default=set(TASK_STATES),
                                description="Show the tasks in these states")

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0, flt_flag=0):
        state_icon = task_states_view.STATE_ICONS[item.state]
        if self.layout_type == "GRID":
            layout.label(text="", icon=state_icon)
            return
        row = layout.row(align=True)
        columns = row.split(factor=0.6)
        columns.label(text=task_states_view.task_label(item.name, item.identification), icon=state_icon)
        columns.label(text=task_states_view.row_detail(item.evidence, item.built_fraction))
        row.label(text="", icon=task_states_view.FRONTIER_ICON if item.frontier else "BLANK1")

    def draw_filter(self, context, layout):
        # No invert toggle: Blender would invert the state filter with the name filter.
        layout.prop(self, "filter_name", text="")
        layout.row(align=True).prop(self, "filter_states", expand=True, icon_only=True)

    def filter_items(self, context, data, propname):
        items = getattr(data, propname)
        by_name = bpy.types.UI_UL_list.filter_items_by_name(self.filter_name, self.bitflag_filter_item, items, "name")
        named = by_name or [self.bitflag_filter_item] * len(items)
        shown = task_states_view.shown_by_state((item.state for item in items), set(self.filter_states))
        return [flag if keep else 0 for flag, keep in zip(named, shown)], []


CLASSES = (WORKFACE_UL_steps, WORKFACE_UL_tasks)
