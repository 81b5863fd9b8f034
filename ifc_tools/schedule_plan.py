"""The model's 4D schedule as the task graph that detection evaluates (a ``core.planning.TaskPlan``).

The leaf tasks of the chosen work schedules become the plan's tasks, in the order
``plan derive --from schedule`` gives them; each task builds its outputs among the planned
elements (an output assembly builds its parts). Links keep their sequence type; a lag becomes
days, a ratio lag a fraction of the predecessor's duration.
"""

import datetime
from collections.abc import Iterable

import ifcopenshell
import networkx as nx

from workface.core.planning.task_plan import PlanTask, TaskLink, TaskPlan, task_plan
from workface.ifc_tools.elements import physical_elements
from workface.ifc_tools.plan_from_schedule import parts_of_assemblies, with_parts
from workface.ifc_tools.schedule_graph import read_ifc_schedule
from workface.ifc_tools.task_graph import leaf_task_graph, order_tasks, task_duration

_DAY = datetime.timedelta(days=1)


def has_task_outputs(model: ifcopenshell.file, element_ids: Iterable[str]) -> bool:
    """Whether some IfcTask of the model outputs (or operates on) one of ``element_ids``."""
    wanted = set(element_ids)
    for rel in model.by_type("IfcRelAssignsToProduct"):
        if rel.RelatingProduct.GlobalId in wanted and any(obj.is_a("IfcTask") for obj in rel.RelatedObjects):
            return True
    return any(obj.GlobalId in wanted for rel in model.by_type("IfcRelAssignsToProcess")
               if rel.RelatingProcess.is_a("IfcTask") for obj in rel.RelatedObjects)


def schedule_task_plan(model: ifcopenshell.file, element_ids: Iterable[str],
                       schedule_name: str | None = None) -> TaskPlan:
    """The task graph of the model's work schedules (or of ``schedule_name``) over ``element_ids``.

    Raises
    ------
    WorkfaceError
        If there is no such schedule, its links form a cycle, a leaf task builds none of the
        elements, or an element is built by two tasks.
    """
    graph = leaf_task_graph(read_ifc_schedule(model, schedule_name))
    tasks = with_parts(order_tasks(graph), parts_of_assemblies(physical_elements(model)))
    known = set(element_ids)
    plan_tasks = [PlanTask(id=task.key, name=task.name, identification=task.identification,
                           element_ids=tuple(product for product in task.products if product in known),
                           start=task.start, finish=task.finish)
                  for task in tasks]
    return task_plan(plan_tasks, _links(graph))


def _links(graph: nx.DiGraph) -> list[TaskLink]:
    tasks = nx.get_node_attributes(graph, "task")
    links = []
    for predecessor, successor, data in graph.edges(data=True):
        lag = data["lag"]
        if isinstance(lag, float):
            lag = task_duration(tasks[predecessor]) * lag
        links.append(TaskLink(predecessor, successor, data["sequence_type"], lag / _DAY))
    return links
