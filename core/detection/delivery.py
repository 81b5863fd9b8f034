"""What to deliver next: the elements of the current step, grouped by material (paper §3.4.3).

On a task graph the same is done for every task of the frontier (the tasks in progress or
ready to start), each task's elements grouped by material.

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
from workface.core.planning.task_plan import PlanTask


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
        lines.extend(f"  {material.count} x {material.material}{_zones(material)}" for material in self.materials)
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
    return Delivery(step=current_step, n_steps=n_steps,
                    materials=by_material([element for element in elements if element.step == current_step]))


@dataclass(frozen=True)
class TaskDelivery:
    """The delivery for the frontier tasks of a task graph.

    Attributes
    ----------
    tasks : tuple of (PlanTask, tuple of MaterialDelivery)
        Each frontier task, in plan order, with its elements by material.
    """

    tasks: tuple[tuple[PlanTask, tuple[MaterialDelivery, ...]], ...]

    @property
    def count(self) -> int:
        return sum(material.count for _, materials in self.tasks for material in materials)

    def to_list(self) -> list[dict]:
        """The ``deliver`` entry of report.json: ``[{task, material, count, elements}]``."""
        return [{"task": task.id, **material.to_dict()} for task, materials in self.tasks for material in materials]

    def summary(self) -> str:
        """A few human-readable lines, e.g. for the terminal."""
        if not self.tasks:
            return "Every task is complete; nothing to deliver."
        noun = "task" if len(self.tasks) == 1 else "tasks"
        lines = [f"Deliver for {len(self.tasks)} {noun} in progress or ready to start ({self.count} elements):"]
        for task, materials in self.tasks:
            lines.append(f"  {task.describe()}:")
            lines.extend(f"    {material.count} x {material.material}{_zones(material)}" for material in materials)
        return "\n".join(lines)


def plan_task_delivery(elements: Sequence[PlannedElement], tasks: Sequence[PlanTask]) -> TaskDelivery:
    """The elements of each of ``tasks`` grouped by material."""
    by_id = {element.id: element for element in elements}
    return TaskDelivery(tuple((task, by_material([by_id[element_id] for element_id in task.element_ids
                                                  if element_id in by_id]))
                              for task in tasks))


def by_material(elements: Sequence[PlannedElement]) -> tuple[MaterialDelivery, ...]:
    """``elements`` as deliveries, one per material sorted by name, elements in the given order."""
    groups: dict[str, list[DeliveryElement]] = {}
    for element in elements:
        groups.setdefault(element.material, []).append(
            DeliveryElement(id=element.id, name=element.name, centroid=np.asarray(element.centroid),
                            zone=element.location))
    return tuple(MaterialDelivery(material, tuple(groups[material])) for material in sorted(groups))


def _zones(material: MaterialDelivery) -> str:
    zones = sorted({element.zone for element in material.elements if element.zone})
    return f" to {', '.join(zones)}" if zones else ""
