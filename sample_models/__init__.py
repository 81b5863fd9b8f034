"""Parametric masonry sample models built with cadquery and written as IFC4."""

from pathlib import Path

SAMPLE_DIR = Path(__file__).resolve().parent
# The committed files, as ``workface sample <kind> -o <file>`` writes them with the default seed.
SAMPLE_FILES = {"foundation": SAMPLE_DIR / "foundation.ifc", "cmu-corner": SAMPLE_DIR / "cmu_corner.ifc",
                "house": SAMPLE_DIR / "house.ifc"}
