"""Write placed masonry units as an IFC4 model with ifcopenshell.api.

The file looks like what a masonry detailing tool exports:

- project, site, building and one storey (``Ground floor``), lengths in metres;
- every unit is an ``IfcBuildingElementPart`` with ObjectType ``Brick`` or ``CMU``, contained in
  the storey; its type has PredefinedType USERDEFINED and ElementType ``Brick`` or ``CMU``, with a readable
  Name such as ``Brick F2-C5-03``;
- every kind of unit is an ``IfcBuildingElementPartType`` whose body is an
  ``IfcRepresentationMap`` holding the cadquery tessellation as an ``IfcPolygonalFaceSet``
  (CMU cores kept); occurrences reference it through ``IfcMappedItem``, so the geometry is
  stored once per kind;
- the type carries the IfcMaterial (Category ``brick`` or ``block``) with a surface style
  colour, which is also assigned to the type's body items so viewers show it;
- the plan: ``Workface_Plan.Step`` on every unit, and the same steps as an IFC work schedule.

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

from workface.core.progress import ProgressCallback, report, subrange
from workface.ifc_tools.tags import set_material, set_step
from workface.ifc_tools.work_schedule import write_work_schedule
from workface.sample_models.bond import UNIT_LABELS, UnitPlacement
from workface.sample_models.units import UnitSpec, unit_mesh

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


def build_model(
    units: Sequence[UnitPlacement],
    project_name: str,
    seed: int = 0,
    progress: ProgressCallback | None = None,
) -> ifcopenshell.file:
    """An IFC4 model of ``units`` (each with its plan step), with materials, types, steps and 4D schedule."""
    model = ifcopenshell.api.project.create_file(version="IFC4")
    model.header.file_name.name = project_name
    model.header.file_name.time_stamp = FIXED_TIMESTAMP
    storey, body = _spatial_structure(model, project_name)
    report(progress, 0.02, "spatial structure")
    types = _unit_types(model, body, sorted({placement.unit for placement in units}, key=lambda unit: unit.key))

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
            report(progress, 0.05 + 0.45 * number / len(units), "placing units")
    for key, members in by_type.items():
        ifcopenshell.api.type.assign_type(model, related_objects=members, relating_type=types[key])
    for placement, element in zip(units, elements):
        # The type carries the PredefinedType (assign_type clears the occurrence's); the
        # ObjectType stays on each unit for readers that only look at occurrences.
        element.ObjectType = UNIT_LABELS[placement.unit.material]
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
    sort_unordered_sets(model)
    assign_deterministic_global_ids(model, seed)
    report(progress, 1.0, "model built")
    return model


def _spatial_structure(model: ifcopenshell.file, project_name: str):
    """Project (metres), site, building and storey; returns (storey, body context)."""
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
    for ifc_class, name in (("IfcSite", "Site"), ("IfcBuilding", "Building"), ("IfcBuildingStorey", "Ground floor")):
        child = ifcopenshell.api.root.create_entity(model, ifc_class=ifc_class, name=name)
        ifcopenshell.api.aggregate.assign_object(model, products=[child], relating_object=parent)
        ifcopenshell.api.geometry.edit_object_placement(model, product=child)
        parent = child
    parent.Elevation = 0.0
    return parent, body


def _unit_types(model: ifcopenshell.file, body, units: Sequence[UnitSpec]) -> dict[str, ifcopenshell.entity_instance]:
    """One element type per unit kind, with its styled mesh as representation map and its material."""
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
    """Replace every GlobalId by one derived from ``seed``: units from their Name, the rest from class and order.

    ifcopenshell.api draws random GlobalIds; deriving them instead makes regeneration reproduce
    the committed sample files exactly, and keeps a unit's id when others are added or removed.
    """
    ordinal = defaultdict(int)
    for entity in model.by_type("IfcRoot"):
        if entity.is_a(ELEMENT_CLASS):
            key = f"{seed}/element/{entity.Name}"
        else:
            key = f"{seed}/{entity.is_a()}/{ordinal[entity.is_a()]}"
            ordinal[entity.is_a()] += 1
        entity.GlobalId = ifcopenshell.guid.compress(uuid.uuid5(_GUID_NAMESPACE, key).hex)
