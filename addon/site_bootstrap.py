"""Make the project's packages importable inside a Blender that was not installed with them.

Debian's ``blender`` runs on the system Python and knows nothing of the project's virtual
environment. ``add_project_site_packages`` adds the venv's site-packages with ``site.addsitedir``
so that its ``.pth`` files, including the editable install of ``workface``, take effect.

The venv is the one the caller names (the add-on's preference), else ``$WORKFACE_VENV``, else the
``.venv`` folder of the checkout holding this file. Enabling the add-on calls
:func:`missing_environment` and, when the venv is missing, says so in its panel and keeps Blender
running; a script run with ``blender -b --python SCRIPT`` executes this file first
(``runpy.run_path``) and exits with the same message, as a command line tool does.
"""

import os
import site
import sys
from pathlib import Path

ENVIRONMENT_VARIABLE = "WORKFACE_VENV"


def find_venv(preferred: str | os.PathLike | None = None) -> Path:
    """The virtual environment to use: ``preferred``, else ``$WORKFACE_VENV``, else the checkout's ``.venv``."""
    if preferred:
        return Path(os.path.expanduser(str(preferred)))
    override = os.environ.get(ENVIRONMENT_VARIABLE)
    if override:
        return Path(override)
    return Path(__file__).resolve().parents[1] / ".venv"


def site_packages_of(venv: Path) -> Path:
    """The site-packages folder of ``venv`` for the running Python's version."""
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    return venv / "lib" / version / "site-packages"


def missing_environment(preferred: str | os.PathLike | None = None) -> str | None:
    """Add the venv's site-packages to ``sys.path`` if it exists; else say what is missing (None when found)."""
    venv = find_venv(preferred)
    site_packages = site_packages_of(venv)
    if not site_packages.is_dir():
        version = f"{sys.version_info.major}.{sys.version_info.minor}"
        return f"no Python {version} virtual environment at {venv}"
    if str(site_packages) in sys.path:
        return None
    # Prepend so the venv's pinned numpy wins over the one the system Python ships.
    before = list(sys.path)
    site.addsitedir(str(site_packages))
    added = [p for p in sys.path if p not in before]
    sys.path[:] = added + before
    return None


def add_project_site_packages() -> None:
    """What a script run by ``blender -b --python`` needs first: the venv on ``sys.path``, or exit saying why."""
    problem = missing_environment()
    if problem is not None:
        raise SystemExit(f"workface: error: {problem} (run `make setup`, or set {ENVIRONMENT_VARIABLE})")


if __name__ == "__main__" or __name__ == "<run_path>":
    add_project_site_packages()
