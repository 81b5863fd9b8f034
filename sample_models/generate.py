"""Build a sample model by name: the entry point behind ``workface sample``."""

import ifcopenshell

from workface.core.progress import ProgressCallback, report
from workface.errors import WorkfaceError
from workface.sample_models.bond import UnitPlacement
from workface.sample_models.cmu_corner import cmu_corner_units
from workface.sample_models.foundation import foundation_units
from workface.sample_models.ifc_writer import build_model
from workface.sample_models.site import site_units

SAMPLES = ("foundation", "cmu-corner", "site")
DEFAULT_SITE_ELEMENTS = 10_000


def sample_units(kind: str, elements: int | None = None, seed: int = 0, bond: str = "running") -> list[UnitPlacement]:
    """The placed units of sample ``kind``; ``elements`` only applies to ``site``."""
    if kind not in SAMPLES:
        raise WorkfaceError(f"unknown sample {kind!r} (choose from {', '.join(SAMPLES)})")
    if elements is not None and kind != "site":
        raise WorkfaceError(f"--elements only applies to the site sample; {kind} has a fixed size")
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
    report(progress, 0.0, "laying out units")
    units = sample_units(kind, elements, seed, bond)
    return build_model(units, project_name=f"Workface sample: {kind}", seed=seed, progress=progress)
