"""Bench: time to load IFC models into elements, and cgal-simple against opencascade in the same run.

For each model it times, as medians of ``--runs`` runs:
- tessellation of all physical elements with ``cgal-simple`` alone and with ``opencascade`` alone
  (the baseline: ifcopenshell's default library);
- ``load_elements`` from the file (parse + cgal-simple + opencascade retry + materials, storeys, steps),
  which is what ``workface info`` and the add-on do.

Models: the shipped Schependomlaan and IfcOpenHouse test files, and a generated duplex-sized IFC4
model (about 2 MB: storeys of walls on a grid, every eighth wall with an opening).

Run: ``.venv/bin/python bench/bench_load.py [--runs 5] [--walls 2000]``
"""

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import ifcopenshell
import ifcopenshell.api.aggregate
import ifcopenshell.api.context
import ifcopenshell.api.feature
import ifcopenshell.api.geometry
import ifcopenshell.api.root
import ifcopenshell.api.spatial
import ifcopenshell.api.unit
import ifcopenshell.util.unit

from workface.ifc_tools.elements import load_elements, physical_elements
from workface.ifc_tools.geometry import FALLBACK_LIBRARY, FAST_LIBRARY, tessellate, worker_threads
from workface.ifc_tools.model_io import save_ifc_atomic
from workface.ifc_tools.tags import set_material

REPO = Path(__file__).resolve().parents[1]
SHIPPED = [
    "schependomlaan-XELLA-3e-verdieping.ifc",
    "schependomlaan-YTONG-Kavel-01.ifc",
    "IfcOpenHouse_IFC4.ifc",
]
WALLS_PER_STOREY = 400


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="runs per measurement; the table shows medians")
    parser.add_argument("--walls", type=int, default=2000, help="walls of the generated duplex-sized model")
    args = parser.parse_args(argv)
    if args.runs < 1 or args.walls < 1:
        parser.error("--runs and --walls must be at least 1")
    with tempfile.TemporaryDirectory() as work:
        generated = Path(work) / f"generated-{args.walls}-walls_IFC4.ifc"
        write_wall_grid_model(generated, args.walls)
        paths = [REPO / "tests" / "data" / name for name in SHIPPED] + [generated]
        load_before = os.getloadavg()[0]
        rows = [measure(path, args.runs) for path in paths]
    print(f"IFC load times (wall-clock s unless CPU), medians of {args.runs} runs, "
          f"{worker_threads()} iterator threads, "
          f"ifcopenshell {ifcopenshell.version}; 1-min load average {load_before:.1f} before, "
          f"{os.getloadavg()[0]:.1f} after ({os.cpu_count()} cores)\n")
    print(format_table(rows))
    return 0


def measure(path: Path, runs: int) -> dict:
    """Median times (s) and mesh counts of one model."""
    model = ifcopenshell.open(str(path))
    products = physical_elements(model)
    times = {FAST_LIBRARY: [], FALLBACK_LIBRARY: [], "load_elements": [], "load_elements cpu": []}
    meshed = {}
    for _ in range(runs):
        for library in (FAST_LIBRARY, FALLBACK_LIBRARY):
            start = time.perf_counter()
            meshed[library] = len(tessellate(model, products, library=library))
            times[library].append(time.perf_counter() - start)
        start, cpu_start = time.perf_counter(), time.process_time()
        elements = load_elements(path)
        times["load_elements"].append(time.perf_counter() - start)
        times["load_elements cpu"].append(time.process_time() - cpu_start)
        meshed["load_elements"] = sum(e.has_geometry for e in elements)
    return {
        "model": path.name,
        "megabytes": path.stat().st_size / 1e6,
        "elements": len(products),
        "meshed": meshed,
        "seconds": {key: statistics.median(values) for key, values in times.items()},
    }


