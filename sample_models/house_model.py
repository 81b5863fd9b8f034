"""The house sample as an IFC4 model: two storeys of units, slabs and lintels, the crews' schedule and its plan.

Units, types and materials are written as for the other samples (``ifc_writer``), each storey's
elements contained in it. The plan steps are not laid out by hand: ``Workface_Plan.Step`` on every
element is the plan that ``workface plan derive --from schedule`` gives for the house schedule,
so the commands that work on a linear plan work on the house unchanged.
"""

from collections import defaultdict

import ifcopenshell

from workface.core.progress import ProgressCallback, report, subrange
from workface.ifc_tools.plan_from_schedule import derive_schedule_plan
from workface.ifc_tools.tags import set_step
from workface.sample_models.house import STOREYS, house_layout, storey_elevation
from workface.sample_models.house_schedule import house_schedule, write_house_schedule
from workface.sample_models.ifc_writer import (
    FIXED_TIMESTAMP,
    SCHEDULE_START,
    add_box_elements,
    add_units,
    finish_model,
    new_model,
    spatial_structure,
    unit_types,
)

PROJECT_NAME = "Workface sample: house"


def build_house_model(seed: int = 0, bond: str = "running",
                      progress: ProgressCallback | None = None) -> ifcopenshell.file:
    """The house (GlobalIds derived from ``seed``) with its 4D schedule and the plan derived from it."""
    layout = house_layout(bond)
    model = new_model(PROJECT_NAME)
    storeys, body = spatial_structure(model, PROJECT_NAME,
                                      [(name, storey_elevation(index)) for index, name in enumerate(STOREYS)])
    report(progress, 0.02, "spatial structure")
    types = unit_types(model, body, [unit for units in layout.units.values() for unit in units])
    elements = {}
    for index, storey in enumerate(storeys):
        units = layout.storey_units(index)
        created = add_units(model, units, storey, types,
                            progress=subrange(progress, 0.05 + 0.25 * index, 0.3 + 0.25 * index))
        elements.update(zip((unit.name for unit in units), created))
    elements.update(add_box_elements(model, body, [(storey, layout.storey_boxes(index))
                                                   for index, storey in enumerate(storeys)]))
    report(progress, 0.6, "slabs and lintels")

    tasks, links = house_schedule(layout)
    schedule = write_house_schedule(model, tasks, links, elements, SCHEDULE_START,
                                    progress=subrange(progress, 0.6, 0.85))
    schedule.CreationDate = FIXED_TIMESTAMP
    _tag_derived_steps(model, schedule.Name)
    report(progress, 0.95, "plan steps from the schedule")
    finish_model(model, seed)
    report(progress, 1.0, "model built")
    return model


def _tag_derived_steps(model: ifcopenshell.file, schedule_name: str) -> None:
    """Tag every element with the step the schedule gives it."""
    plan, _ = derive_schedule_plan(model, schedule_name)
    by_step = defaultdict(list)
    for global_id, step in plan.steps.items():
        by_step[step].append(model.by_guid(global_id))
    for step in sorted(by_step):
        set_step(model, by_step[step], step)
