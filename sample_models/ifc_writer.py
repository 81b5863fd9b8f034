"""Write placed masonry units as an IFC4 model with ifcopenshell.api.

The file looks like what a masonry detailing tool exports:

- project, site, building and one storey (``Ground floor``, or the storeys given), lengths in metres;
- every unit is an ``IfcBuildingElementPart`` with ObjectType ``Brick`` or ``CMU``, contained in
  the storey; its type has PredefinedType USERDEFINED and ElementType ``Brick`` or ``CMU``, with a readable
  Name such as ``Brick F2-C5-03``;
- every kind of unit is an ``IfcBuildingElementPartType`` whose body is an
  ``IfcRepresentationMap`` holding the cadquery tessellation as an ``IfcPolygonalFaceSet``
  (CMU cores kept); occurrences reference it through ``IfcMappedItem``, so the geometry is
  stored once per kind;
- the type carries the IfcMaterial (Category ``brick`` or ``block``) with a surface style
  colour, which is also assigned to the type's body items so viewers show it;
- the plan: ``Workface_Plan.Step`` on every unit, and the same steps as an IFC work schedule;
- cast and precast elements (slabs, lintels: :class:`boxes.BoxElement`) are occurrences of their own
  class with an extruded body and an IfcMaterial (Category ``concrete``) styled the same way.

:func:`build_model` writes a model whose plan is linear; the steps of the house sample come from its
schedule instead (``house_model``), which builds on the same functions.

GlobalIds are derived from the seed (elements from their names), and every date is fixed, so
the same arguments always give the same file, byte for byte.
"""

import datetime
import uuid
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass

import ifcopenshell
import ifcopenshell.api.aggregate
import ifcopenshell.api.context
import ifcopenshell.api.geometry
import ifcopenshell.api.project
import ifcopenshell.api.root
import ifcopenshell.api.spatial
import ifcopenshell.api.style
import ifcopenshell.api.type
import ifcopenshell.api.unit
import ifcopenshell.guid
import numpy as np

from workface.core.progress import ProgressCallback, report, subrange
from workface.ifc_tools.tags import set_material, set_step
from workface.ifc_tools.work_schedule import write_work_schedule
from workface.sample_models.bond import UNIT_LABELS, UnitPlacement
from workface.sample_models.boxes import BoxElement
from workface.sample_models.units import unit_mesh

ELEMENT_CLASS = "IfcBuildingElementPart"
TYPE_CLASS = "IfcBuildingElementPartType"
SCHEDULE_START = datetime.date(2025, 6, 2)
FIXED_TIMESTAMP = "2025-06-02T08:00:00"
_GUID_NAMESPACE = uuid.UUID("5f0c3a52-8d0e-4c1b-9a57-0a8f7c1e2b64")


@dataclass(frozen=True)
class MaterialLook:
    """An IfcMaterial and its surface colour (linear RGB in [0, 1])."""

    name: str
    category: str
    colour: tuple[float, float, float]


MATERIALS = {
    "brick": MaterialLook("Standard brick", "brick", (0.58, 0.22, 0.15)),
    "cmu": MaterialLook("CMU", "block", (0.62, 0.62, 0.6)),
}
# Kept apart from the unit materials, whose surface styles every model writes.
CAST_MATERIALS = {
    "concrete": MaterialLook("Concrete", "concrete", (0.48, 0.48, 0.46)),
    "precast": MaterialLook("Precast concrete", "concrete", (0.74, 0.72, 0.68)),
}


def build_model(
    units: Sequence[UnitPlacement],
    project_name: str,
    seed: int = 0,
    progress: ProgressCallback | None = None,
) -> ifcopenshell.file:
    """An IFC4 model of ``units`` (each with its plan step), with materials, types, steps and 4D schedule."""
    model = new_model(project_name)
    (storey,), body = spatial_structure(model, project_name)
    report(progress, 0.02, "spatial structure")
    types = unit_types(model, body, units)
    elements = add_units(model, units, storey, types, progress=subrange(progress, 0.05, 0.5))
    report(progress, 0.6, "mapping unit types")

    steps = defaultdict(list)
    for placement, element in zip(units, elements):
        steps[placement.step].append(element)
    for number, (step, members) in enumerate(steps.items()):
        set_step(model, members, step)
        report(progress, 0.6 + 0.15 * number / len(steps), "tagging plan steps")
    schedule = write_work_schedule(model, steps, start=SCHEDULE_START, progress=subrange(progress, 0.75, 0.95))
    schedule.CreationDate = FIXED_TIMESTAMP
    report(progress, 0.95, "writing the 4D schedule")
    finish_model(model, seed)
    report(progress, 1.0, "model built")
    return model


def new_model(project_name: str) -> ifcopenshell.file:
    """An empty IFC4 file whose header carries ``project_name`` and a fixed time stamp."""
    model = ifcopenshell.api.project.create_file(version="IFC4")
    model.header.file_name.name = project_name
    model.header.file_name.time_stamp = FIXED_TIMESTAMP
    return model


