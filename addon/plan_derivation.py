"""The Plan panel's derivation: a step per element from the work schedule, an MS Project file or the geometry.

The derivation itself is :func:`workface.jobs.plan.derive_steps`, which the ``workface plan``
command calls too; this module maps the panel's choice onto it, and writes the steps onto the
objects and into the IFC, the same way tagging by hand does. It also writes the plan back into
the IFC as a work schedule.
"""

from collections import defaultdict

from workface.errors import WorkfaceError
from workface.ifc_tools import tags

#: The Plan panel's sources (``properties.PLAN_SOURCES``) as :func:`workface.jobs.plan.derive_steps` sources.
_JOB_SOURCES = {"WORK_SCHEDULE": "schedule", "MS_PROJECT": "schedule", "GEOMETRY": "geometry"}


def steps_from_source(model, source: str, msproject_path: str | None = None,
                      mapping_path: str | None = None) -> dict[str, int]:
    """GlobalId -> step from ``source``: ``WORK_SCHEDULE``, ``MS_PROJECT`` (with a mapping CSV) or ``GEOMETRY``."""
    # Imported on use: the geometry planner pulls in trimesh, which would slow enabling the add-on by seconds.
    from workface.jobs.plan import derive_steps

    if source not in _JOB_SOURCES:
        raise WorkfaceError(f"unknown plan source {source!r}")
    if source == "MS_PROJECT" and (not msproject_path or not mapping_path):
        raise WorkfaceError("choose the MS Project XML file and the CSV mapping its tasks to GlobalIds first")
    msp, msp_map = (msproject_path, mapping_path) if source == "MS_PROJECT" else (None, None)
    steps, _ = derive_steps(model, _JOB_SOURCES[source], msp=msp, msp_map=msp_map)
    return steps


def default_source(model) -> str:
    """The Plan panel's source for ``model``: its work schedule when it has scheduled tasks, else the geometry."""
    if model is not None and model.by_type("IfcWorkSchedule") and model.by_type("IfcTask"):
        return "WORK_SCHEDULE"
    return "GEOMETRY"


def derive_plan(ifc, scene, source: str, msproject_path: str | None = None,
                mapping_path: str | None = None) -> tuple[int, int]:
    """Tag the scene's elements with steps derived from ``source``; return (tagged, step count).

    ``ifc`` is the session's :class:`~workface.addon.ifc_model.IfcModel`. Elements the source
    leaves out keep no step (they show as untagged).
    """
    model = ifc.require(scene)
    objects = ifc.objects_by_global_id(scene)
    if not objects:
        raise WorkfaceError("the scene has no IFC elements: open an IFC first")
    steps = steps_from_source(model, source, msproject_path, mapping_path)
    for global_id, obj in objects.items():
        step = steps.get(global_id)
        entity = ifc.get_entity(obj)
        if step:
            tags.set_step(model, [entity], int(step))
        else:
            tags.clear_step(model, [entity])
        obj.workface.step = int(step or 0)
    return sum(1 for gid in objects if steps.get(gid)), max(steps.values(), default=0)


def write_schedule(ifc, scene) -> int:
    """Write the objects' steps into the IFC as the "Workface plan" IfcWorkSchedule; return the step count."""
    # Imported on use: ifcopenshell.api.sequence takes seconds to import.
    from workface.ifc_tools.work_schedule import write_work_schedule

    model = ifc.require(scene)
    by_step = defaultdict(list)
    for obj in ifc.element_objects(scene):
        if obj.workface.step:
            by_step[obj.workface.step].append(ifc.get_entity(obj))
    if not by_step:
        raise WorkfaceError("no element has a step yet: tag them or derive the plan first")
    write_work_schedule(model, dict(by_step))
    return len(by_step)
