"""How long ``workface sample site --elements N`` takes, against the 447-unit foundation as baseline.

Each workload is generated ``--runs`` times (layout, IFC build, atomic save to a temporary
folder); the table gives the median wall time of each phase, the time per 1000 units, and the
ratio of that per-unit time to the foundation's, which shows whether the writer scales linearly.

    .venv/bin/python bench/bench_sample_site.py --elements 10000 --runs 3
"""

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from workface.ifc_tools.model_io import save_ifc_atomic
from workface.sample_models.generate import sample_units
from workface.sample_models.ifc_writer import build_model
from workface.sample_models.units import UNITS, unit_mesh


def time_once(kind: str, elements: int | None, folder: Path) -> dict[str, float]:
    """Wall seconds of each phase of one generation."""
    start = time.perf_counter()
    units = sample_units(kind, elements)
    laid_out = time.perf_counter()
    model = build_model(units, project_name=f"bench {kind}")
    built = time.perf_counter()
    save_ifc_atomic(model, folder / f"{kind}.ifc", backup=False)
    saved = time.perf_counter()
    return {"units": len(units), "layout": laid_out - start, "build": built - laid_out, "save": saved - built,
            "total": saved - start}


def median_times(kind: str, elements: int | None, runs: int, folder: Path) -> dict[str, float]:
    samples = [time_once(kind, elements, folder) for _ in range(runs)]
    return {key: statistics.median(sample[key] for sample in samples) for key in samples[0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--elements", type=int, default=10_000, help="site size (default 10000)")
    parser.add_argument("--runs", type=int, default=3, help="runs per workload; the median is reported (default 3)")
    args = parser.parse_args()
    for unit in UNITS.values():
        unit_mesh(unit)  # cadquery's import and tessellation are paid once per process, not per model
    with tempfile.TemporaryDirectory() as folder:
        rows = [("foundation", median_times("foundation", None, args.runs, Path(folder)))]
        rows.append((f"site --elements {args.elements}", median_times("site", args.elements, args.runs, Path(folder))))
    baseline = rows[0][1]["total"] / rows[0][1]["units"]
    print(f"median of {args.runs} runs, wall seconds")
    print(f"{'workload':<26}{'units':>8}{'layout':>9}{'build':>9}{'save':>8}{'total':>9}{'s/1000 units':>14}"
          f"{'ratio':>7}")
    for name, times in rows:
        per_unit = times["total"] / times["units"]
        print(
            f"{name:<26}{int(times['units']):>8}{times['layout']:>9.2f}{times['build']:>9.2f}{times['save']:>8.2f}"
            f"{times['total']:>9.2f}{1000 * per_unit:>14.2f}{per_unit / baseline:>7.2f}"
        )


if __name__ == "__main__":
    main()
