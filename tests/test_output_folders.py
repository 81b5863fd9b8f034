"""Output folders are checked before the long work that fills them starts, and so are the folders Workface
replaces whole."""

import pytest

from workface.core.io.output_folders import check_output_folder, check_replaceable_folder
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


def test_a_folder_workface_replaces_whole_may_hold_only_the_files_it_writes(tmp_path):
    model = tmp_path / "asbuilt_sparse"
    assert check_replaceable_folder(model, {"cameras.txt", "images.txt"}) == model
    model.mkdir()
    (model / "cameras.txt").write_text("")
    assert check_replaceable_folder(model, {"cameras.txt", "images.txt"}) == model


def test_a_folder_workface_replaces_whole_is_refused_when_it_holds_the_users_files(tmp_path):
    model = tmp_path / "asbuilt_sparse"
    (model / "cameras.txt").mkdir(parents=True)
    (model / "notes.txt").write_text("mine")
    with pytest.raises(WorkfaceError, match=r"the sparse model folder .*asbuilt_sparse holds files Workface did not "
                                            r"write \(cameras.txt, notes.txt\)"):
        check_replaceable_folder(model, {"cameras.txt"}, "sparse model folder")


def test_a_file_where_workface_replaces_a_folder_is_refused(tmp_path):
    (tmp_path / "asbuilt_sparse").write_text("mine")
    with pytest.raises(WorkfaceError, match="asbuilt_sparse is not a folder Workface wrote"):
        check_replaceable_folder(tmp_path / "asbuilt_sparse", {"cameras.txt"})
