"""The report folder of a detection run: report.json, board.csv, board.png and voxels.ply.

- ``report.json``: the current step, what to deliver, each element's probability at the
  current step, the parameters, timings and software versions; with a task graph also every
  task's state (``tasks``), the ``frontier`` and the ``out_of_sequence`` elements.
- ``board.csv``: the progress board in the layout of the method's published boards: one row
  per element (grouped by step, last step first), columns ``element ID, material, step,
  s1..sN``. A cell holds the probability P = O / (O + E) of the element when the plan is
  evaluated at that step; it is empty where the element is not yet placed at that step and
  ``NV`` where it is placed but not visible.
- ``board.png``: the same board as the paper's Figure 3/6: columns are steps, rows are
  elements grouped by step with the last step on top, colour runs red (P = 0) through yellow
  to green (P = 1), white means not visible and light grey not yet placed. The diagonal search
  from the top-right cell down to the detected step is outlined, the detected cell in bold.
- ``tasks.png``: with a task graph, its tasks coloured by as-built state
  (:mod:`workface.core.io.task_chart`).
- ``voxels.ply``: the voxel centres of V_k at the current step (the last step once construction
  is complete) coloured by label, as in the paper's Figure 5: red = empty, black = blocked,
  green = occupied.

The files change together: the report is written whole into a hidden folder of the report folder and
switched in at once (:mod:`workface.core.io.file_sets`), so a run that fails or is stopped at any moment
leaves the old report whole or the new one complete, and the folder's other files (the cloud of
``workface run``, the user's notes) are left alone. The folder shows the files through links
(``report.json -> .workface-report/report.json``).
"""

import csv
import datetime
import importlib.metadata
import json
import math
import platform
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from workface.core.detection.delivery import Delivery, TaskDelivery
from workface.core.detection.pipeline import ProgressBoard
from workface.core.detection.task_states import TaskState, TaskStates
from workface.core.io.atomic_files import staged_path
from workface.core.io.cloud_files import PointCloud, write_cloud
from workface.core.io.file_sets import staged_file_set
from workface.core.io.output_folders import check_output_folder
from workface.core.io.task_chart import TASKS_PNG_NAME, write_task_chart
from workface.core.planned import PlannedElement

REPORT_NAME = "report.json"
BOARD_CSV_NAME = "board.csv"
BOARD_PNG_NAME = "board.png"
VOXELS_NAME = "voxels.ply"
#: The report's files: a plain file with one of these names in the report folder is an old report's.
REPORT_FILE_NAMES = (REPORT_NAME, BOARD_CSV_NAME, BOARD_PNG_NAME, TASKS_PNG_NAME, VOXELS_NAME)
#: The report's file set: the report folder's ``.workface-report`` leads to the current report's files.
REPORT_SET_NAME = "workface-report"
#: Cell text in board.csv for an element that is placed but has no visible voxel.
NOT_VISIBLE = "NV"
#: The paper's progress colour ramp, from P = 0 to P = 1.
RAMP_COLORS = ((0.80, 0.0, 0.0), (1.0, 0.92, 0.0), (0.0, 0.60, 0.0))
NOT_PLACED_COLOR = (0.88, 0.88, 0.88)
#: voxels.ply colour of each label of :meth:`ProgressBoard.labels_at_step` (0 = not in V_k is not written).
LABEL_COLORS = {1: (1.0, 0.0, 0.0), 2: (0.0, 0.0, 0.0), 3: (0.0, 0.75, 0.0)}
#: Distributions whose versions go into report.json.
VERSIONED = ("workface", "numpy", "scipy", "open3d", "matplotlib", "ifcopenshell", "pycolmap")


