"""The rule every linear plan keeps: its steps are 1..N and each of them places at least one element.

Detection walks the plan step by step, so a plan is as long as its highest step: one element
tagged with step 2147483647 would make two thousand million steps, nearly all of them empty.
The commands that write steps into a model (``workface tag``, a plan imported from CSV) check
the plan they would leave behind before they change anything. The add-on's tagging does not: a
planner moving elements from step to step passes through gaps, and detection warns about a plan
that still has them.
"""

from collections.abc import Iterable

import ifcopenshell

from workface.errors import WorkfaceError
from workface.ifc_tools.elements import physical_elements
from workface.ifc_tools.tags import check_step_number, get_step, set_step

#: How many empty steps a message lists.
_LISTED_STEPS = 10


def empty_steps(steps: Iterable[int]) -> tuple[list[int], int]:
    """The first empty steps between 1 and the highest of ``steps`` (positive integers), and how many there are.

    Works from the distinct step numbers, so a huge step costs no more than a small one.
    """
    numbers = sorted(set(steps))
    listed: list[int] = []
    expected = 1
    for number in numbers:
        listed.extend(range(expected, min(number, expected + _LISTED_STEPS - len(listed))))
        if len(listed) == _LISTED_STEPS:
            break
        expected = number + 1
    return listed, (numbers[-1] - len(numbers) if numbers else 0)


def describe_empty_steps(steps: Iterable[int]) -> str | None:
    """``"1, 3 and 5 more"``: the empty steps of a plan with ``steps``, or None when it has none."""
    listed, count = empty_steps(steps)
    if not count:
        return None
    more = f" and {count - len(listed)} more" if count > len(listed) else ""
    return ", ".join(map(str, listed)) + more


def tag_step(model: ifcopenshell.file, entities: Iterable[ifcopenshell.entity_instance], step: int) -> None:
    """Tag ``entities`` with plan ``step``, unless that leaves a step of the model's plan without elements.

    Steps are added in order: a model tagged with steps 1..3 takes 1..4 next. Re-tagging may
    move elements between steps as long as no step is left empty.

    Raises
    ------
    WorkfaceError
        If ``step`` is not a positive integer, or the model's plan would have empty steps; the
        model is then unchanged.
    """
    check_step_number(step)
    entities = list(entities)
    retagged = {entity.id() for entity in entities}
    kept = [get_step(element) for element in physical_elements(model) if element.id() not in retagged]
    kept = [number for number in kept if number is not None]
    empty = describe_empty_steps([*kept, step])
    if empty is not None:
        others = f"the other elements have steps up to {max(kept)}" if kept else "no other element has a step"
        raise WorkfaceError(f"step {step} would leave step(s) {empty} without elements: a plan's steps run 1..N "
                            f"without gaps ({others})")
    set_step(model, entities, step)
