"""Opening IFC files with clear errors, and saving them atomically."""

import shutil
import signal
import subprocess
import sys
import textwrap

import pytest

from workface.errors import WorkfaceError
from workface.ifc_tools.model_io import is_supported_schema, open_ifc, save_ifc_atomic

SMALL_MODEL = "construction-scheduling-task_IFC4.ifc"


@pytest.fixture
def model_copy(data_dir, tmp_path):
    path = tmp_path / SMALL_MODEL
    shutil.copy(data_dir / SMALL_MODEL, path)
    return path


@pytest.mark.parametrize(
    "name, schema",
    [
        ("construction-scheduling-task_IFC4.ifc", "IFC4"),
        ("construction-scheduling-task_IFC4X3.ifc", "IFC4X3"),
        ("schependomlaan-YTONG-Kavel-01.ifc", "IFC2X3"),
    ],
)
def test_supported_schemas_open(data_dir, name, schema):
    assert open_ifc(data_dir / name).schema == schema


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(WorkfaceError, match="no such file"):
        open_ifc(tmp_path / "absent.ifc")


def test_non_ifc_file_is_rejected(tmp_path):
    path = tmp_path / "notes.ifc"
    path.write_text("this is a text file, not a model\n")
    with pytest.raises(WorkfaceError, match="not an IFC file"):
        open_ifc(path)


def test_truncated_file_is_rejected(model_copy):
    data = model_copy.read_bytes()
    model_copy.write_bytes(data[: len(data) // 2])
    with pytest.raises(WorkfaceError, match="truncated"):
        open_ifc(model_copy)


def test_unsupported_schema_is_rejected(model_copy):
    text = model_copy.read_text()
    assert "FILE_SCHEMA(('IFC4'))" in text
    model_copy.write_text(text.replace("FILE_SCHEMA(('IFC4'))", "FILE_SCHEMA(('IFC2X2_FINAL'))"))
    with pytest.raises(WorkfaceError, match="unsupported IFC schema IFC2X2_FINAL"):
        open_ifc(model_copy)


def test_a_body_of_another_schema_than_the_header_is_rejected(model_copy):
    # ifcopenshell drops the instances the header's schema lacks: the walls would load without materials.
    text = model_copy.read_text()
    model_copy.write_text(text.replace("FILE_SCHEMA(('IFC4'))", "FILE_SCHEMA(('IFC2X3'))"))
    with pytest.raises(WorkfaceError, match=r"the header says IFC2X3, but 7 entity types of the file are not in "
                                            r"that schema: IFCMATERIALLAYERWITHOFFSETS, .* and 2 more; they all "
                                            r"are IFC4 entities"):
        open_ifc(model_copy)


def test_schema_releases_are_recognised():
    assert is_supported_schema("IFC4X3_ADD2")
    assert not is_supported_schema("IFC2X2_FINAL")
    assert not is_supported_schema("IFC4X")


def test_save_writes_a_readable_model_and_keeps_a_backup(model_copy):
    original = model_copy.read_bytes()
    model = open_ifc(model_copy)
    model.by_type("IfcWall")[0].Name = "renamed wall"
    assert save_ifc_atomic(model, model_copy) == model_copy
    assert (model_copy.parent / (model_copy.name + ".bak")).read_bytes() == original
    assert open_ifc(model_copy).by_type("IfcWall")[0].Name == "renamed wall"
    assert not list(model_copy.parent.glob(".*workface-saving"))


def test_save_without_backup_leaves_no_bak(model_copy):
    save_ifc_atomic(open_ifc(model_copy), model_copy, backup=False)
    assert not (model_copy.parent / (model_copy.name + ".bak")).exists()


def test_save_to_a_new_file_makes_no_backup(model_copy, tmp_path):
    target = tmp_path / "new.ifc"
    save_ifc_atomic(open_ifc(model_copy), target)
    assert open_ifc(target).schema == "IFC4"
    assert not (tmp_path / "new.ifc.bak").exists()


def test_save_into_missing_folder_is_a_clear_error(model_copy, tmp_path):
    with pytest.raises(WorkfaceError, match="does not exist"):
        save_ifc_atomic(open_ifc(model_copy), tmp_path / "nowhere" / "out.ifc")


def test_saving_to_a_link_writes_the_file_it_points_to_and_keeps_the_link(model_copy, tmp_path):
    link = tmp_path / "current.ifc"
    link.symlink_to(model_copy)
    original = model_copy.read_bytes()
    model = open_ifc(link)
    model.by_type("IfcWall")[0].Name = "renamed wall"
    assert save_ifc_atomic(model, link) == link
    assert link.is_symlink() and link.resolve() == model_copy
    assert open_ifc(model_copy).by_type("IfcWall")[0].Name == "renamed wall"
    assert (model_copy.parent / (model_copy.name + ".bak")).read_bytes() == original
    assert not (tmp_path / "current.ifc.bak").exists()


def test_a_folder_in_the_backup_place_is_refused_before_anything_is_written(model_copy):
    original = model_copy.read_bytes()
    (model_copy.parent / (model_copy.name + ".bak")).mkdir()
    model = open_ifc(model_copy)
    with pytest.raises(WorkfaceError, match=r"\.ifc\.bak: exists and is not a file.*--no-backup"):
        save_ifc_atomic(model, model_copy)
    assert model_copy.read_bytes() == original
    assert sorted(path.name for path in model_copy.parent.iterdir()) == [SMALL_MODEL, SMALL_MODEL + ".bak"]
    save_ifc_atomic(model, model_copy, backup=False)


# The child process saves for real; it only pauses at one point of the save (announcing it on
# stdout) so that the parent can SIGKILL it there.
_KILLED_SAVER = textwrap.dedent(
    """
    import os, sys, time
    from workface.ifc_tools import model_io
    pause_at = sys.argv[2]
    real = getattr(os, pause_at)

    def pausing(*args):
        if pause_at == "write":
            real(args[0], args[1][: len(args[1]) // 2])
        print("paused", flush=True)
        time.sleep(60)
        return real(*args)

    setattr(os, pause_at, pausing)
    model = model_io.open_ifc(sys.argv[1])
    model.by_type("IfcWall")[0].Name = "never saved"
    model_io.save_ifc_atomic(model, sys.argv[1])
    """
)


@pytest.mark.parametrize("pause_at", ["write", "replace"])
def test_save_killed_midway_leaves_the_original_intact(model_copy, pause_at):
    original = model_copy.read_bytes()
    child = subprocess.Popen(
        [sys.executable, "-c", _KILLED_SAVER, str(model_copy), pause_at], stdout=subprocess.PIPE, text=True
    )
    try:
        assert child.stdout.readline().strip() == "paused"
        assert list(model_copy.parent.glob(".*workface-saving")), "the save should be under way"
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL
    assert model_copy.read_bytes() == original
    assert open_ifc(model_copy).by_type("IfcWall")[0].Name != "never saved"


def test_next_save_removes_what_a_killed_save_left(model_copy):
    leftover = model_copy.parent / f".{model_copy.name}.999999999.abcd.workface-saving"
    leftover.write_text("half a model")
    save_ifc_atomic(open_ifc(model_copy), model_copy)
    assert not leftover.exists()


def test_saved_model_passes_validation_like_the_input(data_dir, tmp_path):
    import ifcopenshell.validate

    target = tmp_path / "saved.ifc"
    save_ifc_atomic(open_ifc(data_dir / "schependomlaan-XELLA-3e-verdieping.ifc"), target)
    logger = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(ifcopenshell.open(str(target)), logger)
    assert logger.statements == []