def write_report(out_dir: str | Path, board: ProgressBoard, elements: Sequence[PlannedElement],
                 delivery: Delivery, extra: dict | None = None, task_states: TaskStates | None = None,
                 task_delivery: TaskDelivery | None = None, capture_date: datetime.date | None = None,
                 more_files: Mapping[str, Callable[[Path], object]] | None = None) -> dict:
    """Write the report files into ``out_dir``, all at once, and return the report.json content.

    Parameters
    ----------
    out_dir : path-like
        Created if missing; the old report's files are replaced, its other files left alone.
    board : ProgressBoard
        Detection result for ``elements`` (same order as ``board.element_ids``).
    elements : sequence of PlannedElement
    delivery : Delivery
        The delivery at ``board.current_step``.
    extra : dict, optional
        More top-level keys (inputs, warnings, timings of the caller, merged into ``timings``).
    task_states : TaskStates, optional
        The as-built state of the plan's task graph; adds ``tasks``, ``frontier`` and
        ``out_of_sequence`` to report.json, and tasks.png.
    task_delivery : TaskDelivery, optional
        The delivery for the frontier tasks; it replaces ``delivery`` in report.json's ``deliver``.
    capture_date : datetime.date, optional
        Marked on tasks.png.
    more_files : mapping of file name to function, optional
        More files of the report (a model copy): each function writes its file to the path it is given.
    """
    out_dir = check_output_folder(out_dir, "report folder")
    content = report_content(board, elements, delivery, extra, task_states, task_delivery)
    with staged_file_set(out_dir, REPORT_SET_NAME, REPORT_FILE_NAMES, "report") as staged:
        write_board_csv(staged / BOARD_CSV_NAME, board, elements)
        write_board_png(staged / BOARD_PNG_NAME, board)
        if task_states is not None:
            write_task_chart(staged / TASKS_PNG_NAME, task_states, capture_date)
        write_voxels(staged / VOXELS_NAME, board, evaluated_step(board))
        for name, write in (more_files or {}).items():
            write(staged / name)
        (staged / REPORT_NAME).write_text(json.dumps(content, indent=1, allow_nan=False) + "\n")
    return content


def report_content(board: ProgressBoard, elements: Sequence[PlannedElement], delivery: Delivery,
                   extra: dict | None = None, task_states: TaskStates | None = None,
                   task_delivery: TaskDelivery | None = None) -> dict:
    """The report.json dictionary (JSON-ready: NaN becomes null)."""
    extra = dict(extra or {})
    step = evaluated_step(board)
    column = board.column_of_step(step)
    by_id = {element.id: element for element in elements}
    rows = []
    for index, element_id in enumerate(board.element_ids):
        element = by_id[element_id]
        if element.step > step:
            continue
        probability = float(board.probability[index, column])
        rows.append({"id": element.id, "name": element.name, "material": element.material, "step": element.step,
                     "probability": None if math.isnan(probability) else probability,
                     "detected": bool(board.detected[index, column]),
                     "occupied": int(board.occupied[index, column]), "empty": int(board.empty[index, column])})
    timings = {name: float(value) for name, value in board.timings.items()}
    timings.update(extra.pop("timings", {}))
    if task_states is not None:
        extra.update(tasks=[task_entry(state) for state in task_states.states], frontier=list(task_states.frontier),
                     out_of_sequence=list(task_states.out_of_sequence))
    return {
        "last_completed_step": int(board.last_completed_step),
        "current_step": int(board.current_step),
        "n_steps": n_steps(board),
        "complete": delivery.complete,
        "deliver": (task_delivery or delivery).to_list(),
        "elements_step": step,
        "elements": rows,
        "excluded_ids": list(board.excluded_ids),
        "parameters": _json_ready(board.parameters.to_dict()),
        "timings": timings,
        "versions": software_versions(),
        **_json_ready(extra),
    }


def task_entry(state: TaskState) -> dict:
    """One entry of report.json's ``tasks``."""
    task = state.task
    return {"id": task.id, "name": task.name, "identification": task.identification, "state": state.state,
            "evidence": state.evidence, "observed": state.observed,
            "probability": None if math.isnan(state.probability) else state.probability,
            "elements": state.n_elements, "visible": state.n_visible, "detected": state.n_detected,
            "built_fraction": state.built_fraction,
            "scheduled_start": task.start.isoformat() if task.start else None,
            "scheduled_finish": task.finish.isoformat() if task.finish else None}


