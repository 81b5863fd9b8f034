"""Colours for elements: by detected probability, by plan step, by task state, by schedule status, untagged
highlighted.

Colours go into each object's ``color`` and the 3D views (and the Workbench render) are switched
to the Object colour mode, so they show without touching the elements' materials.
"""

import colorsys
import math

import bpy

from workface.core.detection.task_states import NOT_VISIBLE as TASK_NOT_VISIBLE
from workface.core.io.report import RAMP_COLORS
from workface.core.io.task_chart import STATE_COLORS

from . import schedule_status

#: White, as board.png and tasks.png draw what no camera saw (their light grey is "not yet placed").
NOT_VISIBLE = (1.0, 1.0, 1.0, 1.0)
UNTAGGED = (1.0, 0.0, 1.0, 1.0)
TAGGED_DIMMED = (0.8, 0.8, 0.8, 1.0)
OUT_OF_SEQUENCE = (1.0, 0.0, 1.0, 1.0)
TASK_NOT_SEEN = NOT_VISIBLE
#: Elements that no task of the task graph builds (a schedule that leaves some out).
NO_TASK = (0.25, 0.25, 0.25, 1.0)

# The paper's ramp, red (nothing observed) through yellow to green (fully observed), with the
# colours of the report's board.png, so that the model and the board read alike.
_RAMP = tuple(zip((0.0, 0.5, 1.0), RAMP_COLORS))


def linear_from_srgb(srgb: tuple[float, ...]) -> tuple[float, ...]:
    """Linear RGB of display (sRGB) values: ``Object.color`` is linear, the ramp is given as displayed."""
    return tuple(c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in srgb)


def probability_color(probability: float | None) -> tuple[float, float, float, float]:
    """Linear RGBA for a probability in [0, 1]; white for None or NaN (the element was not visible).

    Interpolated in display space, as the board's colour map is, so a cell of board.png and
    its element in the render show the same colour.
    """
    if probability is None or math.isnan(probability) or probability < 0:
        return NOT_VISIBLE
    p = min(max(probability, 0.0), 1.0)
    for (p0, c0), (p1, c1) in zip(_RAMP, _RAMP[1:]):
        if p <= p1:
            t = (p - p0) / (p1 - p0)
            return linear_from_srgb(tuple(a + (b - a) * t for a, b in zip(c0, c1))) + (1.0,)
    return linear_from_srgb(_RAMP[-1][1]) + (1.0,)


def task_state_color(state: str | None, out_of_sequence: bool = False) -> tuple[float, float, float, float]:
    """Linear RGBA for a task state: tasks.png's green, amber, red and white (not visible).

    An element detected out of sequence is magenta, whatever its task's state; ``None`` (an
    element in no task) dark grey.
    """
    if out_of_sequence:
        return OUT_OF_SEQUENCE
    if state is None:
        return NO_TASK
    if state == TASK_NOT_VISIBLE:
        return TASK_NOT_SEEN
    return linear_from_srgb(STATE_COLORS[state]) + (1.0,)


def step_color(step: int, last_step: int) -> tuple[float, float, float, float]:
    """Linear RGBA for plan step ``step`` of 1..``last_step``: hues from blue (first) to red (last)."""
    t = 0.0 if last_step <= 1 else (step - 1) / (last_step - 1)
    return linear_from_srgb(colorsys.hsv_to_rgb(0.66 * (1.0 - t), 0.8, 0.9)) + (1.0,)


def use_object_colors(scene) -> None:
    """Show object colours in every 3D view and in the scene's Workbench render."""
    scene.display.shading.color_type = "OBJECT"
    screens = bpy.data.screens if bpy.data.screens else ()
    for screen in screens:
        for area in screen.areas:
            for space in area.spaces:
                if space.type == "VIEW_3D":
                    if space.shading.type not in {"SOLID", "WIREFRAME"}:
                        space.shading.type = "SOLID"
                    space.shading.color_type = "OBJECT"


def color_by_probability(objects) -> None:
    """Colour each object from its ``workface.probability`` (negative = not visible)."""
    for obj in objects:
        obj.color = probability_color(obj.workface.probability)


def color_by_task_state(objects, state_of_task: dict[str, str]) -> int:
    """Colour each object by the state of its task (``workface.task_id``); return how many are in no task."""
    outside = 0
    for obj in objects:
        state = state_of_task.get(obj.workface.task_id)
        obj.color = task_state_color(state, obj.workface.out_of_sequence)
        outside += state is None
    return outside


def color_by_schedule(objects, status_of_task: dict[str, str]) -> int:
    """Colour each object by its task's schedule status (``schedule_status``); return how many are in no task."""
    outside = 0
    for obj in objects:
        status = status_of_task.get(obj.workface.task_id)
        obj.color = schedule_color(status) if status is not None else NO_TASK
        outside += status is None
    return outside


def schedule_color(status: str) -> tuple[float, float, float, float]:
    """Linear RGBA for a schedule status (``schedule_status.STATUSES``)."""
    return linear_from_srgb(schedule_status.COLORS[status]) + (1.0,)


def color_by_step(objects) -> int:
    """Colour tagged objects by step and untagged ones magenta; return the number untagged."""
    last = max((o.workface.step for o in objects), default=0)
    untagged = 0
    for obj in objects:
        if obj.workface.step:
            obj.color = step_color(obj.workface.step, last)
        else:
            obj.color = UNTAGGED
            untagged += 1
    return untagged


def highlight_untagged(objects) -> int:
    """Colour untagged objects magenta and tagged ones light grey; return the number untagged."""
    untagged = 0
    for obj in objects:
        if obj.workface.step:
            obj.color = TAGGED_DIMMED
        else:
            obj.color = UNTAGGED
            untagged += 1
    return untagged
