"""A report folder never mixes two runs, and holds the user's files too.

Whatever stops a run while it writes its report (a full disk, SIGTERM, SIGKILL), the folder shows
the old report whole or the new one complete; the folder's other files (the cloud of `workface run`,
the add-on's model snapshot, the user's notes) are left as they are.
"""

import contextlib
import os
import random
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_report import ELEMENTS, PROBABILITY, board
from writer_processes import ended_process_id, running_process_id

from workface.core.detection.delivery import plan_delivery
from workface.core.io.file_sets import current_set
from workface.core.io.report import REPORT_SET_NAME, write_report
from workface.errors import WorkfaceError

TESTS = Path(__file__).parent
OLD = board(1, PROBABILITY)
# Other probabilities too, so that every file of the new report differs from the old one's.
NEW = board(2, np.round(PROBABILITY / 2, 4))


def write(folder: Path, progress, **options) -> dict:
    return write_report(folder, progress, ELEMENTS, plan_delivery(ELEMENTS, progress.current_step, 3), **options)


def shown(folder: Path) -> dict[str, bytes]:
    """What a reader finds in ``folder``: each visible file's bytes."""
    return {name: (folder / name).read_bytes() for name in sorted(os.listdir(folder))
            if not name.startswith(".") and (folder / name).is_file()}


def hidden(folder: Path) -> list[str]:
    return sorted(name for name in os.listdir(folder) if name.startswith("."))


@pytest.fixture(scope="module")
def reports(tmp_path_factory) -> dict[str, dict[str, bytes]]:
    """The files of the old and of the new report, each written alone into a folder of its own."""
    folder = tmp_path_factory.mktemp("reports")
    for name, progress in (("old", OLD), ("new", NEW)):
        write(folder / name, progress)
    return {name: shown(folder / name) for name in ("old", "new")}


@contextlib.contextmanager
def disk_full_after(size: int):
    """Writes beyond ``size`` bytes of a file fail (EFBIG) in the block, as on a disk that fills up."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (size, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))


def test_a_disk_that_fills_up_in_the_middle_of_the_report_leaves_the_old_report_whole(tmp_path, reports):
    write(tmp_path, OLD)
    # board.csv (about 150 bytes) is written, board.png (about 26 kB) is not.
    with disk_full_after(4096), pytest.raises(WorkfaceError, match="cannot write the report in .*File too large"):
        write(tmp_path, NEW)
    assert shown(tmp_path) == reports["old"]
    assert hidden(tmp_path) == [f".{REPORT_SET_NAME}", current_set(tmp_path, REPORT_SET_NAME)]


KILLED_WRITER = """
import itertools, sys
sys.path.insert(0, sys.argv[2])
from test_report_folder import NEW, OLD, write
for index in itertools.count():
    write(sys.argv[1], (OLD, NEW)[index % 2])
    print(index, flush=True)
"""


@pytest.mark.slow
def test_a_writer_killed_at_any_moment_leaves_one_whole_report_and_the_next_clears_what_it_left(tmp_path, reports):
    writer = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(tmp_path), str(TESTS)],
                              stdout=subprocess.PIPE, text=True)
    try:
        writer.stdout.readline()
        time.sleep(random.uniform(0.0, 1.5))
    finally:
        writer.kill()
        writer.wait()
    assert shown(tmp_path) in (reports["old"], reports["new"])
    write(tmp_path, OLD)
    assert shown(tmp_path) == reports["old"]
    assert hidden(tmp_path) == [f".{REPORT_SET_NAME}", current_set(tmp_path, REPORT_SET_NAME)]


def test_a_new_report_replaces_every_file_of_the_old_one_and_leaves_the_folders_other_files(tmp_path, reports):
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "model.ifc").write_text("the add-on's snapshot")
    write(tmp_path, OLD)
    assert (tmp_path / "model.ifc").read_text() == "the add-on's snapshot"
    write(tmp_path, NEW, more_files={"model.ifc": lambda path: path.write_text("the model with progress")})
    assert shown(tmp_path) == {**reports["new"], "model.ifc": b"the model with progress", "notes.txt": b"mine"}
    # A file of the last report that this one does not write is not left beside it.
    write(tmp_path, OLD)
    assert shown(tmp_path) == {**reports["old"], "notes.txt": b"mine"}


def test_the_plain_files_of_a_report_written_before_are_replaced_with_it(tmp_path, reports):
    for name in ("report.json", "board.csv", "tasks.png"):
        (tmp_path / name).write_text(f"an earlier {name}")
    (tmp_path / "notes.txt").write_text("mine")
    write(tmp_path, NEW)
    assert shown(tmp_path) == {**reports["new"], "notes.txt": b"mine"}


def test_what_killed_writers_left_is_removed_and_a_running_writers_set_kept(tmp_path, reports):
    dead = ended_process_id()
    write(tmp_path, OLD)
    # The report as a writer that has ended leaves it: its set is current, and stays so until the next one.
    shown_set = f".{REPORT_SET_NAME}.{dead}.k2m9_x1q.set"
    (tmp_path / current_set(tmp_path, REPORT_SET_NAME)).rename(tmp_path / shown_set)
    (tmp_path / f".{REPORT_SET_NAME}").unlink()
    (tmp_path / f".{REPORT_SET_NAME}").symlink_to(shown_set)
    assert shown(tmp_path) == reports["old"]
    with running_process_id() as alive:
        (tmp_path / f".{REPORT_SET_NAME}.{dead}.p0w3n_2z.set").mkdir()
        (tmp_path / f".{REPORT_SET_NAME}.{dead}.p0w3n_2z.set" / "board.csv").write_text("half")
        (tmp_path / f".{REPORT_SET_NAME}.{dead}.a81c2f09.link").symlink_to(f".{REPORT_SET_NAME}.{dead}.p0w3n_2z.set")
        (tmp_path / f".{REPORT_SET_NAME}.{alive}.x7f3k_q0.set").mkdir()
        write(tmp_path, NEW)
        assert sorted(hidden(tmp_path)) == sorted([f".{REPORT_SET_NAME}", current_set(tmp_path, REPORT_SET_NAME),
                                                   f".{REPORT_SET_NAME}.{alive}.x7f3k_q0.set"])
    assert shown(tmp_path) == reports["new"]