def n_steps(board: ProgressBoard) -> int:
    """Number of plan steps (the last plan step)."""
    return int(board.steps[-1]) if len(board.steps) else 0


def evaluated_step(board: ProgressBoard) -> int:
    """The plan step shown in report.json's elements and in voxels.ply: the current step, or the
    last step once construction is complete."""
    return int(min(board.current_step, n_steps(board)))


def write_board_csv(path: str | Path, board: ProgressBoard, elements: Sequence[PlannedElement]) -> Path:
    """Write the progress board as CSV (see the module docstring for the layout)."""
    by_id = {element.id: element for element in elements}
    order = board_row_order(board)
    probability = np.asarray(board.probability, dtype=np.float64)[order]
    placed = np.asarray(board.element_steps)[order, None] <= np.asarray(board.steps)[None, :]
    # P is in [0, 1]: a lookup of its 10,001 four-decimal texts is much faster than formatting each cell.
    texts = np.array([f"{value / 10_000:.4f}" for value in range(10_001)], dtype=object)
    cells = texts[np.rint(np.nan_to_num(probability, nan=0.0).clip(0.0, 1.0) * 10_000).astype(np.int64)]
    cells[placed & np.isnan(probability)] = NOT_VISIBLE
    cells[~placed] = ""
    with staged_path(path) as temporary, open(temporary, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["element ID", "material", "step"] + [f"s{int(step)}" for step in board.steps])
        for index, row_cells in zip(order, cells):
            element = by_id[board.element_ids[index]]
            writer.writerow([element.id, element.material, element.step, *row_cells])
    return Path(path)


def board_row_order(board: ProgressBoard) -> np.ndarray:
    """``(E,) int`` element indices in board order: by step, last step first, then plan order."""
    return np.lexsort((np.arange(len(board.element_ids)), -np.asarray(board.element_steps)))


def write_board_png(path: str | Path, board: ProgressBoard) -> Path:
    """Draw the progress board heat map (see the module docstring) as PNG."""
    figure = board_figure(board)
    with staged_path(path) as temporary:
        figure.savefig(temporary, format="png")
    return Path(path)


