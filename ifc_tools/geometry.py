"""World-coordinate triangle meshes of IFC elements, tessellated by ifcopenshell's geometry iterator.

Two geometry libraries are used in turn. ``cgal-simple`` is several times faster than the default
``opencascade`` and gives the same triangles where it succeeds (``tests/test_elements.py`` checks
this), but it fails on some shapes: many elements with openings (in the generated bench model, every
wall with a window hole), two IfcOpenHouse walls, eight Schependomlaan building element parts.
It then yields nothing or an empty mesh, and those elements are tessellated again with
``opencascade``. ``bench/bench_load.py`` measures both.

Vertices are in metres (the iterator converts file units to SI) in the model's world frame.
"""

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import ifcopenshell
import ifcopenshell.geom
import numpy as np

from workface.core.progress import ProgressCallback, report

FAST_LIBRARY = "cgal-simple"
FALLBACK_LIBRARY = "opencascade"
GEOMETRY_LIBRARIES = (FAST_LIBRARY, FALLBACK_LIBRARY)


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh: ``vertices`` (n, 3) float64 world metres, ``faces`` (m, 3) int64 vertex indices."""

    vertices: np.ndarray
    faces: np.ndarray


def worker_threads() -> int:
    """Threads for the iterator: the machine's cores, at most 2, so parallel jobs do not starve."""
    return max(1, min(2, os.cpu_count() or 1))


def tessellate(
    model: ifcopenshell.file,
    products: Sequence[ifcopenshell.entity_instance],
    library: str | None = None,
    progress: ProgressCallback | None = None,
) -> dict[int, Mesh]:
    """Meshes of ``products``, keyed by STEP id; products without body geometry are absent.

    With ``library=None`` the fast library runs first and the fallback library retries what it
    could not mesh. Naming one library uses only that one (the bench and tests compare them).
    """
    if library is not None:
        return _run_iterator(model, products, library, progress, 0.0, 1.0)
    meshes = _run_iterator(model, products, FAST_LIBRARY, progress, 0.0, 0.8)
    missing = [product for product in products if product.id() not in meshes]
    if missing:
        meshes.update(_run_iterator(model, missing, FALLBACK_LIBRARY, progress, 0.8, 1.0))
    report(progress, 1.0, "tessellated")
    return meshes


def _run_iterator(
    model: ifcopenshell.file,
    products: Sequence[ifcopenshell.entity_instance],
    library: str,
    progress: ProgressCallback | None,
    start: float,
    end: float,
) -> dict[int, Mesh]:
    if library not in GEOMETRY_LIBRARIES:
        raise ValueError(f"unknown geometry library {library!r}; use one of {GEOMETRY_LIBRARIES}")
    meshes: dict[int, Mesh] = {}
    if not products:
        return meshes
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    iterator = ifcopenshell.geom.iterator(
        settings, model, worker_threads(), include=list(products), geometry_library=library
    )
    report(progress, start, f"tessellating ({library})")
    if not iterator.initialize():
        return meshes
    # About a hundred progress reports per pass: one per shape would flood a log for big models.
    every = max(1, len(products) // 100)
    for count, shape in enumerate(_shapes(iterator), start=1):
        mesh = _mesh_of(shape.geometry)
        if mesh is not None:
            meshes[shape.id] = mesh
        if count % every == 0:
            report(progress, start + (end - start) * count / len(products), f"tessellating ({library})")
    return meshes


def _shapes(iterator: ifcopenshell.geom.iterator) -> Iterable:
    while True:
        yield iterator.get()
        if not iterator.next():
            return


def _mesh_of(geometry) -> Mesh | None:
    """Copy the iterator's buffers into numpy arrays (no per-vertex Python); None for an empty mesh."""
    vertices = np.frombuffer(geometry.verts_buffer, dtype=np.float64).reshape(-1, 3).copy()
    faces = np.frombuffer(geometry.faces_buffer, dtype=np.int32).reshape(-1, 3).astype(np.int64)
    if len(vertices) == 0 or len(faces) == 0:
        return None
    return Mesh(vertices, faces)
