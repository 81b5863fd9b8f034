"""The plan of a model that has no 4D data, derived from its element meshes.

The numeric work (support graph, courses, straight runs, steps) is
:func:`workface.core.planning.support_graph.plan_steps`; this module feeds it the elements that have
geometry and reports what it could not plan.
"""

from dataclasses import dataclass, field

import numpy as np

from workface.core.planning.support_graph import DEFAULT_TOLERANCE, STEP_SIZES, SupportPlan, plan_steps
from workface.core.progress import ProgressCallback
from workface.errors import WorkfaceError
from workface.ifc_tools.elements import Element, ElementSet


@dataclass
class GeometryPlan:
    """GlobalId -> step for the elements with geometry, and what the planner saw.

    ``supports`` lists ``(carrier, carried)`` GlobalId pairs; ``without_geometry`` the elements
    left out (and left untagged); ``unsupported`` the planned elements above the lowest course
    that rest on nothing the planner could find.
    """

    steps: dict[str, int]
    supports: list[tuple[str, str]]
    course_count: int
    without_geometry: list[Element] = field(default_factory=list)
    unsupported: list[Element] = field(default_factory=list)

    @property
    def step_count(self) -> int:
        return max(self.steps.values(), default=0)

    def report_lines(self) -> list[str]:
        lines = [
            f"{len(self.steps)} elements in {self.step_count} steps, {self.course_count} courses, "
            f"{len(self.supports)} support contacts"
        ]
        if self.without_geometry:
            lines.append(f"{len(self.without_geometry)} elements without geometry are left untagged: "
                         + _names(self.without_geometry))
        if self.unsupported:
            lines.append(
                f"{len(self.unsupported)} elements above the lowest course rest on no other element "
                "(hanging, or the gap is above the tolerance): " + _names(self.unsupported)
            )
        return lines


def parse_step_size(text: str) -> str | int:
    """``face``, ``course`` or a positive number of elements per step, from a command-line value."""
    if text in STEP_SIZES:
        return text
    if text.isdigit() and int(text) > 0:
        return int(text)
    raise WorkfaceError(f"step size must be 'face', 'course' or a positive number of elements, not {text!r}")


def derive_geometry_plan(
    elements: ElementSet,
    step_size: str | int = "face",
    tolerance: float = DEFAULT_TOLERANCE,
    progress: ProgressCallback | None = None,
) -> GeometryPlan:
    """Plan the elements of ``elements`` that have geometry; see :func:`core.support_graph.plan_steps`.

    Raises
    ------
    WorkfaceError
        If no element has geometry, or the tolerance is not positive.
    """
    if not tolerance > 0:
        raise WorkfaceError(f"the support tolerance must be a positive length in metres, not {tolerance}")
    planned = [element for element in elements if element.has_geometry]
    if not planned:
        raise WorkfaceError("no element of the model has geometry; a plan cannot be derived from it")
    result = plan_steps([(element.vertices, element.faces) for element in planned], step_size, tolerance,
                        progress=progress)
    return GeometryPlan(
        steps={element.global_id: int(step) for element, step in zip(planned, result.step)},
        supports=[(planned[a].global_id, planned[b].global_id) for a, b in result.supports],
        course_count=int(result.course.max()) + 1,
        without_geometry=list(elements.without_geometry),
        unsupported=_unsupported(planned, result),
    )


def _unsupported(planned: list[Element], result: SupportPlan) -> list[Element]:
    carried = np.zeros(len(planned), dtype=bool)
    carried[result.supports[:, 1]] = True
    return [element for element, course, has in zip(planned, result.course, carried) if course > 0 and not has]


def _names(elements: list[Element], limit: int = 8) -> str:
    shown = [f"{element.name or element.ifc_class} ({element.global_id})" for element in elements[:limit]]
    return "; ".join(shown) + (f"; ... ({len(elements) - limit} more)" if len(elements) > limit else "")