def spatial_structure(
    model: ifcopenshell.file, project_name: str, storeys: Sequence[tuple[str, float]] = (("Ground floor", 0.0),)
) -> tuple[list[ifcopenshell.entity_instance], ifcopenshell.entity_instance]:
    """Project (metres), site, building and its ``storeys`` as (name, elevation); returns (storeys, body context)."""
    project = ifcopenshell.api.root.create_entity(model, ifc_class="IfcProject", name=project_name)
    units = [
        ifcopenshell.api.unit.add_si_unit(model, unit_type="LENGTHUNIT"),
        ifcopenshell.api.unit.add_si_unit(model, unit_type="AREAUNIT"),
        ifcopenshell.api.unit.add_si_unit(model, unit_type="VOLUMEUNIT"),
    ]
    ifcopenshell.api.unit.assign_unit(model, units=units)
    model3d = ifcopenshell.api.context.add_context(model, context_type="Model")
    body = ifcopenshell.api.context.add_context(
        model, context_type="Model", context_identifier="Body", target_view="MODEL_VIEW", parent=model3d
    )
    parent = project
    for ifc_class, name in (("IfcSite", "Site"), ("IfcBuilding", "Building")):
        parent = _placed_child(model, ifc_class, name, parent)
    levels = []
    for name, elevation in storeys:
        storey = _placed_child(model, "IfcBuildingStorey", name, parent, elevation)
        storey.Elevation = float(elevation)
        levels.append(storey)
    return levels, body


def _placed_child(model: ifcopenshell.file, ifc_class: str, name: str, parent: ifcopenshell.entity_instance,
                  elevation: float = 0.0) -> ifcopenshell.entity_instance:
    """A spatial element aggregated into ``parent``, placed ``elevation`` metres up."""
    child = ifcopenshell.api.root.create_entity(model, ifc_class=ifc_class, name=name)
    ifcopenshell.api.aggregate.assign_object(model, products=[child], relating_object=parent)
    ifcopenshell.api.geometry.edit_object_placement(model, product=child,
                                                    matrix=_translation((0.0, 0.0, elevation)))
    return child


def add_units(
    model: ifcopenshell.file,
    units: Sequence[UnitPlacement],
    storey: ifcopenshell.entity_instance,
    types: dict[str, ifcopenshell.entity_instance],
    progress: ProgressCallback | None = None,
) -> list[ifcopenshell.entity_instance]:
    """One element per placed unit, contained in ``storey``, placed and typed; returns them in order."""
    elements = []
    by_type = defaultdict(list)
    for placement in units:
        element = ifcopenshell.api.root.create_entity(model, ifc_class=ELEMENT_CLASS, predefined_type="USERDEFINED",
                                                      name=placement.name)
        elements.append(element)
        by_type[placement.unit.key].append(element)
    # Containment first: assign_container re-localises existing placements, which would double the work.
    ifcopenshell.api.spatial.assign_container(model, products=elements, relating_structure=storey)
    for number, (placement, element) in enumerate(zip(units, elements)):
        ifcopenshell.api.geometry.edit_object_placement(model, product=element, matrix=placement.world_from_unit)
        if number % 200 == 0:
            report(progress, number / len(units), "placing units")
    for key, members in by_type.items():
        ifcopenshell.api.type.assign_type(model, related_objects=members, relating_type=types[key])
    for placement, element in zip(units, elements):
        # The type carries the PredefinedType (assign_type clears the occurrence's); the
        # ObjectType stays on each unit for readers that only look at occurrences.
        element.ObjectType = UNIT_LABELS[placement.unit.material]
    return elements


def add_box_elements(
    model: ifcopenshell.file,
    body: ifcopenshell.entity_instance,
    boxes_by_storey: Sequence[tuple[ifcopenshell.entity_instance, Sequence[BoxElement]]],
) -> dict[str, ifcopenshell.entity_instance]:
    """Slabs, lintels and other boxes, each in its storey, with an extruded body and a styled material.

    Returns box name -> element.
    """
    elements = {}
    by_material = defaultdict(list)
    for storey, boxes in boxes_by_storey:
        created = [ifcopenshell.api.root.create_entity(model, ifc_class=box.ifc_class,
                                                       predefined_type=box.predefined_type, name=box.name)
                   for box in boxes]
        ifcopenshell.api.spatial.assign_container(model, products=created, relating_structure=storey)
        for box, element in zip(boxes, created):
            elements[box.name] = element
            by_material[box.material].append((box, element))
    for key, placed in by_material.items():
        look = CAST_MATERIALS[key]
        style = _surface_style(model, look)
        for box, element in placed:
            ifcopenshell.api.geometry.edit_object_placement(model, product=element, matrix=_translation(box.low))
            length, width, height = box.size
            representation = ifcopenshell.api.geometry.add_wall_representation(
                model, context=body, length=length, height=height, thickness=width
            )
            ifcopenshell.api.style.assign_representation_styles(model, shape_representation=representation,
                                                                styles=[style])
            ifcopenshell.api.geometry.assign_representation(model, product=element, representation=representation)
        material = set_material(model, [element for _, element in placed], look.name, look.category)
        ifcopenshell.api.style.assign_material_style(model, material=material, style=style, context=body)
    return elements