def board_figure(board: ProgressBoard):
    """The progress board heat map as a matplotlib ``Figure`` on an Agg canvas (no pyplot state).

    Cell (step column j, element band) spans x in [j, j + 1); step j's elements share the band
    y in [j, j + 1), its first element on top.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import LinearSegmentedColormap, Normalize
    from matplotlib.figure import Figure

    steps = np.asarray(board.steps)
    n_columns = len(steps)
    cell_inches = float(np.clip(9.0 / max(n_columns, 1), 0.12, 0.6))
    figure = Figure(figsize=(2.5 + cell_inches * n_columns, 1.5 + cell_inches * n_columns), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    ramp = LinearSegmentedColormap.from_list("progress", RAMP_COLORS)

    axes.imshow(board_image(board, ramp), origin="lower", extent=(0, n_columns, 0, n_columns), aspect="auto",
                interpolation="nearest")
    _draw_grid(axes, n_columns)
    _draw_search(axes, board)

    labels = _thinned_labels(steps)
    axes.set_xticks(np.arange(n_columns) + 0.5, labels)
    axes.set_yticks(np.arange(n_columns) + 0.5, labels)
    axes.set_xlim(0, n_columns)
    axes.set_ylim(0, n_columns)
    axes.set_xlabel("plan evaluated at step k\n(white: not visible, grey: not yet placed)")
    axes.set_ylabel("elements placed at step")
    complete = board.current_step > n_steps(board)
    axes.set_title("Progress board: " + ("construction complete" if complete else
                                         f"current step {board.current_step} of {n_steps(board)}"))
    colorbar = figure.colorbar(ScalarMappable(Normalize(0.0, 1.0), ramp), ax=axes, fraction=0.04, pad=0.02)
    colorbar.set_label("P = O / (O + E)")
    colorbar.ax.axhline(board.parameters.threshold, color="black", linewidth=1.5)
    figure.tight_layout()
    return figure


def board_image(board: ProgressBoard, ramp) -> np.ndarray:
    """``(K * R, K, 4) float32`` RGBA raster of the board, bottom row first; R pixel rows per step band.

    Step j's elements share rows ``[j R, (j + 1) R)`` evenly, the first element (plan order) on
    top. R is the least common multiple of the band sizes, capped at :data:`_MOST_ROWS_PER_BAND`
    so that a 50,000-element board stays a small image (bands then differ by at most a row).
    """
    steps = np.asarray(board.steps)
    element_steps = np.asarray(board.element_steps)
    probability = np.asarray(board.probability, dtype=np.float64)
    bands = [np.flatnonzero(element_steps == step) for step in steps]
    rows_per_band = 1
    for members in bands:
        rows_per_band = min(math.lcm(rows_per_band, max(len(members), 1)), _MOST_ROWS_PER_BAND)
    image = np.ones((len(steps) * rows_per_band, len(steps), 4), dtype=np.float32)
    for band, members in enumerate(bands):
        if len(members) == 0:
            continue
        shown = members[::-1][np.arange(rows_per_band) * len(members) // rows_per_band]
        values = probability[shown]
        colors = ramp(np.nan_to_num(values, nan=0.0))
        colors[np.isnan(values)] = (1.0, 1.0, 1.0, 1.0)
        colors[:, steps < steps[band]] = (*NOT_PLACED_COLOR, 1.0)
        image[band * rows_per_band:(band + 1) * rows_per_band] = colors
    return image


#: Cap on the pixel rows of one step band in board.png's raster.
_MOST_ROWS_PER_BAND = 512


def _draw_grid(axes, n_columns: int) -> None:
    lines = np.arange(n_columns + 1)
    axes.vlines(lines, 0, n_columns, colors=(0.6, 0.6, 0.6), linewidth=0.4)
    axes.hlines(lines, 0, n_columns, colors=(0.6, 0.6, 0.6), linewidth=0.4)


def _draw_search(axes, board: ProgressBoard) -> None:
    """Outline the diagonal cells evaluated from the last step down to the detected one, and an arrow."""
    from matplotlib.patches import Rectangle

    steps = list(np.asarray(board.steps))
    last = len(steps) - 1
    found = steps.index(board.last_completed_step) if board.last_completed_step in steps else -1
    lowest = max(found, 0)
    for column in range(last, lowest - 1, -1):
        bold = column == found
        axes.add_patch(Rectangle((column, column), 1, 1, fill=False, edgecolor="black",
                                 linewidth=2.5 if bold else 1.0, zorder=3))
    if last > lowest:
        axes.annotate("", xy=(lowest + 0.5, lowest + 0.5), xytext=(last + 0.5, last + 0.5),
                      arrowprops={"arrowstyle": "->", "color": "black", "linewidth": 1.2}, zorder=4)


def _thinned_labels(steps: np.ndarray, most: int = 30) -> list[str]:
    every = max(1, math.ceil(len(steps) / most))
    return [str(int(step)) if index % every == 0 or index == len(steps) - 1 else ""
            for index, step in enumerate(steps)]


def write_voxels(path: str | Path, board: ProgressBoard, step: int) -> Path:
    """Write the voxel centres of V_step coloured by label (red empty, black blocked, green occupied)."""
    labels = np.asarray(board.labels_at_step(step))
    in_grid = labels > 0
    colors = np.zeros((int(in_grid.sum()), 3))
    for label, color in LABEL_COLORS.items():
        colors[labels[in_grid] == label] = color
    return write_cloud(path, PointCloud(np.asarray(board.voxel_centres)[in_grid], colors))


def software_versions() -> dict[str, str]:
    """Versions of Python and of the distributions in :data:`VERSIONED` that are installed."""
    versions = {"python": platform.python_version()}
    for name in VERSIONED:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    return versions


def _json_ready(value):
    """``value`` with numpy scalars and arrays turned into Python ones and NaN/inf into None."""
    if isinstance(value, dict):
        return {str(key): _json_ready(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(item) for item in value]
    if isinstance(value, np.ndarray):
        return _json_ready(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value
