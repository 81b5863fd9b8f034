"""The linear plan as a table: ``ID,Step,Name,Material`` CSV out of a model, and checked back in.

``ID`` is the element's GlobalId and ``Step`` its plan step. A CSV with only ``ID,Step`` is
accepted too: that is the format of the method's published reference plans. A plan is only
written into a model once all of it is valid, so a bad file never leaves a half-tagged model.
"""

import csv
import io
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import ifcopenshell

from workface.core.io.atomic_files import write_text_atomic
from workface.errors import WorkfaceError
from workface.ifc_tools.elements import physical_elements
from workface.ifc_tools.materials import material_name
from workface.ifc_tools.plan_steps import describe_empty_steps
from workface.ifc_tools.tags import clear_step, get_step, set_step

PLAN_COLUMNS = ("ID", "Step", "Name", "Material")
REQUIRED_COLUMNS = ("ID", "Step")
# ASCII digits only: int() also takes "1_0" (as 10) and other scripts' digits ("\u0663" as 3), which no plan means.
_STEP_PATTERN = re.compile(r"[0-9]+")


@dataclass(frozen=True)
class PlanRow:
    """One element of the plan."""

    global_id: str
    step: int
    name: str = ""
    material: str = ""


def model_plan(model: ifcopenshell.file) -> tuple[list[PlanRow], list[ifcopenshell.entity_instance]]:
    """The plan tagged in ``model``: rows of the tagged elements by step (then file order), and the untagged
    elements."""
    rows, untagged = [], []
    for element in physical_elements(model):
        step = get_step(element)
        if step is None:
            untagged.append(element)
        else:
            rows.append(PlanRow(element.GlobalId, step, element.Name or "", material_name(element) or ""))
    rows.sort(key=lambda row: row.step)
    return rows, untagged


def rows_for_steps(model: ifcopenshell.file, steps: Mapping[str, int]) -> list[PlanRow]:
    """Plan rows for ``steps`` (GlobalId -> step), with names and materials from ``model``, by step."""
    rows = []
    for global_id, step in steps.items():
        element = model.by_guid(global_id)
        rows.append(PlanRow(global_id, step, element.Name or "", material_name(element) or ""))
    return sorted(rows, key=lambda row: row.step)


def plan_csv_text(rows: Iterable[PlanRow]) -> str:
    """``rows`` as ``ID,Step,Name,Material`` CSV text."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(PLAN_COLUMNS)
    writer.writerows((row.global_id, row.step, row.name, row.material) for row in rows)
    return text.getvalue()


def write_plan_csv(path: str | os.PathLike, rows: Iterable[PlanRow]) -> Path:
    """Write ``rows`` as an ``ID,Step,Name,Material`` CSV, atomically."""
    return write_text_atomic(path, plan_csv_text(rows))


def read_plan_csv(path: str | os.PathLike, max_step: int | None = None) -> dict[str, int]:
    """GlobalId -> step from a plan CSV (``ID,Step`` and optionally ``Name,Material``), in file order.

    ``max_step`` bounds the steps, e.g. by the model's element count: a plan has at most one
    step per element.

    Raises
    ------
    WorkfaceError
        If the file is missing or unreadable, lacks the ``ID`` or ``Step`` column, has no rows,
        repeats an ID, or has a step that is not a positive integer (ASCII digits) or is above
        ``max_step``; the message names the line.
    """
    path = Path(path)
    if not path.is_file():
        raise WorkfaceError(f"{path}: no such file")
    try:
        with open(path, newline="", encoding="utf-8-sig") as stream:
            steps = _read_steps(csv.reader(stream), path, max_step)
    except (UnicodeDecodeError, csv.Error) as error:
        raise WorkfaceError(f"{path}: not a readable CSV file ({error})") from error
    except OSError as error:
        raise WorkfaceError(f"{path}: cannot read: {error.strerror or error}") from error
    if not steps:
        # Importing it would untag every element of the model.
        raise WorkfaceError(f"{path}: the plan has no rows, only a header")
    return steps


def _read_steps(reader, path: Path, max_step: int | None) -> dict[str, int]:
    header = [name.strip() for name in next(reader, [])]
    missing = [column for column in REQUIRED_COLUMNS if column not in header]
    if missing:
        raise WorkfaceError(f"{path}: the plan needs the columns {','.join(REQUIRED_COLUMNS)}; "
                            f"missing {', '.join(missing)}")
    id_index, step_index = header.index("ID"), header.index("Step")
    steps: dict[str, int] = {}
    for row in reader:
        if not any(cell.strip() for cell in row):
            continue
        where = f"{path}:{reader.line_num}"
        global_id = row[id_index].strip() if id_index < len(row) else ""
        if not global_id:
            raise WorkfaceError(f"{where}: empty ID")
        if global_id in steps:
            raise WorkfaceError(f"{where}: ID {global_id} appears twice")
        steps[global_id] = _step(row[step_index] if step_index < len(row) else "", where, max_step)
    return steps


def check_plan(steps: Mapping[str, int], known_ids: Iterable[str], renumber: bool = False) -> dict[str, int]:
    """Validate ``steps`` against the model's elements; return the plan to write.

    Without ``renumber`` the steps must be exactly 1..N; with it, they are renumbered 1..N
    keeping their order (steps 2, 5, 5, 9 become 1, 2, 2, 3).

    Raises
    ------
    WorkfaceError
        If an ID is not an element of the model, or the step numbers have gaps (without ``renumber``).
    """
    known = set(known_ids)
    unknown = [global_id for global_id in steps if global_id not in known]
    if unknown:
        shown = ", ".join(unknown[:5]) + (f" and {len(unknown) - 5} more" if len(unknown) > 5 else "")
        raise WorkfaceError(f"{len(unknown)} plan IDs are not elements of the model: {shown}")
    if renumber:
        new_number = {old: new for new, old in enumerate(sorted(set(steps.values())), start=1)}
        return {global_id: new_number[step] for global_id, step in steps.items()}
    empty = describe_empty_steps(steps.values())
    if empty is not None:
        raise WorkfaceError(f"the plan has no elements in steps {empty}; use --renumber to close the gaps")
    return dict(steps)


def apply_plan(model: ifcopenshell.file, steps: Mapping[str, int]) -> list[ifcopenshell.entity_instance]:
    """Tag the elements of ``steps`` with their step and clear the step of every other element.

    The model then holds exactly this plan. Returns the elements left untagged.
    """
    by_step: dict[int, list[ifcopenshell.entity_instance]] = {}
    for global_id, step in steps.items():
        by_step.setdefault(step, []).append(model.by_guid(global_id))
    for step, entities in sorted(by_step.items()):
        set_step(model, entities, step)
    untagged = [element for element in physical_elements(model) if element.GlobalId not in steps]
    clear_step(model, untagged)
    return untagged


def _step(text: str, where: str, max_step: int | None) -> int:
    text = text.strip()
    if not _STEP_PATTERN.fullmatch(text.removeprefix("-")):
        raise WorkfaceError(f"{where}: step {text!r} is not an integer")
    try:
        step = int(text)
    except ValueError:  # past the digits Python converts (4300): no model has that many elements
        raise WorkfaceError(f"{where}: step {text[:20]}... ({len(text)} digits) is too large") from None
    if step < 1:
        raise WorkfaceError(f"{where}: step {step} is not positive (steps count from 1)")
    if max_step is not None and step > max_step:
        raise WorkfaceError(f"{where}: step {step} is above {max_step}, the number of elements of the model: "
                            "a plan has at most one step per element (--renumber closes gaps)")
    return step
