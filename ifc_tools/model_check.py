"""Is the model ready for progress detection? ``workface.ids``, an IDS 1.0 specification, run with ifctester.

The specification (shipped beside this module) asks of every physical element what detection needs:
body geometry (a shape representation), a material (the delivery list names it), and a plan step, an
IfcInteger ``Workface_Plan.Step`` of at least 1. An element without a step that an IfcTask outputs is
planned by the task graph instead; IDS 1.0 has no facet for task outputs (``IfcRelAssignsToProduct``),
so those elements are excused from the plan-step specification here, after ifctester has run, and the
summary and the HTML report both count them as passing.
"""

import os
from dataclasses import dataclass
from pathlib import Path

import ifcopenshell

from workface.core.io.atomic_files import write_text_atomic
from workface.errors import WorkfaceError, first_line

#: The specification ``workface check`` runs.
WORKFACE_IDS = Path(__file__).with_name("workface.ids")
#: The specification whose failures a task output excuses, by name (ifctester does not read the identifier back).
_PLAN_STEP_SPECIFICATION = "Plan step"
#: How many failing elements a summary line names.
_LISTED_FAILURES = 5


@dataclass(frozen=True)
class Failure:
    """One element that fails a specification, and ifctester's reason."""

    global_id: str
    name: str
    ifc_class: str
    reason: str


@dataclass(frozen=True)
class SpecificationResult:
    """A specification of the IDS: its name, how many elements it applies to, those that fail it, and what to do."""

    name: str
    applicable: int
    failures: tuple[Failure, ...]
    instructions: str

    @property
    def passed(self) -> bool:
        return not self.failures


@dataclass
class ModelCheck:
    """The result of checking a model: one :class:`SpecificationResult` per specification, and ifctester's run."""

    specifications: list[SpecificationResult]
    ids: object

    @property
    def passed(self) -> bool:
        return all(specification.passed for specification in self.specifications)

    @property
    def failed(self) -> list[SpecificationResult]:
        return [specification for specification in self.specifications if not specification.passed]

    def summary_lines(self) -> list[str]:
        """One line per specification; a failing one names its first elements and says what to do."""
        lines = []
        for specification in self.specifications:
            if specification.passed:
                lines.append(f"pass  {specification.name}: {specification.applicable} elements")
                continue
            named = ", ".join(f"{failure.name or failure.ifc_class} ({failure.global_id})"
                              for failure in specification.failures[:_LISTED_FAILURES])
            more = len(specification.failures) - _LISTED_FAILURES
            lines.append(f"FAIL  {specification.name}: {len(specification.failures)} of {specification.applicable} "
                         f"elements: {named}{f' and {more} more' if more > 0 else ''}")
            reasons = sorted({failure.reason for failure in specification.failures})
            lines.append(f"      why: {reasons[0]}" + (f" (and {len(reasons) - 1} other reasons)"
                                                          if len(reasons) > 1 else ""))
            if specification.instructions:
                lines.append(f"      fix: {specification.instructions}")
        return lines


def check_model(model: ifcopenshell.file, model_path: str | os.PathLike | None = None,
                ids_path: str | os.PathLike = WORKFACE_IDS) -> ModelCheck:
    """Run the IDS specification at ``ids_path`` (Workface's own by default) on ``model``.

    Raises
    ------
    WorkfaceError
        If the IDS file cannot be read or is not a valid IDS document.
    """
    ids = _open_ids(Path(ids_path))
    ids.validate(model, filepath=None if model_path is None else str(model_path))
    results = []
    for specification in ids.specifications:
        if specification.name == _PLAN_STEP_SPECIFICATION:
            _excuse_task_outputs(specification, _task_outputs(model))
        results.append(_result(specification))
    return ModelCheck(results, ids)


def write_html_report(check: ModelCheck, path: str | os.PathLike) -> Path:
    """Write ifctester's HTML report of ``check`` to ``path``, atomically."""
    from ifctester import reporter

    html = reporter.Html(check.ids)
    html.report()
    return write_text_atomic(path, html.to_string())


def _open_ids(path: Path):
    import ifctester.ids

    if not path.is_file():
        raise WorkfaceError(f"{path}: no such IDS file")
    try:
        return ifctester.ids.open(str(path), validate=True)
    except Exception as error:  # ifctester raises XML, schema and parser errors of several kinds
        message = first_line(error)
        raise WorkfaceError(f"{path}: not a valid IDS file: {message}") from error


def _task_outputs(model: ifcopenshell.file) -> set[int]:
    """STEP ids of the products an IfcTask outputs or operates on."""
    outputs = {rel.RelatingProduct.id() for rel in model.by_type("IfcRelAssignsToProduct")
               if any(obj.is_a("IfcTask") for obj in rel.RelatedObjects)}
    operated = {obj.id() for rel in model.by_type("IfcRelAssignsToProcess") if rel.RelatingProcess.is_a("IfcTask")
                for obj in rel.RelatedObjects}
    return outputs | operated


def _excuse_task_outputs(specification, task_outputs: set[int]) -> None:
    """Count the task outputs among the specification's failures as passing, in ifctester's own records."""
    for facet in specification.requirements:
        excused = [failure for failure in facet.failures if failure["element"].id() in task_outputs]
        facet.failures[:] = [failure for failure in facet.failures if failure["element"].id() not in task_outputs]
        facet.passed_entities.update(failure["element"] for failure in excused)
        facet.status = not facet.failures
    failing = {failure["element"] for facet in specification.requirements for failure in facet.failures}
    specification.passed_entities |= specification.failed_entities - failing
    specification.failed_entities = failing
    specification.status = all(facet.status for facet in specification.requirements)


def _result(specification) -> SpecificationResult:
    failures = {}
    # ifctester gathers the elements in sets; STEP order makes the summary the same from run to run.
    for facet in specification.requirements:
        for failure in sorted(facet.failures, key=lambda failure: failure["element"].id()):
            element = failure["element"]
            failures.setdefault(element.id(), Failure(getattr(element, "GlobalId", ""), getattr(element, "Name", "")
                                                      or "", element.is_a(), failure["reason"]))
    return SpecificationResult(specification.name, len(specification.applicable_entities), tuple(failures.values()),
                               specification.instructions or "")
