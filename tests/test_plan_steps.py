"""A plan's steps run 1..N without gaps, whichever way they are written into the model."""

import ifcopenshell.api.project
import ifcopenshell.api.root
import pytest

from workface.errors import WorkfaceError
from workface.ifc_tools.plan_steps import describe_empty_steps, empty_steps, tag_step
from workface.ifc_tools.tags import get_step


@pytest.fixture
def model():
    model = ifcopenshell.api.project.create_file(version="IFC4")
    ifcopenshell.api.root.create_entity(model, ifc_class="IfcProject", name="Plan")
    for index in range(3):
        ifcopenshell.api.root.create_entity(model, ifc_class="IfcWall", name=f"Wall {index}")
    return model


def steps(model):
    return [get_step(wall) for wall in model.by_type("IfcWall")]


def test_empty_steps_are_listed_first_few_and_counted():
    assert empty_steps([2, 5, 5, 9]) == ([1, 3, 4, 6, 7, 8], 6)
    assert empty_steps([1, 2, 3]) == ([], 0)
    assert empty_steps([]) == ([], 0)
    assert describe_empty_steps([1, 30]) == "2, 3, 4, 5, 6, 7, 8, 9, 10, 11 and 18 more"


def test_a_huge_step_costs_no_more_than_a_small_one():
    # Enumerating 1..10**22 would never end.
    assert empty_steps([10**22]) == (list(range(1, 11)), 10**22 - 1)


def test_steps_are_tagged_in_order(model):
    first, second, third = model.by_type("IfcWall")
    tag_step(model, [first], 1)
    tag_step(model, [second, third], 2)
    assert steps(model) == [1, 2, 2]


def test_a_step_past_the_next_one_is_refused_and_the_model_is_unchanged(model):
    first, second, _ = model.by_type("IfcWall")
    tag_step(model, [first], 1)
    with pytest.raises(WorkfaceError, match=r"step 2147483647 would leave step\(s\) 2, 3, .* and 2147483635 more "
                                            r"without elements.*other elements have steps up to 1"):
        tag_step(model, [second], 2147483647)
    assert steps(model) == [1, None, None]


def test_the_first_step_of_an_untagged_model_is_one(model):
    with pytest.raises(WorkfaceError, match=r"leave step\(s\) 1, 2 without elements.*no other element has a step"):
        tag_step(model, model.by_type("IfcWall")[:1], 3)


def test_elements_move_between_steps_unless_a_step_is_left_empty(model):
    first, second, third = model.by_type("IfcWall")
    tag_step(model, [first], 1)
    tag_step(model, [second], 2)
    tag_step(model, [third], 3)
    with pytest.raises(WorkfaceError, match=r"step 1 would leave step\(s\) 2 without elements"):
        tag_step(model, [second], 1)
    tag_step(model, [second, third], 2)
    assert steps(model) == [1, 2, 2]


@pytest.mark.parametrize("step", [0, -1, 1.5, True])
def test_a_step_is_a_positive_integer(model, step):
    with pytest.raises(WorkfaceError, match="positive integer"):
        tag_step(model, model.by_type("IfcWall")[:1], step)
