"""Plan CSV out of and into a model: ID,Step,Name,Material, with validation before anything is written."""

import ifcopenshell.api.project
import ifcopenshell.api.root
import pytest

from workface.errors import WorkfaceError
from workface.ifc_tools.plan_csv import apply_plan, check_plan, model_plan, read_plan_csv, write_plan_csv
from workface.ifc_tools.tags import get_step, set_material, set_step


@pytest.fixture
def model():
    model = ifcopenshell.api.project.create_file(version="IFC4")
    ifcopenshell.api.root.create_entity(model, ifc_class="IfcProject", name="Plan")
    for index in range(4):
        ifcopenshell.api.root.create_entity(model, ifc_class="IfcWall", name=f"Wall {index}")
    return model


def walls(model):
    return model.by_type("IfcWall")


def test_export_lists_tagged_elements_by_step_with_name_and_material(model, tmp_path):
    first, second, third, untagged = walls(model)
    set_step(model, [first], 2)
    set_step(model, [second, third], 1)
    set_material(model, [first], "Brick")
    rows, left_out = model_plan(model)
    path = write_plan_csv(tmp_path / "plan.csv", rows)
    assert path.read_text().splitlines() == [
        "ID,Step,Name,Material",
        f"{second.GlobalId},1,Wall 1,",
        f"{third.GlobalId},1,Wall 2,",
        f"{first.GlobalId},2,Wall 0,Brick",
    ]
    assert left_out == [untagged]
    assert [p.name for p in tmp_path.iterdir()] == ["plan.csv"]


def test_export_then_import_gives_the_same_plan(model, tmp_path):
    for step, wall in enumerate(walls(model), start=1):
        set_step(model, [wall], step)
    write_plan_csv(tmp_path / "plan.csv", model_plan(model)[0])
    steps = read_plan_csv(tmp_path / "plan.csv")
    assert steps == {wall.GlobalId: step for step, wall in enumerate(walls(model), start=1)}


def test_id_and_step_alone_are_accepted(model, tmp_path):
    first, second, *_ = walls(model)
    path = tmp_path / "reference.csv"
    path.write_text(f"\ufeffID,Step\n{first.GlobalId}, 1\n\n{second.GlobalId},2\n", encoding="utf-8")
    assert read_plan_csv(path) == {first.GlobalId: 1, second.GlobalId: 2}


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("ID,Name\nx,y\n", "missing Step"),
        ("ID,Step\na,1.5\n", r"plan.csv:2: step '1.5' is not an integer"),
        ("ID,Step\na,one\n", "is not an integer"),
        ("ID,Step\na,1\nb,0\n", r"plan.csv:3: step 0 is not positive"),
        ("ID,Step\na,-2\n", "not positive"),
        ("ID,Step\na,1\na,2\n", "appears twice"),
        ("ID,Step\n,1\n", "empty ID"),
        # int() reads both as numbers (10 and 3); a plan means neither.
        ("ID,Step\na,1\nb,1_0\n", r"plan.csv:3: step '1_0' is not an integer"),
        ("ID,Step\na,\u0663\n", r"plan.csv:2: step '\u0663' is not an integer"),
        ("ID,Step\na,+2\n", "is not an integer"),
        ("ID,Step\na,1\nb," + "9" * 5000 + "\n", r"plan.csv:3: step 9{20}\.\.\. \(5000 digits\) is too large"),
        # Importing it would untag every element of the model.
        ("ID,Step,Name,Material\n", "the plan has no rows"),
        ("ID,Step\n\n,\n", "the plan has no rows"),
    ],
)
def test_bad_rows_are_rejected_with_the_line(tmp_path, body, message):
    path = tmp_path / "plan.csv"
    path.write_text(body)
    with pytest.raises(WorkfaceError, match=message):
        read_plan_csv(path)


def test_steps_above_the_bound_are_rejected_with_the_line(tmp_path):
    path = tmp_path / "plan.csv"
    path.write_text("ID,Step\na,1\nb,99999999999999999999999\n")
    with pytest.raises(WorkfaceError, match=r"plan.csv:3: step 99999999999999999999999 is above 4, the number "
                                            r"of elements"):
        read_plan_csv(path, max_step=4)
    assert read_plan_csv(path) == {"a": 1, "b": 99999999999999999999999}


def test_unknown_ids_are_rejected(model):
    known = [wall.GlobalId for wall in walls(model)]
    with pytest.raises(WorkfaceError, match="not elements of the model: nobody"):
        check_plan({known[0]: 1, "nobody": 2}, known)


def test_gaps_are_rejected_unless_renumbered(model):
    known = [wall.GlobalId for wall in walls(model)]
    steps = {known[0]: 2, known[1]: 5, known[2]: 5, known[3]: 9}
    with pytest.raises(WorkfaceError, match=r"no elements in steps 1, 3, 4, 6, 7, 8; use --renumber"):
        check_plan(steps, known)
    assert check_plan(steps, known, renumber=True) == {known[0]: 1, known[1]: 2, known[2]: 2, known[3]: 3}


def test_a_huge_step_is_a_gap_found_at_once(model):
    # Listing the gaps one by one up to 10**22 would never end.
    known = [wall.GlobalId for wall in walls(model)]
    with pytest.raises(WorkfaceError, match=r"no elements in steps 2, 3, .* and 9999999999999999999988 more"):
        check_plan({known[0]: 1, known[1]: 10**22}, known)
    assert check_plan({known[0]: 1, known[1]: 10**22}, known, renumber=True) == {known[0]: 1, known[1]: 2}


def test_apply_tags_the_plan_and_clears_everything_else(model):
    first, second, third, fourth = walls(model)
    set_step(model, [third, fourth], 7)
    untagged = apply_plan(model, {first.GlobalId: 1, second.GlobalId: 2})
    assert [get_step(wall) for wall in walls(model)] == [1, 2, None, None]
    assert untagged == [third, fourth]
