"""``workface info`` and ``workface tag`` as a user runs them."""

import json
import shutil
import subprocess
import sys

import ifcopenshell
import ifcopenshell.validate
import pytest

from workface.cli import main
from workface.ifc_tools.elements import load_elements

MODEL = "construction-scheduling-task_IFC4.ifc"
WALL_IDS = ["26tmERtwL8G8UQn5BoglEh", "2qqyx9mIf27vQuEGt7ts8$"]
SLAB_ID = "20WrgxqpbDtferON_k1P2X"


@pytest.fixture
def model_path(data_dir, tmp_path):
    path = tmp_path / MODEL
    shutil.copy(data_dir / MODEL, path)
    return path


def _info_json(path, capsys) -> dict:
    capsys.readouterr()
    assert main(["info", str(path), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_info_json_counts_elements_by_class_material_and_step(model_path, capsys):
    summary = _info_json(model_path, capsys)
    assert summary["elements"] == 5
    assert summary["by_class"] == {"IfcWall": 4, "IfcSlab": 1}
    assert summary["by_material"] == {"Block (Nominal)": 4, "Concrete (Nominal)": 1}
    assert summary["by_step"] == {}
    assert len(summary["untagged"]) == 5
    assert summary["no_geometry"] == []
    low, high = summary["bbox"]
    assert all(lo < hi for lo, hi in zip(low, high))


def test_info_text_lists_counts_and_bounding_box(model_path, capsys):
    assert main(["info", str(model_path)]) == 0
    out = capsys.readouterr().out
    assert "5 elements" in out
    assert "4  IfcWall" in out and "1  Concrete (Nominal)" in out
    assert "untagged (no plan step): 5" in out
    assert "bounding box (m):" in out


def test_tag_sets_step_and_material_and_keeps_a_backup(model_path, capsys):
    original = model_path.read_bytes()
    assert main(["tag", str(model_path), "--step", "1", "--material", "CMU", "--category", "masonry",
                 "--ids", *WALL_IDS]) == 0
    assert (model_path.parent / (model_path.name + ".bak")).read_bytes() == original
    summary = _info_json(model_path, capsys)
    assert summary["by_step"] == {"1": 2}
    assert summary["by_material"]["CMU"] == 2
    assert len(summary["untagged"]) == 3


def test_tag_in_place_without_backup(model_path):
    assert main(["tag", str(model_path), "--step", "1", "--ids", SLAB_ID, "--no-backup"]) == 0
    assert not (model_path.parent / (model_path.name + ".bak")).exists()
    assert load_elements(model_path).by_id[SLAB_ID].step == 1


def test_tag_to_output_leaves_the_input_untouched(model_path, tmp_path):
    original = model_path.read_bytes()
    out = tmp_path / "tagged.ifc"
    assert main(["tag", str(model_path), "--material", "CMU", "--ids", *WALL_IDS, "-o", str(out)]) == 0
    assert model_path.read_bytes() == original
    assert not list(tmp_path.glob("*.bak"))
    elements = load_elements(out)
    assert [elements.by_id[i].material for i in WALL_IDS] == ["CMU", "CMU"]


def test_tag_reads_ids_from_a_file(model_path, tmp_path):
    ids_file = tmp_path / "ids.txt"
    ids_file.write_text(f"# the first two walls\n{WALL_IDS[0]}, {WALL_IDS[1]}\n{SLAB_ID}  # and the slab\n")
    assert main(["tag", str(model_path), "--step", "1", "--ids-from", str(ids_file)]) == 0
    elements = load_elements(model_path)
    assert sorted(e.global_id for e in elements if e.step == 1) == sorted([*WALL_IDS, SLAB_ID])


def test_tagged_file_passes_validation_like_its_input(model_path):
    assert main(["tag", str(model_path), "--step", "1", "--material", "Brick", "--ids", *WALL_IDS, SLAB_ID]) == 0
    for path in (model_path.parent / (model_path.name + ".bak"), model_path):
        logger = ifcopenshell.validate.json_logger()
        ifcopenshell.validate.validate(ifcopenshell.open(str(path)), logger)
        assert logger.statements == []


def _bad_files(tmp_path, data_dir):
    not_ifc = tmp_path / "photo.ifc"
    not_ifc.write_bytes(b"\x89PNG\r\n\x1a\n not a model")
    data = (data_dir / MODEL).read_bytes()
    truncated = tmp_path / "truncated.ifc"
    truncated.write_bytes(data[: len(data) * 2 // 3])
    old_schema = tmp_path / "ifc2x2.ifc"
    old_schema.write_bytes(data.replace(b"FILE_SCHEMA(('IFC4'))", b"FILE_SCHEMA(('IFC2X2_FINAL'))"))
    return {"not IFC": not_ifc, "truncated": truncated, "unsupported schema": old_schema,
            "missing": tmp_path / "missing.ifc"}


@pytest.mark.parametrize("command", [["info"], ["tag", "--step", "1", "--ids", SLAB_ID]])
@pytest.mark.slow
def test_bad_files_give_one_error_line_and_exit_code_2(tmp_path, data_dir, command):
    for kind, path in _bad_files(tmp_path, data_dir).items():
        argv = [command[0], str(path), *command[1:]]
        result = subprocess.run([sys.executable, "-m", "workface", *argv], capture_output=True, text=True, timeout=60)
        assert result.returncode == 2, kind
        assert result.stderr.count("\n") == 1 and result.stderr.startswith("workface: error: "), (kind, result.stderr)
        assert "Traceback" not in result.stderr


def test_tag_rejects_unknown_ids_and_changes_nothing(model_path, capsys):
    original = model_path.read_bytes()
    assert main(["tag", str(model_path), "--step", "1", "--ids", WALL_IDS[0], "0000000000000000000000"]) == 2
    assert "not elements of the model: 0000000000000000000000" in capsys.readouterr().err
    assert model_path.read_bytes() == original


def test_tag_needs_something_to_set(model_path, capsys):
    assert main(["tag", str(model_path), "--ids", SLAB_ID]) == 2
    assert "give --step and/or --material" in capsys.readouterr().err


@pytest.mark.parametrize("step", ["2147483647", "9223372036854775808"])
def test_tag_refuses_a_step_that_leaves_the_steps_below_it_empty(model_path, capsys, step):
    # One element at step 2147483647 made a plan of 2147483647 steps; past 2**63 ifcopenshell could not store it.
    original = model_path.read_bytes()
    assert main(["tag", str(model_path), "--step", step, "--ids", SLAB_ID]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"workface: error: step {step} would leave step(s) 1, 2, 3") and err.count("\n") == 1
    assert model_path.read_bytes() == original


def test_tag_takes_the_steps_in_order(model_path):
    assert main(["tag", str(model_path), "--step", "1", "--ids", SLAB_ID]) == 0
    assert main(["tag", str(model_path), "--step", "2", "--ids", *WALL_IDS]) == 0
    assert {e.global_id: e.step for e in load_elements(model_path) if e.step} == {SLAB_ID: 1, WALL_IDS[0]: 2,
                                                                                WALL_IDS[1]: 2}


def test_tag_refuses_a_model_whose_elements_share_a_global_id(model_path, capsys):
    text = model_path.read_text()
    model_path.write_text(text.replace(WALL_IDS[1], WALL_IDS[0]))
    original = model_path.read_bytes()
    assert main(["tag", str(model_path), "--step", "1", "--ids", WALL_IDS[0]]) == 2
    assert f"shared by several elements: {WALL_IDS[0]} (2 elements)" in capsys.readouterr().err
    assert model_path.read_bytes() == original
