"""Parametric masonry sample models built with cadquery and written as IFC4."""

from pathlib import Path

SAMPLE_DIR = Path(__file__).resolve().parent
