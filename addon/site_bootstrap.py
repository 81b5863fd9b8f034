"""Make the project's packages importable inside a Blender that was not installed with them.

Debian's ``blender`` runs on the system Python and knows nothing of the project's virtual
environment. A script run with ``blender -b --python SCRIPT`` executes this file first
(``runpy.run_path``), which adds the venv's site-packages with ``site.addsitedir`` so that its
``.pth`` files, including the editable install of ``workface``, take effect.

The venv is ``$WORKFACE_VENV`` if set, else the ``.venv`` folder of the checkout holding this file.
"""

import os
import site
import sys
from pathlib import Path


def find_venv() -> Path:
    override = os.environ.get("WORKFACE_VENV")
    if override:
        return Path(override)
    return Path(__file__).resolve().parents[1] / ".venv"


def add_project_site_packages() -> None:
    venv = find_venv()
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    site_packages = venv / "lib" / version / "site-packages"
    if not site_packages.is_dir():
        raise SystemExit(f"workface: error: no virtual environment at {venv} (run `make setup`, or set WORKFACE_VENV)")
    # Prepend so the venv's pinned numpy wins over the one the system Python ships.
    before = list(sys.path)
    site.addsitedir(str(site_packages))
    added = [p for p in sys.path if p not in before]
    sys.path[:] = added + before


if __name__ == "__main__" or __name__ == "<run_path>":
    add_project_site_packages()
