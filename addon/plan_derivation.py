"""Derive the plan (a step per element) with ``workface.ifc_tools``, and write it back as a work schedule.

The derivation itself lives in ``ifc_tools`` (IFC work schedule, MS Project XML, geometry);
this module only gathers the element ids from the scene and writes the steps onto the objects
and into the IFC, the same way tagging by hand does.
"""

from collections import defaultdict

from workface.errors import WorkfaceError
from workface.ifc_tools import tags

from . import model_session


def steps_from_source(model, source: str, msproject_path: str | None = None, mapping_path: str | None = None) -> dict[str, int]:
    """GlobalId -> step from ``source``: ``WORK_SCHEDULE``, ``MS_PROJECT`` (with a mapping CSV) or ``GEOMETRY``."""
    # Imported on use: the geometry planner pulls in trimesh, which would slow enabling the add-on by seconds.
    from workface.ifc_tools.elements import load_elements
    from workface.ifc_tools.plan_from_geometry import derive_geometry_plan
    from workface.ifc_tools.plan_from_schedule import derive_schedule_plan

    if source == "WORK_SCHEDULE":
        return derive_schedule_plan(model)[0].steps
    if source == "MS_PROJECT":
        if not msproject_path or not mapping_path:
            raise WorkfaceError("choose the MS Project XML file and the CSV mapping its tasks to GlobalIds first")
        return derive_schedule_plan(model, msp=msproject_path, msp_map=mapping_path)[0].steps
    if source == "GEOMETRY":
        return derive_geometry_plan(load_elements(model)).steps
    raise WorkfaceError(f"unknown plan source {source!r}")


def derive_plan(scene, source: str, msproject_path: str | None = None, mapping_path: str | None = None) -> tuple[int, int]:
    """Tag the scene's elements with steps derived from ``source``; return (tagged, step count).

    Elements the source leaves out keep no step (they show as untagged).
    """
    model = model_session.require_model(scene)
    objects = model_session.objects_by_global_id(scene)
    if not objects:
        raise WorkfaceError("the scene has no IFC elements: open an IFC first")
    steps = steps_from_source(model, source, msproject_path, mapping_path)
    for global_id, obj in objects.items():
        step = steps.get(global_id)
        entity = model_session.entity_of(obj, model)
        if step:
            tags.set_step(model, [entity], int(step))
        else:
            tags.clear_step(model, [entity])
        obj.workface.step = int(step or 0)
    return sum(1 for gid in objects if steps.get(gid)), max(steps.values(), default=0)


def write_schedule(scene) -> int:
    """Write the objects' steps into the IFC as the "Workface plan" IfcWorkSchedule; return the step count."""
    # Imported on use: ifcopenshell.api.sequence takes seconds to import.
    from workface.ifc_tools.work_schedule import write_work_schedule

    model = model_session.require_model(scene)
    by_step = defaultdict(list)
    for obj in model_session.element_objects(scene):
        if obj.workface.step:
            by_step[obj.workface.step].append(model_session.entity_of(obj, model))
    if not by_step:
        raise WorkfaceError("no element has a step yet: tag them or derive the plan first")
    write_work_schedule(model, dict(by_step))
    return len(by_step)
