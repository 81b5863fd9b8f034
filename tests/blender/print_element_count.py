"""Run by Debian's ``blender -b``: load an IFC model through workface.ifc_tools and print its element count.

Usage: blender -b --factory-startup --python-exit-code 1 --python print_element_count.py -- MODEL.ifc
Any exception (e.g. a bad model path) propagates, so Blender exits with code 1.
"""

import runpy
import sys
from pathlib import Path

runpy.run_path(str(Path(__file__).resolve().parents[2] / "addon" / "site_bootstrap.py"))

from workface.ifc_tools.elements import load_elements  # noqa: E402  (needs the venv on sys.path first)


def main(argv: list[str]) -> None:
    (model_path,) = argv
    elements = load_elements(model_path)
    with_geometry = sum(element.has_geometry for element in elements)
    print(f"workface elements: {len(elements)} (with geometry: {with_geometry})")


main(sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else [])
