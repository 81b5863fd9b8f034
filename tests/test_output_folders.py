"""Output folders are checked before the long work that fills them starts."""

import pytest

from workface.core.io.output_folders import check_output_folder
from workface.errors import WorkfaceError


def test_an_output_folder_that_is_a_file_is_refused(tmp_path):
    (tmp_path / "docs").write_text("notes")
    with pytest.raises(WorkfaceError, match="the report folder .*docs is a file"):
        check_output_folder(tmp_path / "docs", "report folder")


def test_an_output_folder_under_a_file_cannot_be_made(tmp_path):
    (tmp_path / "notes.txt").write_text("notes")
    with pytest.raises(WorkfaceError, match="cannot make the output folder .*: .*notes.txt is a file"):
        check_output_folder(tmp_path / "notes.txt" / "report" / "photos")


def test_a_missing_output_folder_is_left_to_the_first_result_to_make(tmp_path):
    folder = tmp_path / "runs" / "first"
    assert check_output_folder(folder) == folder
    assert not (tmp_path / "runs").exists()


def test_an_existing_output_folder_passes(tmp_path):
    assert check_output_folder(tmp_path) == tmp_path
