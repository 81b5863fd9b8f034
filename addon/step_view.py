"""The model seen by plan step: a step's elements selected, or the model as built through step k."""

from . import tagging


def select_step(ifc, scene, view_layer, step: int) -> int:
    """Select exactly the element objects of ``step`` (0: the untagged ones), one of them active; return how many."""
    members = set(tagging.objects_of_step(ifc, scene, step))
    for obj in view_layer.objects:
        obj.select_set(obj in members)
    if members:
        view_layer.objects.active = next(iter(members))
    return len(members)


def show_built_through(ifc, scene, step: int | None) -> tuple[int, int]:
    """Hide element objects placed after ``step`` (viewport and render); None shows all.

    Untagged elements stay visible: they are not in the plan, and hiding them would hide that.
    Returns (shown, hidden) counts.
    """
    shown = hidden = 0
    for obj in ifc.element_objects(scene):
        hide = step is not None and obj.workface.step > step
        obj.hide_viewport = hide
        obj.hide_render = hide
        hidden += hide
        shown += not hide
    return shown, hidden
