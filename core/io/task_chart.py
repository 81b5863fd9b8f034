"""``tasks.png``: the task graph's as-built state as a Gantt-like chart a planner reads at a glance.

One bar per task, in plan order from the top. With schedule dates on every task the bars run
from each task's scheduled start to its finish and the capture date is a vertical line; without
them each task is one unit wide at its position in the plan order. Colours say the state:
green complete, pale amber in progress (its built share filled dark amber), red not started,
white not visible;
hatched bars are states implied by precedence rather than seen. Frontier tasks are outlined bold.

Drawn with Pillow, in DejaVu Sans, which has the glyphs of the task names (accents, Greek, Cyrillic):
OpenCV's fonts have ASCII only, and matplotlib takes about a second to load and draw even ten bars, most of a small
detection's report. The font file is the one matplotlib installs as its default, found without loading matplotlib.
"""

import datetime
import functools
import importlib.util
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workface.core.detection.task_states import COMPLETE, IMPLIED, IN_PROGRESS, NOT_STARTED, NOT_VISIBLE, TaskStates
from workface.core.io.atomic_files import staged_path
from workface.errors import WorkfaceError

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
#: The chart's width, and its pixels per inch of height (0.22 inch a bar, 2 to 40 inches of bars).
_WIDTH, _PER_INCH = 1200, 100
#: Font sizes in pixels: the title, the axis title, the date or position ticks, the task names, the legend.
_TITLE_SIZE, _AXIS_SIZE, _TICK_SIZE, _NAME_SIZE, _LEGEND_SIZE = 16, 13, 10, 9, 10
#: Bar outline widths in pixels, of a task and of a frontier task; the hatch's line spacing.
_EDGE, _FRONTIER_EDGE, _HATCH_SPACING = 1, 3, 11
_BLACK, _WHITE, _FRAME_GREY = (0, 0, 0), (255, 255, 255), (204, 204, 204)
#: Where matplotlib keeps its default font, inside its package.
_FONT_IN_MATPLOTLIB = ("mpl-data", "fonts", "ttf", "DejaVuSans.ttf")


def write_task_chart(path: str | Path, states: TaskStates, capture_date: datetime.date | None = None) -> Path:
    """Draw the chart (see the module docstring) as PNG, atomically."""
    from PIL import Image

    image = Image.fromarray(task_chart_picture(states, capture_date).pixels)
    with staged_path(path) as temporary:
        # zlib's fastest level: 40 % less time than Pillow's default, for a file a tenth larger.
        image.save(temporary, format="PNG", compress_level=1)
    return Path(path)


@dataclass(frozen=True)
class TaskChartPicture:
    """tasks.png's pixels and where the bars lie in them.

    Attributes
    ----------
    pixels : (H, W, 3) uint8
        RGB, top row first, 1200 pixels wide.
    bars : (T, 4) int64
        Each task's bar (plan order) as pixel ``left, top, right, bottom``, edges included.
    """

    pixels: np.ndarray
    bars: np.ndarray


