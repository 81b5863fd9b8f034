"""``workface plan``: derive, tasks, export, import and to-schedule from the command line."""

import csv
import io
import shutil

import pytest

from workface.cli import main


@pytest.fixture
def sample(tmp_path, data_dir):
    return shutil.copy(data_dir / "construction-scheduling-task_IFC4.ifc", tmp_path / "model.ifc")


def rows(text):
    return list(csv.DictReader(io.StringIO(text)))


def plan_by_name(text):
    return {row["Name"]: int(row["Step"]) for row in rows(text)}


def test_derive_from_schedule_prints_the_plan(sample, capsys):
    assert main(["plan", "derive", str(sample), "--from", "schedule"]) == 0
    out = capsys.readouterr().out
    assert plan_by_name(out) == {"Slab #1": 1, "Wall #1": 2, "Wall #2": 3, "Wall #3": 4, "Wall #4": 5}


def test_derive_write_tags_a_copy_and_leaves_the_original(sample, tmp_path, capsys):
    original = sample.read_bytes()
    out_ifc, plan_csv = tmp_path / "tagged.ifc", tmp_path / "plan.csv"
    assert main(["plan", "derive", str(sample), "--from", "schedule", "-o", str(plan_csv),
                 "--write", "-o", str(out_ifc)]) == 0
    assert sample.read_bytes() == original
    capsys.readouterr()
    assert main(["plan", "export", str(out_ifc)]) == 0
    assert capsys.readouterr().out == plan_csv.read_text()


def test_to_schedule_then_derive_gives_the_same_plan(sample, tmp_path, capsys):
    tagged, scheduled = tmp_path / "tagged.ifc", tmp_path / "scheduled.ifc"
    main(["plan", "derive", str(sample), "--from", "schedule", "--write", "-o", str(tagged)])
    assert main(["plan", "to-schedule", str(tagged), "--start", "2026-12-14", "-o", str(scheduled)]) == 0
    capsys.readouterr()
    main(["plan", "export", str(tagged)])
    exported = capsys.readouterr().out
    assert main(["plan", "derive", str(scheduled), "--from", "schedule", "--schedule", "Workface plan"]) == 0
    assert capsys.readouterr().out == exported


def test_tasks_of_an_ms_project_file_without_a_model(data_dir, capsys):
    assert main(["plan", "tasks", "--msp", str(data_dir / "schedules" / "schependomlaan-msproject.xml")]) == 0
    listed = rows(capsys.readouterr().out)
    assert len(listed) == 157
    assert [int(row["Step"]) for row in listed] == list(range(1, 158))
    assert set(listed[0]) == {"Step", "TaskID", "Name"}


def test_tasks_of_an_ifc_schedule(sample, tmp_path):
    out = tmp_path / "tasks.csv"
    assert main(["plan", "tasks", str(sample), "-o", str(out)]) == 0
    assert [row["Name"] for row in rows(out.read_text())] == ["Slab #1", "Wall #1", "Wall #2", "Wall #3", "Wall #4"]


def test_import_rejects_a_bad_plan_without_writing(sample, tmp_path, capsys):
    original = sample.read_bytes()
    plan = tmp_path / "plan.csv"
    plan.write_text("ID,Step\nnot-an-element,1\n")
    assert main(["plan", "import", str(sample), str(plan)]) == 2
    assert "workface: error: 1 plan IDs are not elements of the model" in capsys.readouterr().err
    assert sample.read_bytes() == original
    assert not (tmp_path / "model.ifc.bak").exists()


def test_import_with_renumber_closes_gaps(sample, tmp_path, capsys):
    main(["plan", "derive", str(sample), "--from", "schedule"])
    derived = rows(capsys.readouterr().out)
    plan = tmp_path / "gappy.csv"
    plan.write_text("ID,Step\n" + "".join(f"{row['ID']},{10 * int(row['Step'])}\n" for row in derived))
    assert main(["plan", "import", str(sample), str(plan)]) == 2
    assert "--renumber" in capsys.readouterr().err
    assert main(["plan", "import", str(sample), str(plan), "--renumber"]) == 0
    assert (tmp_path / "model.ifc.bak").exists()
    capsys.readouterr()
    main(["plan", "export", str(sample)])
    assert plan_by_name(capsys.readouterr().out) == {row["Name"]: int(row["Step"]) for row in derived}


