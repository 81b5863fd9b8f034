"""The ``workface`` command.

Each public module in this package is one subcommand. It defines
``add_parser(subparsers)``, which adds its parser and sets ``func(args) -> int`` as default.
"""

import argparse
import importlib
import pkgutil
import signal
import sys

from workface import __version__
from workface.errors import WorkfaceError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="workface",
        description="Stage construction materials from detected construction progress.",
    )
    parser.add_argument("--version", action="version", version=f"workface {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module_info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if module_info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{module_info.name}")
        module.add_parser(subparsers)
    return parser


class Terminated(BaseException):
    """SIGTERM arrived (a batch scheduler or ``kill`` stopping the job)."""


def _raise_terminated(signum, frame):
    raise Terminated


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    # SIGTERM unwinds like Ctrl-C, so temporary folders are removed and render workers stopped.
    # pycolmap's logging library takes SIGTERM over when it loads (to print a stack trace and
    # die), so it is loaded first.
    import pycolmap  # noqa: F401

    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        return int(args.func(args) or 0)
    except WorkfaceError as error:
        print(f"workface: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("workface: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("workface: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM
    finally:
        signal.signal(signal.SIGTERM, previous)
