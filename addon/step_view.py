"""The step slider: show the model as built through step k, hiding later elements."""

from . import model_session


def show_built_through(scene, step: int | None) -> tuple[int, int]:
    """Hide element objects placed after ``step`` (viewport and render); None shows all.

    Untagged elements stay visible: they are not in the plan, and hiding them would hide that.
    Returns (shown, hidden) counts.
    """
    shown = hidden = 0
    for obj in model_session.element_objects(scene):
        hide = step is not None and obj.workface.step > step
        obj.hide_viewport = hide
        obj.hide_render = hide
        hidden += hide
        shown += not hide
    return shown, hidden
