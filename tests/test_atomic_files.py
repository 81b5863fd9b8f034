"""Staged writes: a file or a folder is replaced whole or not at all, and what a killed writer left is
removed by the next write of the same target, never what a running writer or the user has there."""

import os

import pytest
from writer_processes import ended_process_id, running_process_id, umask

from workface.core.io.atomic_files import staged_folder, write_text_atomic
from workface.errors import WorkfaceError

MODEL_FILES = {"cameras.txt", "images.txt"}


def names(folder) -> list[str]:
    return sorted(os.listdir(folder))


def test_a_partial_file_of_a_killed_writer_is_removed_by_the_next_write_of_its_target(tmp_path):
    dead = ended_process_id()
    with running_process_id() as alive:
        kept = [f".asbuilt.{alive}.k2m9_x1q.partial.ply",  # a writer still at work
                f".asbuilt.{dead}.k2m9_x1q.partial.txt",  # the same stem, another file: asbuilt.txt
                f".asbuilt.5.{dead}.k2m9_x1q.partial.ply",  # staged for asbuilt.5.ply
                ".asbuilt.k2m9_x1q.partial.ply"]  # no process id: nothing proves it is abandoned
        for name in [f".asbuilt.{dead}.k2m9_x1q.partial.ply", *kept]:
            (tmp_path / name).write_text("half")
        write_text_atomic(tmp_path / "asbuilt.ply", "cloud")
        assert names(tmp_path) == sorted(["asbuilt.ply", *kept])


def test_a_folder_is_swapped_in_whole_with_the_mode_a_new_folder_gets(tmp_path):
    target = tmp_path / "asbuilt_sparse"
    with umask(0o002):
        with staged_folder(target, MODEL_FILES) as staged:
            (staged / "cameras.txt").write_text("first")
            assert not target.exists()
        with staged_folder(target, MODEL_FILES) as staged:
            (staged / "cameras.txt").write_text("second")
            assert (target / "cameras.txt").read_text() == "first"
    assert (target / "cameras.txt").read_text() == "second"
    assert target.stat().st_mode & 0o777 == 0o775
    assert names(tmp_path) == ["asbuilt_sparse"]


def test_a_folder_holding_files_workface_did_not_write_is_refused_and_left_as_it_is(tmp_path):
    target = tmp_path / "asbuilt_sparse"
    target.mkdir()
    (target / "cameras.txt").write_text("old model")
    (target / "notes.txt").write_text("mine")
    with pytest.raises(WorkfaceError, match="asbuilt_sparse holds files Workface did not write \\(notes.txt\\)"):
        with staged_folder(target, MODEL_FILES):
            pytest.fail("the folder should be refused before it is written")
    assert (target / "notes.txt").read_text() == "mine" and (target / "cameras.txt").read_text() == "old model"
    assert names(tmp_path) == ["asbuilt_sparse"]


def test_a_file_put_into_the_folder_while_the_new_one_is_written_stops_the_swap(tmp_path):
    target = tmp_path / "asbuilt_sparse"
    target.mkdir()
    with pytest.raises(WorkfaceError, match="holds files Workface did not write \\(notes.txt\\)"):
        with staged_folder(target, MODEL_FILES) as staged:
            (staged / "cameras.txt").write_text("new model")
            (target / "notes.txt").write_text("mine")
    assert names(target) == ["notes.txt"]
    assert names(tmp_path) == ["asbuilt_sparse"]


def test_a_failed_write_leaves_the_old_folder_and_nothing_staged(tmp_path):
    target = tmp_path / "asbuilt_sparse"
    with staged_folder(target, MODEL_FILES) as staged:
        (staged / "cameras.txt").write_text("old model")
    with pytest.raises(OSError):
        with staged_folder(target, MODEL_FILES) as staged:
            (staged / "cameras.txt").write_text("new model")
            raise OSError(28, "No space left on device")
    assert (target / "cameras.txt").read_text() == "old model"
    assert names(tmp_path) == ["asbuilt_sparse"]


def test_the_folders_a_killed_writer_staged_are_removed_by_the_next_write_of_the_folder(tmp_path):
    dead = ended_process_id()
    with running_process_id() as alive:
        for name in (f".asbuilt_sparse.{dead}.k2m9_x1q.partial", f".asbuilt_sparse.{dead}.p0w3n_2z.replaced",
                     f".asbuilt_sparse.{alive}.k2m9_x1q.partial"):
            (tmp_path / name).mkdir()
            (tmp_path / name / "cameras.txt").write_text("half")
        with staged_folder(tmp_path / "asbuilt_sparse", MODEL_FILES) as staged:
            (staged / "cameras.txt").write_text("model")
        assert names(tmp_path) == sorted(["asbuilt_sparse", f".asbuilt_sparse.{alive}.k2m9_x1q.partial"])
