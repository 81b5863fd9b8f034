"""Detected progress written into the IFC, as the ``Workface_Progress`` property set.

One pset per element the detection evaluated: ``Probability`` (IfcReal, P(observed) at the
evaluated step; left out when the element was not visible, so colour-by-property tools such as
Bonsai's show it as "no value" rather than as 0), ``Detected`` (IfcBoolean), ``EvaluatedStep``
(IfcInteger, the plan step whose voxel set the probability was measured against) and ``Date``
(IfcDate in IFC4 and later, IfcLabel in IFC2X3, which has no IfcDate).
"""

import datetime
import math
from collections.abc import Iterable
from dataclasses import dataclass

import ifcopenshell
import ifcopenshell.api.pset
import ifcopenshell.util.element

from workface.errors import WorkfaceError

PROGRESS_PSET = "Workface_Progress"


@dataclass(frozen=True)
class ElementProgress:
    """The detection's verdict on one element.

    ``probability`` is NaN when the element was not visible from any camera.
    """

    global_id: str
    probability: float
    detected: bool
    evaluated_step: int


def write_progress(model: ifcopenshell.file, results: Iterable[ElementProgress],
                   date: datetime.date | None = None) -> int:
    """Write (or overwrite) the ``Workface_Progress`` pset of each element in ``results``.

    Returns the number of elements written. Raises WorkfaceError when a GlobalId is not in ``model``.
    """
    date = date or datetime.date.today()
    count = 0
    for result in results:
        entity = _by_guid(model, result.global_id)
        pset = _progress_pset(model, entity)
        visible = not math.isnan(result.probability)
        properties = {
            # None removes a Probability left from an earlier run in which the element was visible.
            "Probability": float(result.probability) if visible else None,
            "Detected": bool(result.detected),
            "EvaluatedStep": int(result.evaluated_step),
            "Date": _date_value(model, date),
        }
        ifcopenshell.api.pset.edit_pset(model, pset=pset, properties=properties)
        count += 1
    return count


def read_progress(entity: ifcopenshell.entity_instance) -> ElementProgress | None:
    """The element's ``Workface_Progress``, or None when it has none."""
    values = ifcopenshell.util.element.get_pset(entity, PROGRESS_PSET)
    if not values:
        return None
    probability = values.get("Probability")
    return ElementProgress(
        global_id=entity.GlobalId,
        probability=float("nan") if probability is None else float(probability),
        detected=bool(values.get("Detected")),
        evaluated_step=int(values.get("EvaluatedStep") or 0),
    )


def read_progress_date(entity: ifcopenshell.entity_instance) -> datetime.date | None:
    """The ``Date`` of the element's last detection, or None."""
    value = ifcopenshell.util.element.get_pset(entity, PROGRESS_PSET, "Date")
    return datetime.date.fromisoformat(value) if value else None


def _by_guid(model: ifcopenshell.file, global_id: str) -> ifcopenshell.entity_instance:
    try:
        return model.by_guid(global_id)
    except RuntimeError as error:
        raise WorkfaceError(f"element {global_id} is not in the IFC model") from error


def _progress_pset(model: ifcopenshell.file, entity: ifcopenshell.entity_instance) -> ifcopenshell.entity_instance:
    existing = ifcopenshell.util.element.get_pset(entity, PROGRESS_PSET, "id")
    if existing:
        return model.by_id(existing)
    return ifcopenshell.api.pset.add_pset(model, product=entity, name=PROGRESS_PSET)


def _date_value(model: ifcopenshell.file, date: datetime.date):
    if model.schema == "IFC2X3":
        return model.createIfcLabel(date.isoformat())
    return model.createIfcDate(date.isoformat())
