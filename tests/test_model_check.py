"""``workface check``: workface.ids, run with ifctester, says whether a model has what detection needs."""

import re
import shutil

import ifcopenshell
import ifcopenshell.api.pset
import ifctester.ids
import pytest

from workface.cli import main
from workface.ifc_tools.model_check import WORKFACE_IDS, check_model, write_html_report
from workface.ifc_tools.tags import PLAN_PSET, STEP_PROPERTY


def test_workface_ids_is_a_valid_ids_1_0_document_shipped_with_the_package():
    ids = ifctester.ids.open(str(WORKFACE_IDS), validate=True)
    assert [spec.name for spec in ids.specifications] == ["Body geometry", "Material", "Plan step",
                                                          "Steps are positive integers"]


@pytest.mark.parametrize("name", ["cmu_corner.ifc", pytest.param("foundation.ifc", marks=pytest.mark.slow),
                                  pytest.param("house.ifc", marks=pytest.mark.slow)])
def test_the_sample_models_pass(sample_dir, capsys, name):
    assert main(["check", str(sample_dir / name)]) == 0
    out = capsys.readouterr().out
    assert out.count("pass  ") == 4 and "FAIL" not in out
    assert out.rstrip().endswith("passes all 4 specifications of workface.ids")


def test_ifc_open_house_fails_and_the_summary_names_the_failures(data_dir, capsys):
    assert main(["check", str(data_dir / "IfcOpenHouse_IFC4.ifc")]) == 1
    out = capsys.readouterr().out
    assert "FAIL  Body geometry: 6 of 40 elements: Roof (1C6JH2QOP0lwj7ou2leSLH)" in out
    assert "FAIL  Material: 36 of 40 elements: Footing (2W4bl$KK1Brv_UEOkAThqU), Roof" in out
    assert "FAIL  Plan step: 40 of 40 elements: South wall (3g46_woBL6sugXeY5_WP6n)" in out
    assert "why: The required property set does not exist" in out
    assert "fix: Tag the element with Workface_Plan.Step" in out
    assert out.rstrip().endswith("fails 3 of 4 specifications of workface.ids")


def test_elements_that_are_task_outputs_need_no_plan_step(data_dir):
    # The buildingSMART 4D sample: no Workface_Plan.Step anywhere, every element the output of a task.
    check = check_model(ifcopenshell.open(data_dir / "construction-scheduling-task_IFC4.ifc"))
    assert check.passed
    assert [(spec.name, spec.applicable) for spec in check.specifications][2] == ("Plan step", 5)


def test_a_step_that_is_not_a_positive_integer_fails(sample_dir):
    model = ifcopenshell.open(sample_dir / "cmu_corner.ifc")
    element = model.by_type("IfcBuildingElementPart")[0]
    pset = next(definition.RelatingPropertyDefinition for definition in element.IsDefinedBy
                if definition.RelatingPropertyDefinition.Name == PLAN_PSET)
    ifcopenshell.api.pset.edit_pset(model, pset=pset, properties={STEP_PROPERTY: 0})
    check = check_model(model)
    assert [spec.name for spec in check.failed] == ["Steps are positive integers"]
    assert [failure.global_id for failure in check.failed[0].failures] == [element.GlobalId]


def test_the_html_report_is_written_and_counts_the_excused_task_outputs_as_passing(data_dir, tmp_path, capsys):
    report = tmp_path / "reports" / "check.html"
    model = shutil.copy(data_dir / "construction-scheduling-task_IFC4.ifc", tmp_path / "model.ifc")
    assert main(["check", str(model), "--html", str(report)]) == 0
    text = " ".join(re.sub(r"<[^>]+>", " ", report.read_text()).split())
    assert "Summary 100% Pass Specifications passed: 4 / 4" in text
    plan_step = text.split("Plan step Detection walks", 1)[1].split("Steps are positive integers", 1)[0]
    assert "Elements passed: 5 / 5" in plan_step
    assert [path.name for path in report.parent.iterdir()] == ["check.html"]


def test_a_file_that_cannot_be_read_exits_with_2(tmp_path, capsys):
    path = tmp_path / "broken.ifc"
    path.write_text("ISO-10303-21;\nHEADER;\nFILE_SCHEMA(('IFC4'));\nENDSEC;\nDATA;\n#1=IFCWALL(")
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("workface: error: ") and "truncated" in err


def test_write_html_report_replaces_an_old_report_whole(data_dir, tmp_path):
    report = tmp_path / "check.html"
    report.write_text("old report")
    write_html_report(check_model(ifcopenshell.open(data_dir / "IfcOpenHouse_IFC4.ifc")), report)
    text = report.read_text()
    assert "IfcTester" in text and text.rstrip().endswith("</html>")


def test_an_html_report_path_that_is_a_folder_is_refused_before_the_check(sample_dir, tmp_path, capsys):
    folder = tmp_path / "report.html"
    folder.mkdir()
    assert main(["check", str(sample_dir / "cmu_corner.ifc"), "--html", str(folder)]) == 2
    assert capsys.readouterr().err == f"workface: error: --html {folder}: is a folder; give the name of the report " \
                                      "file to write\n"
    assert list(folder.iterdir()) == []
