"""``tasks.png``: the task graph's as-built state as a Gantt-like chart a planner reads at a glance.

One bar per task, in plan order from the top. With schedule dates on every task the bars run
from each task's scheduled start to its finish and the capture date is a vertical line; without
them each task is one unit wide at its position in the plan order. Colours say the state:
green complete, pale amber in progress (its built share filled dark amber), red not started,
white not visible;
hatched bars are states implied by precedence rather than seen. Frontier tasks are outlined bold.
"""

import datetime
from pathlib import Path

import numpy as np

from workface.core.detection.task_states import COMPLETE, IMPLIED, IN_PROGRESS, NOT_STARTED, NOT_VISIBLE, TaskStates
from workface.core.io.atomic_files import staged_path

TASKS_PNG_NAME = "tasks.png"
STATE_COLORS = {COMPLETE: (0.0, 0.60, 0.0), IN_PROGRESS: (1.0, 0.60, 0.0), NOT_STARTED: (0.80, 0.0, 0.0),
                NOT_VISIBLE: (1.0, 1.0, 1.0)}
#: The unbuilt share of a task in progress.
_IN_PROGRESS_REST = (1.0, 0.88, 0.6)
STATE_LABELS = {COMPLETE: "complete", IN_PROGRESS: "in progress", NOT_STARTED: "not started",
                NOT_VISIBLE: "not visible"}
#: Tasks whose names are written on the chart at most; longer schedules keep every bar, fewer labels.
_MOST_LABELS = 60
#: Characters of a task name on the chart.
_LABEL_LENGTH = 60


def write_task_chart(path: str | Path, states: TaskStates, capture_date: datetime.date | None = None) -> Path:
    """Draw the chart (see the module docstring) as PNG, atomically."""
    figure = task_chart_figure(states, capture_date)
    with staged_path(path) as temporary:
        figure.savefig(temporary, format="png")
    return Path(path)


def task_chart_figure(states: TaskStates, capture_date: datetime.date | None = None):
    """The chart as a matplotlib ``Figure`` on an Agg canvas (no pyplot state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch, Rectangle

    tasks = states.states
    dated = all(state.task.start is not None and state.task.finish is not None for state in tasks)
    starts, widths = _bar_extents(states, dated)
    height = float(np.clip(0.22 * len(tasks), 2.0, 40.0))
    figure = Figure(figsize=(12.0, 1.6 + height), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    frontier = set(states.frontier)
    for row, (state, start, width) in enumerate(zip(tasks, starts, widths)):
        y = len(tasks) - 1 - row
        color = STATE_COLORS[state.state]
        edge = 2.2 if state.task.id in frontier else 0.6
        hatch = "//" if state.evidence == IMPLIED else None
        if state.state == IN_PROGRESS:
            axes.add_patch(Rectangle((start, y + 0.15), width, 0.7, facecolor=_IN_PROGRESS_REST, edgecolor="none"))
            axes.add_patch(Rectangle((start, y + 0.15), width * state.built_fraction, 0.7, facecolor=color,
                                     edgecolor="none", hatch=hatch))
            axes.add_patch(Rectangle((start, y + 0.15), width, 0.7, fill=False, edgecolor="black", linewidth=edge))
        else:
            axes.add_patch(Rectangle((start, y + 0.15), width, 0.7, facecolor=color, edgecolor="black",
                                     linewidth=edge, hatch=hatch))
    every = max(1, int(np.ceil(len(tasks) / _MOST_LABELS)))
    axes.set_yticks([len(tasks) - 1 - row + 0.5 for row in range(0, len(tasks), every)],
                    [_label(tasks[row].task) for row in range(0, len(tasks), every)], fontsize=7)
    axes.set_ylim(0, len(tasks))
    low, high = float(np.min(starts)), float(np.max(starts + widths))
    if dated and capture_date is not None:
        capture = _days(datetime.datetime.combine(capture_date, datetime.time()))
        axes.axvline(capture, color="black", linestyle="--", linewidth=1.2)
        low, high = min(low, capture), max(high, capture)
    axes.set_xlim(low - 0.02 * (high - low + 1), high + 0.02 * (high - low + 1))
    if dated:
        ticks = np.linspace(low, high, 6)
        axes.set_xticks(ticks, [(_EPOCH + datetime.timedelta(days=float(tick))).strftime("%Y-%m-%d")
                                for tick in ticks], fontsize=8)
        axes.set_xlabel("scheduled dates" + (f" (dashed: capture {capture_date.isoformat()})" if capture_date else ""))
    else:
        axes.set_xlabel("plan order")
    counts = states.counts()
    axes.legend(handles=[Patch(facecolor=STATE_COLORS[key], edgecolor="black", label=f"{label} ({counts[key]})")
                         for key, label in STATE_LABELS.items()]
                + [Patch(facecolor="white", edgecolor="black", hatch="//", label="implied by precedence"),
                   Patch(facecolor="white", edgecolor="black", linewidth=2.2, label="frontier")],
                loc="upper right", fontsize=8)
    axes.set_title(f"Task states: {counts[COMPLETE]} of {len(tasks)} complete, {len(states.frontier)} on the frontier")
    figure.tight_layout()
    return figure


_EPOCH = datetime.datetime(2000, 1, 1)


def _days(moment: datetime.datetime) -> float:
    return (moment - _EPOCH) / datetime.timedelta(days=1)


def _bar_extents(states: TaskStates, dated: bool) -> tuple[np.ndarray, np.ndarray]:
    """``(T,) float64`` starts and widths of the bars, in days since an epoch or in plan positions."""
    if not dated:
        return np.arange(len(states.states), dtype=np.float64), np.ones(len(states.states))
    starts = np.array([_days(state.task.start) for state in states.states])
    finishes = np.array([_days(state.task.finish) for state in states.states])
    return starts, np.maximum(finishes - starts, 0.25)


def _label(task) -> str:
    name = task.name if len(task.name) <= _LABEL_LENGTH else task.name[:_LABEL_LENGTH - 1] + "…"
    return f"{name} ({task.identification})" if task.identification and task.identification != task.id else name
