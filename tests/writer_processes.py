"""Process ids to stamp staged leftovers with: one of a writer that has ended, one of a writer still running."""

import contextlib
import os
import subprocess
from collections.abc import Iterator


def ended_process_id() -> int:
    """The id of a process that has run and ended (and been reaped, so no process has it)."""
    process = subprocess.Popen(["true"])
    process.wait()
    return process.pid


@contextlib.contextmanager
def running_process_id() -> Iterator[int]:
    """The id of a process that runs while the block does."""
    process = subprocess.Popen(["sleep", "600"])
    try:
        yield process.pid
    finally:
        process.kill()
        process.wait()


@contextlib.contextmanager
def umask(mask: int) -> Iterator[None]:
    """Run the block under ``mask`` (users differ: 0o022 is common, 0o002 on shared machines)."""
    previous = os.umask(mask)
    try:
        yield
    finally:
        os.umask(previous)
