"""The model seen by plan step: a step's elements selected, or the model as built through step k; and
selecting exactly a set of elements, as the step, task and delivery lists do."""

from . import tagging


def select_step(ifc, scene, view_layer, step: int) -> int:
    """Select exactly the element objects of ``step`` (0: the untagged ones), one of them active; return how many."""
    return select_only(view_layer, list(tagging.objects_of_step(ifc, scene, step)))


def select_only(view_layer, objects: list) -> int:
    """Select exactly ``objects``, the first one active; return how many."""
    members = set(objects)
    for obj in view_layer.objects:
        obj.select_set(obj in members)
    if objects:
        view_layer.objects.active = objects[0]
    return len(objects)


def select_global_ids(ifc, scene, view_layer, global_ids) -> int:
    """Select exactly the element objects with these GlobalIds; return how many."""
    by_id = ifc.objects_by_global_id(scene)
    return select_only(view_layer, [by_id[global_id] for global_id in global_ids if global_id in by_id])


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
