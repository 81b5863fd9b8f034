"""Tag element objects with a step and a material, keeping the IFC in step with them.

The functions take the session's :class:`~workface.addon.ifc_model.IfcModel` as ``ifc``.
"""

from collections import Counter
from dataclasses import dataclass, field

from workface.errors import WorkfaceError
from workface.ifc_tools import tags

from . import scene_import


@dataclass
class TagSummary:
    """Counts of the tagged elements: by material, by step, and per step by material."""

    by_material: Counter = field(default_factory=Counter)
    by_step: Counter = field(default_factory=Counter)
    materials_by_step: dict = field(default_factory=dict)
    untagged: int = 0

    def materials_line(self, step: int) -> str:
        """``"Brick 1, CMU 3"``: the materials of ``step`` with their counts, by name."""
        return ", ".join(f"{name} {count}" for name, count in sorted(self.materials_by_step[step].items()))


def summarize(objects) -> TagSummary:
    summary = TagSummary()
    for obj in objects:
        material = obj.workface.material or "(none)"
        summary.by_material[material] += 1
        step = obj.workface.step
        if step:
            summary.by_step[step] += 1
            summary.materials_by_step.setdefault(step, Counter())[material] += 1
        else:
            summary.untagged += 1
    return summary


def next_step(objects) -> int:
    """The step after the highest step in use (1 when nothing is tagged)."""
    return max((o.workface.step for o in objects), default=0) + 1


def material_names(ifc, scene) -> list[str]:
    """The names of the IFC's materials, sorted; empty when no IFC is open."""
    model = ifc.get(scene)
    if model is None:
        return []
    return sorted({m.Name for m in model.by_type("IfcMaterial") if m.Name})


def selected_elements(ifc, scene, selected) -> list:
    """The element objects among ``selected`` (other selected objects, e.g. cameras, are left out)."""
    elements = set(ifc.element_objects(scene))
    return [obj for obj in selected if obj in elements]


def tag_selected_with_step(ifc, scene, selected, step: int | None = None) -> tuple[int, int]:
    """Tag the element objects among ``selected`` with ``step``, or with the next step when None.

    Returns (objects tagged, step).
    """
    objects = selected_elements(ifc, scene, selected)
    if step is None:
        step = next_step(ifc.element_objects(scene))
    set_step(ifc, scene, objects, step)
    return len(objects), step


def tag_selected_with_material(ifc, scene, selected, name: str) -> int:
    """Associate the element objects among ``selected`` with IFC material ``name``; return how many."""
    objects = selected_elements(ifc, scene, selected)
    set_material(ifc, scene, objects, name)
    return len(objects)


def _entities(ifc, scene, objects):
    model = ifc.require(scene)
    entities = []
    for obj in objects:
        entity = ifc.get_entity(obj)
        if entity is None:
            raise WorkfaceError(f"object {obj.name!r} is not an element of the open IFC")
        entities.append(entity)
    return model, entities


def set_step(ifc, scene, objects, step: int) -> None:
    """Tag ``objects`` with plan step ``step`` (>= 1), on the objects and in the IFC."""
    if step < 1:
        raise WorkfaceError(f"steps start at 1, got {step}")
    objects = list(objects)
    if not objects:
        raise WorkfaceError("select the elements to tag first")
    model, entities = _entities(ifc, scene, objects)
    tags.set_step(model, entities, step)
    for obj in objects:
        obj.workface.step = step


def set_material(ifc, scene, objects, name: str) -> None:
    """Associate ``objects`` with the IFC material ``name`` (made if new), on the objects and in the IFC."""
    name = name.strip()
    if not name:
        raise WorkfaceError("choose a material or type a new material name")
    objects = list(objects)
    if not objects:
        raise WorkfaceError("select the elements to tag first")
    model, entities = _entities(ifc, scene, objects)
    tags.set_material(model, entities, name)
    material = scene_import.blender_material(model, name)
    for obj in objects:
        obj.workface.material = name
        if obj.type == "MESH" and obj.data.users == 1:
            obj.data.materials.clear()
            obj.data.materials.append(material)


def objects_of_step(ifc, scene, step: int) -> list:
    """The element objects tagged with ``step`` (0: the untagged ones)."""
    return [o for o in ifc.element_objects(scene) if o.workface.step == step]