def finish_model(model: ifcopenshell.file, seed: int) -> None:
    """Make the file reproducible: SETs in STEP-id order and GlobalIds derived from ``seed``."""
    sort_unordered_sets(model)
    assign_deterministic_global_ids(model, seed)


def _translation(offset: Sequence[float]) -> np.ndarray:
    """(4, 4) float64 transform that moves by ``offset`` (3,)."""
    matrix = np.eye(4)
    matrix[:3, 3] = offset
    return matrix


def unit_types(
    model: ifcopenshell.file, body: ifcopenshell.entity_instance, placements: Sequence[UnitPlacement]
) -> dict[str, ifcopenshell.entity_instance]:
    """One element type per kind of unit in ``placements``, with its styled mesh as representation map and its
    material; returns unit key -> type."""
    units = sorted({placement.unit for placement in placements}, key=lambda unit: unit.key)
    styles = {key: _surface_style(model, look) for key, look in MATERIALS.items()}
    types = {}
    for unit in units:
        unit_type = ifcopenshell.api.root.create_entity(model, ifc_class=TYPE_CLASS, predefined_type="USERDEFINED",
                                                        name=unit.type_name)
        unit_type.ElementType = UNIT_LABELS[unit.material]
        vertices, faces = unit_mesh(unit)
        representation = ifcopenshell.api.geometry.add_mesh_representation(
            model, context=body, vertices=[vertices.tolist()], faces=[faces.tolist()]
        )
        ifcopenshell.api.style.assign_representation_styles(model, shape_representation=representation,
                                                            styles=[styles[unit.material]])
        ifcopenshell.api.geometry.assign_representation(model, product=unit_type, representation=representation)
        types[unit.key] = unit_type
    for key, look in MATERIALS.items():
        kinds = [types[unit.key] for unit in units if unit.material == key]
        if kinds:
            material = set_material(model, kinds, look.name, look.category)
            ifcopenshell.api.style.assign_material_style(model, material=material, style=styles[key], context=body)
    return types


def _surface_style(model: ifcopenshell.file, look: MaterialLook) -> ifcopenshell.entity_instance:
    style = ifcopenshell.api.style.add_style(model, name=look.name)
    red, green, blue = look.colour
    ifcopenshell.api.style.add_surface_style(
        model,
        style=style,
        ifc_class="IfcSurfaceStyleShading",
        attributes={"SurfaceColour": {"Name": None, "Red": red, "Green": green, "Blue": blue}, "Transparency": 0.0},
    )
    return style


def sort_unordered_sets(model: ifcopenshell.file) -> None:
    """Order every EXPRESS ``SET`` of entities by STEP id.

    A SET has no order in IFC, and ifcopenshell.api fills some (unit assignments, relation
    members) from Python sets, whose order changes between runs; sorting makes files reproducible.
    """
    schema = ifcopenshell.ifcopenshell_wrapper.schema_by_name(model.schema)
    set_attributes: dict[str, list[int]] = {}
    for entity in model:
        ifc_class = entity.is_a()
        if ifc_class not in set_attributes:
            attributes = schema.declaration_by_name(ifc_class).all_attributes()
            set_attributes[ifc_class] = [
                index
                for index, attribute in enumerate(attributes)
                if getattr(attribute.type_of_attribute(), "type_of_aggregation_string", lambda: "")() == "set"
            ]
        for index in set_attributes[ifc_class]:
            members = entity[index]
            if members and all(isinstance(member, ifcopenshell.entity_instance) and member.id() for member in members):
                ordered = sorted(members, key=lambda member: member.id())
                if list(members) != ordered:
                    entity[index] = ordered


def assign_deterministic_global_ids(model: ifcopenshell.file, seed: int) -> None:
    """Replace every GlobalId by one derived from ``seed``: elements from their Name, the rest from class and order.

    ifcopenshell.api draws random GlobalIds; deriving them instead makes regeneration reproduce
    the committed sample files exactly, and keeps an element's id when others are added or removed.
    """
    ordinal = defaultdict(int)
    for entity in model.by_type("IfcRoot"):
        if entity.is_a("IfcElement"):
            key = f"{seed}/element/{entity.Name}"
        else:
            key = f"{seed}/{entity.is_a()}/{ordinal[entity.is_a()]}"
            ordinal[entity.is_a()] += 1
        entity.GlobalId = ifcopenshell.guid.compress(uuid.uuid5(_GUID_NAMESPACE, key).hex)
