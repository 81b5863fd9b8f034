"""Benchmark of ``workface batch``: 8 captures one ``workface run`` after another against one batch of 2 workers.

The captures are the demo photos of the foundation built through step 23 with their known cameras
(``sample_models/photos/foundation_built_through_23``, 4 images), each under its own capture id, so
every capture is reconstructed, aligned and detected. The serial baseline runs ``workface run`` 8 times
in turn; the batch runs ``workface batch --workers 2`` on the same 8. Each is repeated ``--repeats``
times; the table gives the median wall time, the ratio, and the peak memory (RSS) of one ``workface
run`` and of each batch worker process. Last, the batch's median seconds per stage (reconstruct,
align, detect: CPU seconds of the worker process, one thread a worker) give what a night of 100 and of 1,000
captures needs. Wall times on a shared machine depend on its load (printed); the CPU seconds much less.

Run ``python bench/bench_batch.py [--repeats 3] [--captures 8] [--night-hours 8]``. Other processes
on the machine inflate the times.
"""

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

REPO = Path(__file__).resolve().parents[1]
MODEL = REPO / "sample_models" / "foundation.ifc"
PHOTOS = REPO / "sample_models" / "photos" / "foundation_built_through_23"
STAGES = ("reconstruct", "align", "detect")
#: How often the memory of the processes is sampled, seconds.
SAMPLE_S = 0.2


def watched(command: list[str]) -> tuple[float, float, dict[int, int], int]:
    """Run ``command``; returns its wall seconds, the CPU seconds of it and its descendants, the peak RSS
    (bytes) of each of its descendants by pid, and its own peak RSS."""
    start, cpu_start = time.perf_counter(), _children_cpu()
    process = psutil.Popen(command, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    own, peaks = 0, {}
    while process.poll() is None:
        try:
            own = max(own, process.memory_info().rss)
            for child in process.children(recursive=True):
                peaks[child.pid] = max(peaks.get(child.pid, 0), child.memory_info().rss)
        except psutil.Error:
            pass
        time.sleep(SAMPLE_S)
    seconds, cpu = time.perf_counter() - start, _children_cpu() - cpu_start
    if process.returncode != 0:
        raise SystemExit(f"{' '.join(command)} exited with {process.returncode}")
    return seconds, cpu, peaks, own


def _children_cpu() -> float:
    """User + system CPU seconds of the ended children (and the children they waited for)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def serial(folder: Path, captures: int) -> tuple[float, float, int]:
    """Wall and CPU seconds of ``captures`` runs of ``workface run`` in turn, and the largest peak RSS of one."""
    total, total_cpu, peak = 0.0, 0.0, 0
    for index in range(captures):
        seconds, cpu, _, own = watched([sys.executable, "-m", "workface", "run", str(MODEL), "--photos", str(PHOTOS),
                                   "--cameras", str(PHOTOS / "cameras.json"), "-o", str(folder / f"site-{index}")])
        total += seconds
        total_cpu += cpu
        peak = max(peak, own)
    return total, total_cpu, peak


def batch(folder: Path, captures: int) -> tuple[float, float, list[int], dict[str, list[float]]]:
    """Wall and CPU seconds of one ``workface batch --workers 2``, the peak RSS of its two largest processes
    (the workers), and each capture's CPU seconds per stage."""
    folder.mkdir(parents=True)
    manifest = folder / "manifest.csv"
    rows = [f"site-{index},{MODEL},{PHOTOS},,{PHOTOS / 'cameras.json'}," for index in range(captures)]
    manifest.write_text("capture,model,photos,cloud,cameras,date\n" + "\n".join(rows) + "\n")
    seconds, cpu, peaks, _ = watched([sys.executable, "-m", "workface", "batch", str(manifest),
                                      "-o", str(folder / "out"), "--workers", "2"])
    summary = json.loads((folder / "out" / "summary.json").read_text())
    if summary["n_ok"] != captures:
        raise SystemExit(f"the batch had {summary['n_failed']} failed captures")
    stages = {stage: [row["stage_cpu_seconds"][stage] for row in summary["captures"]] for stage in STAGES}
    return seconds, cpu, sorted(peaks.values())[-2:], stages


def night(stage_seconds: dict[str, float], captures: int, hours: float, worker_gib: float) -> str:
    """A table row: what ``captures`` a night of ``hours`` need, from the seconds per stage of one capture."""
    cpu_hours = captures * sum(stage_seconds.values()) / 3600
    workers = math.ceil(cpu_hours / hours)
    return (f"| {captures} | {cpu_hours:.1f} | {workers} | {workers * worker_gib:.1f} GiB "
            f"| {cpu_hours / workers:.1f} h |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--captures", type=int, default=8)
    parser.add_argument("--night-hours", type=float, default=8.0)
    args = parser.parse_args()
    walls, cpus = {"serial": [], "batch": []}, {"serial": [], "batch": []}
    run_peaks, worker_peaks, stages = [], [], {stage: [] for stage in STAGES}
    for repeat in range(args.repeats):
        with tempfile.TemporaryDirectory(prefix="workface-bench-batch-") as folder:
            seconds, cpu, peak = serial(Path(folder) / "serial", args.captures)
            walls["serial"].append(seconds)
            cpus["serial"].append(cpu)
            run_peaks.append(peak)
            seconds, cpu, peaks, capture_stages = batch(Path(folder) / "batch", args.captures)
            walls["batch"].append(seconds)
            cpus["batch"].append(cpu)
            worker_peaks.extend(peaks)
            for stage in STAGES:
                stages[stage].extend(capture_stages[stage])
        print(f"repeat {repeat + 1}: serial {walls['serial'][-1]:.1f} s ({cpus['serial'][-1]:.1f} CPU s), "
              f"batch {walls['batch'][-1]:.1f} s ({cpus['batch'][-1]:.1f} CPU s), load average "
              f"{os.getloadavg()[0]:.1f}", flush=True)
    wall = {run: statistics.median(values) for run, values in walls.items()}
    cpu = {run: statistics.median(values) for run, values in cpus.items()}
    gib = 1024 ** 3
    median_stages = {stage: statistics.median(values) for stage, values in stages.items()}
    worker_gib = max(worker_peaks) / gib
    print(f"\n{args.captures} captures, medians of {args.repeats}:\n")
    print("| run | wall | wall per capture | CPU | peak memory |")
    print("|---|---|---|---|---|")
    print(f"| serial `workface run` | {wall['serial']:.1f} s | {wall['serial'] / args.captures:.1f} s "
          f"| {cpu['serial']:.1f} s | {max(run_peaks) / gib:.2f} GiB (one run) |")
    print(f"| `workface batch --workers 2` | {wall['batch']:.1f} s | {wall['batch'] / args.captures:.1f} s "
          f"| {cpu['batch']:.1f} s | {worker_gib:.2f} GiB (per worker) |")
    print(f"\nwall serial / batch: {wall['serial'] / wall['batch']:.2f}; CPU batch / serial: "
          f"{cpu['batch'] / cpu['serial']:.2f}")
    print("\nCPU seconds per stage, median over captures (batch workers, one thread each): "
          + ", ".join(f"{stage} {value:.1f} s" for stage, value in median_stages.items()))
    print(f"\n| captures a night | CPU hours | workers for {args.night_hours:g} h | memory | hours |")
    print("|---|---|---|---|---|")
    for captures in (100, 1000):
        print(night(median_stages, captures, args.night_hours, worker_gib))


if __name__ == "__main__":
    main()
