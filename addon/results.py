"""What the add-on takes from a detection result: one verdict per element, and what to deliver next.

Plain functions of the board (no bpy), shared by the Detect panel and ``batch.py``.
"""

import numpy as np

from workface.core.io.report import evaluated_step
from workface.ifc_tools.progress_pset import ElementProgress


def element_progress(board) -> list[ElementProgress]:
    """Each element's probability at the step the report evaluates, or at its own step if later.

    The report (``workface.core.io.report``) evaluates the plan at the current step (the last step
    once construction is complete); elements placed by then get their probability there, so the
    model shows the same numbers as report.json. Later elements are not in that voxel set; they
    get the probability at the step that places them, which tells whether they are there early.

    Parameters
    ----------
    board : workface.core.detection.pipeline.ProgressBoard
        ``probability`` and ``detected`` are (E, K); ``element_steps`` (E,); ``steps`` (K,).
    """
    step = evaluated_step(board)
    element_steps = np.asarray(board.element_steps, dtype=np.int64)
    evaluated = np.maximum(element_steps, step)
    columns = np.array([board.column_of_step(int(k)) for k in evaluated], dtype=np.int64)
    rows = np.arange(len(columns))
    probability = np.asarray(board.probability, dtype=np.float64)[rows, columns]
    detected = np.asarray(board.detected, dtype=bool)[rows, columns]
    return [
        ElementProgress(global_id=global_id, probability=float(p), detected=bool(d), evaluated_step=int(k))
        for global_id, p, d, k in zip(board.element_ids, probability, detected, evaluated)
    ]


def delivery_lines(task_delivery) -> list[tuple[str, int]]:
    """(material, count) pairs of a ``workface.core.detection.delivery.TaskDelivery``, summed over its tasks.

    On a linear plan the one frontier task is the current step, so these are the step's materials.
    """
    return [(material, len(ids)) for material, ids in delivery_elements(task_delivery).items()]


def delivery_elements(task_delivery) -> dict[str, list[str]]:
    """Material -> GlobalIds of the elements to deliver next, over the delivery's tasks, materials by name."""
    ids: dict[str, list[str]] = {}
    for _, materials in task_delivery.tasks:
        for material in materials:
            ids.setdefault(material.material, []).extend(element.id for element in material.elements)
    return dict(sorted(ids.items()))


def describe_current_step(current_step: int, step_count: int) -> str:
    """One line for the panel and the batch output."""
    if current_step > step_count:
        return f"all {step_count} steps are built"
    return f"current step {current_step} of {step_count}"
