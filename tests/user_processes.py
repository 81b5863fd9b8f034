"""Run ``workface`` in a child process under the limits an ordinary user meets: file permissions and a full disk.

The suite may run as root, whom file modes do not stop; the child then runs without the two
capabilities that let root read and write past them (``setpriv``, from util-linux), so a file
with mode 000 is as unreadable to it as to anyone else. A full disk is stood in for by a file
size limit (``RLIMIT_FSIZE``): writes past it fail with an OSError (EFBIG), as they would with
ENOSPC, without needing a small filesystem to fill.
"""

import os
import resource
import shutil
import subprocess
import sys

import pytest

#: Capabilities that let root bypass file modes.
_FILE_MODE_OVERRIDES = "-dac_override,-dac_read_search"


def run_as_user(*arguments: str, file_size_limit: int | None = None, stdout=subprocess.PIPE,
                timeout: float = 120) -> subprocess.CompletedProcess:
    """``workface *arguments`` bound by file modes (even as root) and by ``file_size_limit`` bytes per file."""
    command = [sys.executable, "-m", "workface", *arguments]
    if os.geteuid() == 0:
        setpriv = shutil.which("setpriv")
        if setpriv is None:
            pytest.fail("setpriv (util-linux) is needed to test file permissions as root")
        command = [setpriv, f"--bounding-set={_FILE_MODE_OVERRIDES}", *command]

    def limit_file_size():
        if file_size_limit is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (file_size_limit, file_size_limit))

    return subprocess.run(command, stdout=stdout, stderr=subprocess.PIPE, text=True, timeout=timeout,
                          preexec_fn=limit_file_size)


def assert_one_error_line(result: subprocess.CompletedProcess, *fragments: str) -> None:
    """Exit code 2 and exactly one ``workface: error:`` line on stderr holding every fragment, no traceback."""
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith("workface: error: ") and result.stderr.count("\n") == 1, result.stderr
    for fragment in fragments:
        assert fragment in result.stderr
