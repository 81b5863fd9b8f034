"""Render time of one simulator image per setting, against the test preset as baseline.

Renders the first camera of the ``group4`` rig facing ``sample_models/cmu_corner.ifc`` built
through step 3, without the cache, in one worker; prints the median of ``--repeats`` runs (each
including the worker's start-up and scene build) and the ratio to the first row.

    .venv/bin/python bench/bench_render.py [--repeats 3] [--runtime bpy|blender] [--large]
"""

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from workface.addon.simulator.site import render_site
from workface.core.cameras.rigs import rig_preset, workface_bbox
from workface.ifc_tools.elements import load_elements

MODEL = Path(__file__).resolve().parents[1] / "sample_models" / "cmu_corner.ifc"
CASES = [
    ("test 640x480, 8 spp (preset)", "test", {}),
    ("test 640x480, 16 spp", "test", {"samples": 16}),
    ("test 640x480, 8 spp + OIDN", "test", {"denoise": True}),
]
LARGE_CASES = [("sim-2048 2048x1536, 32 spp + OIDN (preset)", "sim-2048", {})]


def time_render(elements, rig, preset: str, options: dict, runtime: str) -> float:
    camera = rig.cameras(preset)[0]
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        render_site(MODEL, 3, [camera], Path(folder) / "out", preset=preset, use_cache=False, workers=1,
                    runtime=runtime, elements=elements, **options)
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--runtime", choices=("bpy", "blender"), default="bpy")
    parser.add_argument("--large", action="store_true", help="also time the 2048 x 1536 preset")
    args = parser.parse_args()
    elements = load_elements(MODEL)
    shaped = [e for e in elements if e.has_geometry]
    focus = workface_bbox(np.array([e.bbox for e in shaped]), np.array([e.step for e in shaped]), 3)
    rig = rig_preset("group4", elements.bbox, focus)
    print(f"runtime {args.runtime}, median of {args.repeats} runs, one image each")
    print("| setting | median s / image | ratio to baseline |")
    print("|---|---|---|")
    baseline = None
    for name, preset, options in CASES + (LARGE_CASES if args.large else []):
        median = statistics.median(time_render(elements, rig, preset, options, args.runtime)
                                   for _ in range(args.repeats))
        baseline = baseline or median
        print(f"| {name} | {median:.1f} | {median / baseline:.2f} |", flush=True)


if __name__ == "__main__":
    main()
