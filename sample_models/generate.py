"""Build a sample model by name: the entry point behind ``workface sample``."""

import ifcopenshell

from workface.core.progress import ProgressCallback, report
from workface.errors import WorkfaceError
from workface.ifc_tools.elements import physical_elements
from workface.ifc_tools.tags import get_step
from workface.sample_models.bond import UnitPlacement
from workface.sample_models.cmu_corner import cmu_corner_units
from workface.sample_models.foundation import foundation_units
from workface.sample_models.house_model import build_house_model
from workface.sample_models.ifc_writer import build_model
from workface.sample_models.site import site_units

# The samples whose layout fixes the plan steps; the house takes its steps from its 4D schedule.
LINEAR_SAMPLES = ("foundation", "cmu-corner", "site")
SAMPLES = (*LINEAR_SAMPLES, "house")
DEFAULT_SITE_ELEMENTS = 10_000


def sample_units(kind: str, elements: int | None = None, seed: int = 0, bond: str = "running") -> list[UnitPlacement]:
    """The placed units of linear sample ``kind``, with their plan steps; ``elements`` only applies to ``site``."""
    if kind not in LINEAR_SAMPLES:
        raise WorkfaceError(f"unknown linear sample {kind!r} (choose from {', '.join(LINEAR_SAMPLES)})")
    if kind == "foundation":
        return foundation_units(bond=bond)
    if kind == "cmu-corner":
        return cmu_corner_units(bond=bond)
    return site_units(DEFAULT_SITE_ELEMENTS if elements is None else elements, seed=seed, bond=bond)


def generate_sample(
    kind: str,
    elements: int | None = None,
    seed: int = 0,
    bond: str = "running",
    progress: ProgressCallback | None = None,
) -> ifcopenshell.file:
    """The IFC4 model of sample ``kind`` (GlobalIds derived from ``seed``)."""
    if kind not in SAMPLES:
        raise WorkfaceError(f"unknown sample {kind!r} (choose from {', '.join(SAMPLES)})")
    if elements is not None and kind != "site":
        raise WorkfaceError(f"--elements only applies to the site sample; {kind} has a fixed size")
    report(progress, 0.0, "laying out units")
    if kind == "house":
        return build_house_model(seed=seed, bond=bond, progress=progress)
    units = sample_units(kind, elements, seed, bond)
    return build_model(units, project_name=f"Workface sample: {kind}", seed=seed, progress=progress)


def sample_summary(model: ifcopenshell.file) -> str:
    """What ``workface sample`` prints: elements, plan steps and tasks, e.g. ``447 units in 57 steps (57 tasks)``."""
    elements = physical_elements(model)
    units = sum(element.is_a("IfcBuildingElementPart") for element in elements)
    others = f" and {len(elements) - units} other elements" if len(elements) > units else ""
    steps = len({get_step(element) for element in elements} - {None})
    tasks = model.by_type("IfcTask")
    leaves = sum(not task.IsNestedBy for task in tasks)
    task_count = f"{len(tasks)} tasks" if leaves == len(tasks) else f"{len(tasks)} tasks, {leaves} of them leaf tasks"
    return f"{units} units{others} in {steps} steps ({task_count})"
