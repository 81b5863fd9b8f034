"""What to deliver next: the elements of the current step, grouped by material (paper §3.4.3).

Once progress detection has found the current step, its elements are the ones to be built
next, so their materials are what the robot brings to the workface. Each element is listed
with its id, name and workface location: the centre of its bounding box and its storey or
zone when the plan knows it. A current step past the last plan step means construction is
complete and nothing is delivered.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from workface.core.planned import PlannedElement


@dataclass(frozen=True)
class DeliveryElement:
    """One element to build next.

    Attributes
    ----------
    id, name : str
    centroid : (3,) float64
        World-frame centre of the element's bounding box: where its material goes.
    zone : str
        Storey or zone of the workface, ``""`` when unknown.
    """

    id: str
    name: str
    centroid: np.ndarray
    zone: str = ""

    def to_dict(self) -> dict:
        return {"id": self.id, "name": self.name,
                "location": {"centroid": [float(value) for value in self.centroid], "zone": self.zone or None}}


@dataclass(frozen=True)
class MaterialDelivery:
    """The elements of one material in the delivery, in plan order."""

    material: str
    elements: tuple[DeliveryElement, ...]

    @property
    def count(self) -> int:
        return len(self.elements)

    def to_dict(self) -> dict:
        return {"material": self.material, "count": self.count,
                "elements": [element.to_dict() for element in self.elements]}


@dataclass(frozen=True)
class Delivery:
    """The delivery for one step of the plan.

    Attributes
    ----------
    step : int
        The current step, whose elements are delivered; ``n_steps + 1`` when complete.
    n_steps : int
        Number of plan steps.
    materials : tuple of MaterialDelivery
        Sorted by material name; empty when construction is complete.
    """

    step: int
    n_steps: int
    materials: tuple[MaterialDelivery, ...]

    @property
    def complete(self) -> bool:
        return self.step > self.n_steps

    @property
    def count(self) -> int:
        return sum(material.count for material in self.materials)

    def to_list(self) -> list[dict]:
        """The ``deliver`` entry of report.json: ``[{material, count, elements: [{id, name, location}]}]``."""
        return [material.to_dict() for material in self.materials]

    def summary(self) -> str:
        """A few human-readable lines, e.g. for the terminal."""
        if self.complete:
            return f"Construction complete: all {self.n_steps} steps are built; nothing to deliver."
        noun = "element" if self.count == 1 else "elements"
        lines = [f"Deliver for step {self.step} of {self.n_steps} ({self.count} {noun}):"]
        for material in self.materials:
            zones = sorted({element.zone for element in material.elements if element.zone})
            where = f" to {', '.join(zones)}" if zones else ""
            lines.append(f"  {material.count} x {material.material}{where}")
        return "\n".join(lines)


def plan_delivery(elements: Sequence[PlannedElement], current_step: int, n_steps: int) -> Delivery:
    """The elements of ``current_step`` grouped by material.

    Parameters
    ----------
    elements : sequence of PlannedElement
        The whole plan.
    current_step : int
        Step to build next (``last_completed_step + 1``); above ``n_steps`` means complete.
    n_steps : int

    Returns
    -------
    Delivery
    """
    if current_step > n_steps:
        return Delivery(step=current_step, n_steps=n_steps, materials=())
    by_material: dict[str, list[DeliveryElement]] = {}
    for element in elements:
        if element.step == current_step:
            by_material.setdefault(element.material, []).append(
                DeliveryElement(id=element.id, name=element.name, centroid=np.asarray(element.centroid),
                                zone=element.location))
    materials = tuple(MaterialDelivery(material, tuple(by_material[material])) for material in sorted(by_material))
    return Delivery(step=current_step, n_steps=n_steps, materials=materials)
