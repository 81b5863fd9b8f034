"""What the colours on the model mean: the legend drawn under the colour buttons.

Each colour operator colours the elements, then calls :func:`show` with its mode; the legend's
rows (a label and the exact colour the elements got) are kept in ``scene.workface.legend``,
because a panel may not write properties while it draws. The colours are ``coloring``'s, so the
legend cannot drift from the model; white means "not visible" on the model, on ``board.png``
and on ``tasks.png`` alike.
"""

from workface.core.detection.task_states import TASK_STATES
from workface.core.io.task_chart import STATE_LABELS

from . import coloring, schedule_status

BY_STEP = "STEP"
UNTAGGED = "UNTAGGED"
BY_PROBABILITY = "PROBABILITY"
BY_TASK_STATE = "TASK_STATE"
BY_SCHEDULE = "SCHEDULE"
TITLES = {BY_STEP: "Colour by step", UNTAGGED: "Untagged highlighted", BY_PROBABILITY: "Colour by probability",
          BY_TASK_STATE: "Colour by task state", BY_SCHEDULE: "Against the schedule"}
#: Steps shown in the by-step legend besides the first and the last.
STEP_SAMPLES = 3


def rows(mode: str, last_step: int = 0) -> list[tuple[str, tuple[float, float, float, float]]]:
    """(label, linear RGBA) rows of the legend of ``mode``; ``last_step`` is the plan's highest step."""
    if mode == BY_STEP:
        return [(f"Step {step}", coloring.step_color(step, last_step)) for step in sampled_steps(last_step)] + [
            ("No step", coloring.UNTAGGED)]
    if mode == UNTAGGED:
        return [("No step", coloring.UNTAGGED), ("Tagged", coloring.TAGGED_DIMMED)]
    if mode == BY_PROBABILITY:
        return [("P = 1 (observed)", coloring.probability_color(1.0)), ("P = 0.5", coloring.probability_color(0.5)),
                ("P = 0 (nothing seen)", coloring.probability_color(0.0)),
                ("Not visible", coloring.probability_color(None))]
    if mode == BY_TASK_STATE:
        return [(STATE_LABELS[state].capitalize(), coloring.task_state_color(state)) for state in TASK_STATES] + [
            ("Out of sequence", coloring.OUT_OF_SEQUENCE), ("In no task", coloring.NO_TASK)]
    if mode == BY_SCHEDULE:
        return [(schedule_status.LABELS[status], coloring.schedule_color(status))
                for status in schedule_status.STATUSES] + [("In no task", coloring.NO_TASK)]
    raise ValueError(f"unknown colour mode {mode!r}")


def sampled_steps(last_step: int) -> list[int]:
    """The first and last step and up to ``STEP_SAMPLES`` evenly spaced between them."""
    if last_step <= 0:
        return []
    count = min(last_step, STEP_SAMPLES + 2)
    return sorted({round(1 + index * (last_step - 1) / max(count - 1, 1)) for index in range(count)})


def show(scene, mode: str) -> None:
    """Keep the legend of ``mode`` in the scene, for the panels to draw."""
    props = scene.workface
    props.color_mode = mode
    props.legend.clear()
    for label, color in rows(mode, max((item.step for item in props.steps), default=0)):
        item = props.legend.add()
        item.name, item.color = label, color