def test_derive_from_geometry_by_course(data_dir, tmp_path, capsys):
    model = shutil.copy(data_dir / "IfcOpenHouse_IFC4.ifc", tmp_path / "house.ifc")
    plan = tmp_path / "plan.csv"
    assert main(["plan", "derive", str(model), "--from", "geometry", "--step-size", "course", "-o", str(plan)]) == 0
    steps = plan_by_name(plan.read_text())
    assert steps["Footing"] == 1
    assert steps["South wall"] < steps["South roof"]


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["derive", "{model}", "--from", "schedule", "--msp", "{msp}"], "needs a mapping CSV"),
        (["derive", "{model}", "--from", "geometry", "--step-size", "zero"], "step size"),
        (["derive", "{model}", "--from", "schedule", "--schedule", "Nope"], "no work schedule named 'Nope'"),
        (["derive", "{model}", "--from", "schedule", "-o", "{tmp}/x.ifc"], "add --write"),
        (["export", "{model}"], "no element has a plan step"),
        (["tasks"], "either MODEL.ifc or --msp"),
    ],
)
def test_user_mistakes_are_one_line_errors(sample, data_dir, tmp_path, capsys, arguments, message):
    values = {"model": str(sample), "msp": str(data_dir / "schedules" / "schependomlaan-msproject.xml"),
              "tmp": str(tmp_path)}
    assert main(["plan", *(argument.format(**values) for argument in arguments)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("workface: error: ") and message in err
    assert "Traceback" not in err


def test_derive_from_ms_project_with_a_mapping(tmp_path, capsys):
    import ifcopenshell.api.project
    import ifcopenshell.api.root

    model = ifcopenshell.api.project.create_file(version="IFC4")
    ifcopenshell.api.root.create_entity(model, ifc_class="IfcProject", name="Site")
    footing, wall, loose = (ifcopenshell.api.root.create_entity(model, ifc_class=c, name=n)
                            for c, n in (("IfcFooting", "Footing"), ("IfcWall", "Wall"), ("IfcWall", "Loose")))
    model.write(str(tmp_path / "site.ifc"))
    # The wall task is dated first, but its predecessor link puts the footing task before it.
    (tmp_path / "site.xml").write_text(
        '<Project xmlns="http://schemas.microsoft.com/project"><Tasks>'
        "<Task><UID>7</UID><Name>Walls</Name><OutlineLevel>1</OutlineLevel><Start>2024-01-01T08:00:00</Start>"
        "<PredecessorLink><PredecessorUID>3</PredecessorUID><Type>1</Type><LinkLag>0</LinkLag><LagFormat>7</LagFormat></PredecessorLink></Task>"
        "<Task><UID>3</UID><Name>Footings</Name><OutlineLevel>1</OutlineLevel><Start>2024-02-01T08:00:00</Start></Task>"
        "</Tasks></Project>"
    )
    (tmp_path / "map.csv").write_text(f"GlobalId,TaskID\n{wall.GlobalId},7\n{footing.GlobalId},3\n")
    arguments = ["plan", "derive", str(tmp_path / "site.ifc"), "--from", "schedule",
                 "--msp", str(tmp_path / "site.xml"), "--msp-map", str(tmp_path / "map.csv")]
    assert main(arguments) == 0
    captured = capsys.readouterr()
    assert plan_by_name(captured.out) == {"Footing": 1, "Wall": 2}
    assert "1 elements are in no task, left untagged" in captured.err and loose.GlobalId in captured.err
    assert main([*arguments, "--unscheduled", "last"]) == 0
    assert plan_by_name(capsys.readouterr().out) == {"Footing": 1, "Wall": 2, "Loose": 3}


def tagged(sample, tmp_path, capsys):
    """The sample tagged with its schedule's plan (5 elements in 5 steps); returns the file's bytes."""
    assert main(["plan", "derive", str(sample), "--from", "schedule", "--write", "--no-backup"]) == 0
    capsys.readouterr()
    return sample.read_bytes()


def assert_one_error(capsys, message):
    err = capsys.readouterr().err
    assert err.startswith("workface: error: ") and err.count("\n") == 1 and message in err, err


def test_import_refuses_a_step_beyond_the_elements_at_once_with_its_line(sample, tmp_path, capsys):
    # Listing the empty steps below it one by one never ended.
    original = tagged(sample, tmp_path, capsys)
    plan = tmp_path / "plan.csv"
    plan.write_text("ID,Step\n20WrgxqpbDtferON_k1P2X,1\n26tmERtwL8G8UQn5BoglEh,99999999999999999999999\n")
    assert main(["plan", "import", str(sample), str(plan)]) == 2
    assert_one_error(capsys, "plan.csv:3: step 99999999999999999999999 is above 5, the number of elements")
    assert sample.read_bytes() == original


def test_import_of_a_header_alone_keeps_every_step(sample, tmp_path, capsys):
    original = tagged(sample, tmp_path, capsys)
    plan = tmp_path / "plan.csv"
    plan.write_text("ID,Step,Name,Material\n")
    assert main(["plan", "import", str(sample), str(plan)]) == 2
    assert_one_error(capsys, "the plan has no rows")
    assert sample.read_bytes() == original


@pytest.mark.parametrize("action", [["export", "{model}"], ["tasks", "{model}"],
                                    ["derive", "{model}", "--from", "schedule"]])
def test_an_output_that_is_a_folder_is_one_error_line(sample, tmp_path, capsys, action):
    tagged(sample, tmp_path, capsys)
    folder = tmp_path / "out"
    folder.mkdir()
    assert main(["plan", *(a.format(model=sample) for a in action), "-o", str(folder)]) == 2
    assert_one_error(capsys, f"-o {folder}: is a folder")
    assert list(folder.iterdir()) == []


def test_a_schedule_past_the_year_9999_is_refused_and_the_model_kept(sample, tmp_path, capsys):
    original = tagged(sample, tmp_path, capsys)
    assert main(["plan", "to-schedule", str(sample), "--start", "9999-12-31"]) == 2
    assert_one_error(capsys, "5 working days from 9999-12-31 run past the year 9999")
    assert sample.read_bytes() == original


def test_a_task_time_that_is_no_date_names_the_task(sample, capsys):
    text = sample.read_text()
    sample.write_text(text.replace("'P0Y0M1DT16H0M0S','2010-09-20T08:00:00'", "'P0Y0M1DT16H0M0S','garbage-date'"))
    assert main(["plan", "derive", str(sample), "--from", "schedule"]) == 2
    assert_one_error(capsys, "task 'Ground Level' (0HSpq15hDC2R2RlJos8Ql5): ScheduleStart 'garbage-date' "
                             "is not an ISO 8601 date-time")


def test_a_mapping_that_names_another_models_element_is_one_error_line(tmp_path, capsys):
    import ifcopenshell.api.project
    import ifcopenshell.api.root

    model = ifcopenshell.api.project.create_file(version="IFC4")
    ifcopenshell.api.root.create_entity(model, ifc_class="IfcProject", name="Site")
    wall = ifcopenshell.api.root.create_entity(model, ifc_class="IfcWall", name="Wall")
    model.write(str(tmp_path / "site.ifc"))
    (tmp_path / "site.xml").write_text('<Project xmlns="http://schemas.microsoft.com/project"><Tasks>'
                                       "<Task><UID>7</UID><Name>Walls</Name></Task></Tasks></Project>")
    (tmp_path / "map.csv").write_text(f"GlobalId,TaskID\n{wall.GlobalId},7\n3Xq0elsewhere000000000,7\n")
    assert main(["plan", "derive", str(tmp_path / "site.ifc"), "--from", "schedule", "--msp",
                 str(tmp_path / "site.xml"), "--msp-map", str(tmp_path / "map.csv")]) == 2
    assert_one_error(capsys, "map.csv:3: 3Xq0elsewhere000000000 is not an element of the model")
