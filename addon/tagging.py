"""Tag element objects with a step and a material, keeping the IFC in step with them."""

from collections import Counter
from dataclasses import dataclass, field

from workface.errors import WorkfaceError
from workface.ifc_tools import tags

from . import model_session, scene_import


@dataclass
class TagSummary:
    """Counts of the tagged elements: by material, by step, and per step by material."""

    by_material: Counter = field(default_factory=Counter)
    by_step: Counter = field(default_factory=Counter)
    materials_by_step: dict = field(default_factory=dict)
    untagged: int = 0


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


def _entities(scene, objects):
    model = model_session.require_model(scene)
    entities = []
    for obj in objects:
        entity = model_session.entity_of(obj, model)
        if entity is None:
            raise WorkfaceError(f"object {obj.name!r} is not an element of the open IFC")
        entities.append(entity)
    return model, entities


def set_step(scene, objects, step: int) -> None:
    """Tag ``objects`` with plan step ``step`` (>= 1), on the objects and in the IFC."""
    if step < 1:
        raise WorkfaceError(f"steps start at 1, got {step}")
    objects = list(objects)
    if not objects:
        raise WorkfaceError("select the elements to tag first")
    model, entities = _entities(scene, objects)
    tags.set_step(model, entities, step)
    for obj in objects:
        obj.workface.step = step


def set_material(scene, objects, name: str) -> None:
    """Associate ``objects`` with the IFC material ``name`` (made if new), on the objects and in the IFC."""
    name = name.strip()
    if not name:
        raise WorkfaceError("choose a material or type a new material name")
    objects = list(objects)
    if not objects:
        raise WorkfaceError("select the elements to tag first")
    model, entities = _entities(scene, objects)
    tags.set_material(model, entities, name)
    material = scene_import.blender_material(model, name)
    for obj in objects:
        obj.workface.material = name
        if obj.type == "MESH" and obj.data.users == 1:
            obj.data.materials.clear()
            obj.data.materials.append(material)


def objects_of_step(scene, step: int) -> list:
    return [o for o in model_session.element_objects(scene) if o.workface.step == step]
