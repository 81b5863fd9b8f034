"""COLMAP's log lines in a file of the detection's report folder, not in the terminal Blender runs in.

COLMAP (through pycolmap) logs with glog, which by default writes every line to stderr as well:
hundreds of lines per detection. Routed here, they go to ``<report folder>/colmap.log.<date-time>.<pid>``
(glog adds the date, time and process id) and only errors still reach the terminal.
"""

from pathlib import Path

LOG_PREFIX = "colmap.log."


def route_to(folder: Path) -> Path:
    """Send COLMAP's log lines of every level to a file in ``folder``; return the file's name prefix."""
    import pycolmap

    logging = pycolmap.logging
    folder.mkdir(parents=True, exist_ok=True)
    logging.logtostderr = False
    logging.alsologtostderr = False
    logging.stderrthreshold = 2  # glog's ERROR
    prefix = folder / LOG_PREFIX
    # glog writes a line of one level to the files of that level and those below: INFO's file gets all of them.
    logging.set_log_destination(logging.INFO, str(prefix))
    for level in (logging.WARNING, logging.ERROR, logging.FATAL):
        logging.set_log_destination(level, "")
    return prefix


def log_files(folder: Path) -> list[Path]:
    """The COLMAP log files in ``folder``, oldest first."""
    return sorted(folder.glob(f"{LOG_PREFIX}*"))