def task_chart_picture(states: TaskStates, capture_date: datetime.date | None = None) -> TaskChartPicture:
    """The chart (see the module docstring) drawn into an RGB raster."""
    from PIL import Image, ImageDraw

    tasks = states.states
    dated = all(state.task.start is not None and state.task.finish is not None for state in tasks)
    starts, widths = _bar_extents(states, dated)
    low, high = float(np.min(starts)), float(np.max(starts + widths))
    capture = None
    if dated and capture_date is not None:
        capture = _days(datetime.datetime.combine(capture_date, datetime.time()))
        low, high = min(low, capture), max(high, capture)
    margin = 0.02 * (high - low + 1)
    ticks, tick_labels = _time_ticks(dated, low, high, low - margin, high + margin)
    every = max(1, int(np.ceil(len(tasks) / _MOST_LABELS)))
    names = {row: _label(tasks[row].task) for row in range(0, len(tasks), every)}
    bar_inches = float(np.clip(0.22 * len(tasks), 2.0, 40.0))
    image = Image.new("RGB", (_WIDTH, round(_PER_INCH * (1.6 + bar_inches))), _WHITE)
    draw = ImageDraw.Draw(image)
    axes = _ChartAxes.fitted(draw, image.size, names.values(), tick_labels[-1], low - margin, high + margin,
                             len(tasks))
    frontier = set(states.frontier)
    bars = np.array([_draw_bar(draw, axes, state, len(tasks) - 1 - row, start, width, state.task.id in frontier)
                     for row, (state, start, width) in enumerate(zip(tasks, starts, widths))], dtype=np.int64)
    if capture is not None:
        _draw_dashed_upright(draw, axes.x_pixel(capture), axes.top, axes.bottom)
    draw.rectangle((axes.left, axes.top, axes.right, axes.bottom), outline=_BLACK, width=1)
    _draw_task_names(draw, axes, names, len(tasks))
    _draw_time_axis(draw, axes, ticks, tick_labels, _time_title(dated, capture_date))
    counts = states.counts()
    _draw_legend(draw, axes, counts)
    title = f"Task states: {counts[COMPLETE]} of {len(tasks)} complete, {len(states.frontier)} on the frontier"
    draw.text(((axes.left + axes.right) // 2, axes.top - 8), title, fill=_BLACK, font=_font(_TITLE_SIZE),
              anchor="ms")
    return TaskChartPicture(np.asarray(image), bars.reshape(-1, 4))


class _ChartAxes:
    """The plot's box in pixels (``left``, ``top``, ``right``, ``bottom``) and its data ranges: time or plan
    position from ``x_low`` to ``x_high`` across, task rows from 0 at the bottom to ``rows`` at the top."""

    def __init__(self, left: int, top: int, right: int, bottom: int, x_low: float, x_high: float, rows: int):
        self.left, self.top, self.right, self.bottom = left, top, right, bottom
        self.x_low, self.x_high, self.rows = x_low, x_high, max(rows, 1)

    @classmethod
    def fitted(cls, draw, size: tuple[int, int], names, last_tick: str, x_low: float, x_high: float,
               rows: int) -> "_ChartAxes":
        """The largest plot in an image of ``size`` (width, height) that leaves room for the task names on the
        left, the title above, the time axis below and half its last tick's label on the right."""
        widest = max((draw.textlength(name, font=_font(_NAME_SIZE)) for name in names), default=0.0)
        overhang = draw.textlength(last_tick, font=_font(_TICK_SIZE)) / 2
        width, height = size
        return cls(left=int(np.ceil(widest)) + 20, top=_TITLE_SIZE + 22, right=width - max(12, int(overhang) + 6),
                   bottom=height - (_TICK_SIZE + _AXIS_SIZE + 30), x_low=x_low, x_high=x_high, rows=rows)

    def x_pixel(self, x: float) -> int:
        return round(self.left + (x - self.x_low) / (self.x_high - self.x_low) * (self.right - self.left))

    def y_pixel(self, y: float) -> int:
        return round(self.bottom - y / self.rows * (self.bottom - self.top))


def _draw_bar(draw, axes: _ChartAxes, state, y: int, start: float, width: float,
              on_frontier: bool) -> tuple[int, int, int, int]:
    """One task's bar on row ``y`` (0 at the bottom): filled by its state (a task in progress, its built share),
    the fill hatched when the state is implied. Returns its pixel box (left, top, right, bottom)."""
    box = (axes.x_pixel(start), axes.y_pixel(y + 0.85), axes.x_pixel(start + width), axes.y_pixel(y + 0.15))
    filled = box
    if state.state == IN_PROGRESS:
        draw.rectangle(box, fill=_rgb(_IN_PROGRESS_REST))
        filled = (box[0], box[1], axes.x_pixel(start + width * state.built_fraction), box[3])
    if filled[2] > filled[0]:
        draw.rectangle(filled, fill=_rgb(STATE_COLORS[state.state]))
        if state.evidence == IMPLIED:
            _draw_hatch(draw, filled)
    draw.rectangle(box, outline=_BLACK, width=_FRONTIER_EDGE if on_frontier else _EDGE)
    return box


def _draw_hatch(draw, box: tuple[int, int, int, int]) -> None:
    """Lines rising to the right across ``box`` (left, top, right, bottom pixels), :data:`_HATCH_SPACING` apart."""
    left, top, right, bottom = box
    height = bottom - top
    for offset in range(-height, right - left, _HATCH_SPACING):
        # The line from (left + offset, bottom) up to (left + offset + height, top), cut to the box.
        x0, y0 = left + offset, bottom
        x1, y1 = x0 + height, top
        if x0 < left:
            x0, y0 = left, bottom - (left - x0)
        if x1 > right:
            x1, y1 = right, top + (x1 - right)
        if x1 > x0:
            draw.line((x0, y0, x1, y1), fill=_BLACK, width=1)


def _draw_dashed_upright(draw, x: int, top: int, bottom: int, dash: int = 7, gap: int = 4) -> None:
    for y in range(top, bottom, dash + gap):
        draw.line((x, y, x, min(y + dash, bottom)), fill=_BLACK, width=2)


def _draw_task_names(draw, axes: _ChartAxes, names: dict[int, str], n_tasks: int) -> None:
    """Each labelled task's name left of its row, with a tick."""
    for row, name in names.items():
        middle = axes.y_pixel(n_tasks - 1 - row + 0.5)
        draw.line((axes.left - 4, middle, axes.left, middle), fill=_BLACK, width=1)
        draw.text((axes.left - 7, middle), name, fill=_BLACK, font=_font(_NAME_SIZE), anchor="rm")


def _time_ticks(dated: bool, low: float, high: float, x_low: float, x_high: float) -> tuple[np.ndarray, list[str]]:
    """Where the time axis has ticks, and their labels: six dates from the first start (or the capture) at ``low``
    to the last finish at ``high``, or round plan positions within the axis's ``[x_low, x_high]``."""
    if dated:
        ticks = np.linspace(low, high, 6)
        return ticks, [(_EPOCH + datetime.timedelta(days=float(tick))).strftime("%Y-%m-%d") for tick in ticks]
    ticks = _position_ticks(x_low, x_high)
    return ticks, [str(tick) for tick in ticks]


def _time_title(dated: bool, capture_date: datetime.date | None) -> str:
    if not dated:
        return "plan order"
    return "scheduled dates" + (f" (dashed: capture {capture_date.isoformat()})" if capture_date else "")


def _draw_time_axis(draw, axes: _ChartAxes, ticks: np.ndarray, labels: list[str], title: str) -> None:
    """The ticks, their labels and the axis title under the plot."""
    for tick, label in zip(ticks, labels):
        x = axes.x_pixel(float(tick))
        draw.line((x, axes.bottom, x, axes.bottom + 4), fill=_BLACK, width=1)
        draw.text((x, axes.bottom + 7), label, fill=_BLACK, font=_font(_TICK_SIZE), anchor="mt")
    draw.text(((axes.left + axes.right) // 2, axes.bottom + _TICK_SIZE + 14), title, fill=_BLACK,
              font=_font(_AXIS_SIZE), anchor="mt")


def _position_ticks(low: float, high: float, most: int = 10) -> np.ndarray:
    """``(t,) int64`` round plan positions within ``[low, high]``, 1, 2 or 5 times a power of ten apart, at most
    ``most`` + 1 of them."""
    step = next(size for size in (factor * 10 ** power for power in range(12) for factor in (1, 2, 5))
                if (high - low) / size <= most)
    return np.arange(int(np.ceil(low / step)), int(np.floor(high / step)) + 1) * step


def _draw_legend(draw, axes: _ChartAxes, counts: dict[str, int]) -> None:
    """The states with their counts, then the hatch and the bold outline, in a box at the plot's upper right."""
    font = _font(_LEGEND_SIZE)
    entries = [(f"{label} ({counts[key]})", _rgb(STATE_COLORS[key]), False, _EDGE)
               for key, label in STATE_LABELS.items()]
    entries += [("implied by precedence", _WHITE, True, _EDGE), ("frontier", _WHITE, False, _FRONTIER_EDGE)]
    swatch_width, line_height, padding = 28, _LEGEND_SIZE + 7, 6
    width = swatch_width + 3 * padding + int(np.ceil(max(draw.textlength(text, font=font) for text, *_ in entries)))
    right, top = axes.right - 8, axes.top + 8
    left = right - width
    draw.rectangle((left, top, right, top + 2 * padding + line_height * len(entries)), fill=_WHITE,
                   outline=_FRAME_GREY, width=1)
    for index, (text, fill, hatched, edge) in enumerate(entries):
        middle = top + padding + line_height * index + line_height // 2
        swatch = (left + padding, middle - 5, left + padding + swatch_width, middle + 5)
        draw.rectangle(swatch, fill=fill)
        if hatched:
            _draw_hatch(draw, swatch)
        draw.rectangle(swatch, outline=_BLACK, width=edge)
        draw.text((swatch[2] + padding, middle), text, fill=_BLACK, font=font, anchor="lm")


@functools.cache
def _font(size: int):
    """DejaVu Sans at ``size`` pixels (see the module docstring)."""
    from PIL import ImageFont

    spec = importlib.util.find_spec("matplotlib")
    path = None if spec is None else Path(next(iter(spec.submodule_search_locations)), *_FONT_IN_MATPLOTLIB)
    if path is None or not path.is_file():
        raise WorkfaceError("tasks.png needs the DejaVu Sans font that matplotlib installs: reinstall Workface's "
                            "dependencies (make setup)")
    # Pillow's basic layout, not Raqm's: inside Blender's process Raqm measures text about 1e5 times too wide
    # (it meets the libraries Blender links), and the basic layout draws the same on every machine.
    return ImageFont.truetype(str(path), size, layout_engine=ImageFont.Layout.BASIC)


def _rgb(color: tuple[float, float, float]) -> tuple[int, int, int]:
    return tuple(round(255 * channel) for channel in color)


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