def format_table(rows: list[dict]) -> str:
    header = ("| model | MB | elements | meshes cgal / occ / load | cgal-simple s | opencascade s (baseline) "
              "| load_elements s | load_elements CPU s | occ / cgal | occ / load |")
    lines = [header, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for row in rows:
        s, m = row["seconds"], row["meshed"]
        lines.append(
            f"| {row['model']} | {row['megabytes']:.2f} | {row['elements']} "
            f"| {m[FAST_LIBRARY]} / {m[FALLBACK_LIBRARY]} / {m['load_elements']} "
            f"| {s[FAST_LIBRARY]:.3f} | {s[FALLBACK_LIBRARY]:.3f} | {s['load_elements']:.3f} "
            f"| {s['load_elements cpu']:.3f} "
            f"| {s[FALLBACK_LIBRARY] / s[FAST_LIBRARY]:.1f}x | {s[FALLBACK_LIBRARY] / s['load_elements']:.1f}x |"
        )
    return "\n".join(lines)


def write_wall_grid_model(path: Path, walls: int) -> None:
    """An IFC4 model of ``walls`` walls, 400 per storey on a grid; every eighth wall has an opening."""
    model = _new_project()
    body = ifcopenshell.api.context.add_context(
        model, context_type="Model", context_identifier="Body", target_view="MODEL_VIEW",
        parent=model.by_type("IfcGeometricRepresentationContext")[0],
    )
    building = model.by_type("IfcBuilding")[0]
    made = []
    for first in range(0, walls, WALLS_PER_STOREY):
        level = first // WALLS_PER_STOREY
        storey = ifcopenshell.api.root.create_entity(model, ifc_class="IfcBuildingStorey", name=f"Level {level}")
        ifcopenshell.api.aggregate.assign_object(model, products=[storey], relating_object=building)
        on_storey = [
            _wall(model, body, level, slot, with_opening=slot % 8 == 0)
            for slot in range(min(WALLS_PER_STOREY, walls - first))
        ]
        ifcopenshell.api.spatial.assign_container(model, products=on_storey, relating_structure=storey)
        made += on_storey
    set_material(model, made, "CMU", category="masonry")
    save_ifc_atomic(model, path, backup=False)


def _new_project() -> ifcopenshell.file:
    model = ifcopenshell.file(schema="IFC4")
    project = ifcopenshell.api.root.create_entity(model, ifc_class="IfcProject", name="bench")
    ifcopenshell.api.unit.assign_unit(model)
    ifcopenshell.api.context.add_context(model, context_type="Model")
    site = ifcopenshell.api.root.create_entity(model, ifc_class="IfcSite", name="site")
    building = ifcopenshell.api.root.create_entity(model, ifc_class="IfcBuilding", name="building")
    ifcopenshell.api.aggregate.assign_object(model, products=[site], relating_object=project)
    ifcopenshell.api.aggregate.assign_object(model, products=[building], relating_object=site)
    return model


def _placement(model, relative_to, offset_m: tuple[float, float, float]):
    # Raw placements: ifcopenshell.api's edit_object_placement inverts matrices per call and
    # would make generating the model slower than loading it. Offsets are metres, the file's
    # length unit is what assign_unit chose (millimetres).
    metres_per_unit = ifcopenshell.util.unit.calculate_unit_scale(model)
    origin = model.createIfcCartesianPoint(tuple(float(v) / metres_per_unit for v in offset_m))
    return model.createIfcLocalPlacement(relative_to, model.createIfcAxis2Placement3D(origin, None, None))


def _wall(model, body, level: int, slot: int, with_opening: bool):
    row, column = divmod(slot, 20)
    wall = ifcopenshell.api.root.create_entity(model, ifc_class="IfcWall", name=f"W{level}-{slot}")
    wall.ObjectPlacement = _placement(model, None, (column * 4.5, row * 3.0, level * 3.0))
    shape = ifcopenshell.api.geometry.add_wall_representation(model, context=body, length=4.0, height=2.8,
                                                              thickness=0.2)
    ifcopenshell.api.geometry.assign_representation(model, product=wall, representation=shape)
    if with_opening:
        opening = ifcopenshell.api.root.create_entity(model, ifc_class="IfcOpeningElement", name="window")
        opening.ObjectPlacement = _placement(model, wall.ObjectPlacement, (1.5, -0.1, 0.9))
        hole = ifcopenshell.api.geometry.add_wall_representation(model, context=body, length=1.0, height=1.2,
                                                                 thickness=0.4)
        ifcopenshell.api.geometry.assign_representation(model, product=opening, representation=hole)
        ifcopenshell.api.feature.add_feature(model, feature=opening, element=wall)
    return wall


if __name__ == "__main__":
    sys.exit(main())
