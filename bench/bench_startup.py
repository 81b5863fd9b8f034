"""Bench: start-up and reporting of small jobs, the ``workface`` command's process against its engine.

Each command runs ``--runs`` times as the user runs it (the ``workface`` script of this interpreter's
environment, in a fresh process); the table shows medians:

- ``workface --help`` and ``workface info`` on ``cmu_corner.ifc``: the parser's auto-discovery and the IFC
  loader alone;
- ``workface detect`` on ``cmu_corner.ifc`` (8 test-preset cameras, 640 x 480, of the ``around8`` rig, the cloud
  built through step 5) and on ``foundation.ifc`` (the 4 cameras of the shipped demo photos, the cloud built
  through step 23, as ``make demo`` captures it): the process's wall time beside report.json's ``timings``:
  ``start_up`` (from the process's start: the interpreter's, the imports and the argument parsing before the
  first stage), ``report`` (writing the report folder) and ``run`` (from the process's start to report.json).
  The engine is the run without the two: reading the inputs, checking them, the scene, the board, the task
  states and the evidence. The overhead is the process's wall time minus the engine's; ``untimed`` is the part
  of it report.json cannot see, the process's wall time minus ``run``: the exit after the report (and the
  system's 10 ms steps in the process's start time).

The CPU column is the process's user + system time (its threads', summed), steadier than wall time on a busy
machine. Then one more cmu_corner detection runs under ``python -X importtime``: the packages that take longest to
import, each at its outermost import: most of ``start_up``, and what loads later (numba's compiler in the
voxelization, as its first kernel loads, and Pillow in the report).

The baseline, measured in the same run, is the bare interpreter (``python -c pass``). With ``--baseline CHECKOUT``
(another clone of the repository, such as the last commit's), each command also runs with that checkout's
Workface, alternating with this one's run by run, and the table shows both. The clouds come from
``workface synth-cloud`` (noise 2 mm, ground on) into a temporary folder, made once before the timed runs; each
detection runs once untimed first, so that numba's kernel cache is written (a fresh clone compiles them once).

Run: ``.venv/bin/python bench/bench_startup.py [--runs 5] [--baseline CHECKOUT]``
"""

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "sample_models"
DEMO_CAMERAS = SAMPLES / "photos" / "foundation_built_through_23" / "cameras.json"
#: report.json's timings shown beside the process's wall time.
REPORT_STAGES = ("start_up", "report", "run")


def workface_command() -> list[str]:
    """The ``workface`` script installed beside this interpreter (the command a user types)."""
    script = Path(sys.executable).with_name("workface")
    if not script.exists():
        raise SystemExit(f"no workface script beside {sys.executable}: install the package (make setup)")
    return [str(script)]


def checkout_environment(checkout: Path, folder: Path) -> dict[str, str]:
    """The environment in which this interpreter runs ``checkout``'s Workface: its packages laid out in
    ``folder`` as its ``pyproject.toml`` maps them (``workface.core`` is ``core/``, ...), first on the path."""
    package_dirs = tomllib.loads((checkout / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    package = folder / "workface"
    package.mkdir(parents=True)
    for entry in (checkout / package_dirs["workface"]).iterdir():
        (package / entry.name).symlink_to(entry.resolve())
    for name, source in package_dirs.items():
        if name != "workface":
            (package / name.removeprefix("workface.")).symlink_to((checkout / source).resolve())
    return {**os.environ, "PYTHONPATH": str(folder)}


def timed_run(command: list[str], environment: dict[str, str] | None = None) -> tuple[float, float]:
    """Wall and CPU seconds of one run of ``command``; its output is discarded, a failure stops the bench."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    subprocess.run(command, cwd=REPO, env=environment, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def alternating(measure, environments: dict[str, dict | None], runs: int) -> dict[str, dict[str, float]]:
    """``{label: medians}`` of ``runs`` calls of ``measure(environment) -> {figure: value}`` in each of
    ``environments``, taking them in turn (in reverse order every other run), so that a change of the machine's
    load falls on all of them alike."""
    figures = {label: [] for label in environments}
    for run in range(runs):
        order = list(environments) if run % 2 == 0 else list(environments)[::-1]
        for label in order:
            figures[label].append(measure(environments[label]))
    return {label: {name: statistics.median(values[name] for values in measured) for name in measured[0]}
            for label, measured in figures.items()}


def time_command(command: list[str], environments: dict[str, dict | None], runs: int) -> dict[str, dict]:
    """Median wall and CPU seconds of ``runs`` runs of ``command`` in each of ``environments``."""
    def measure(environment):
        wall, cpu = timed_run(command, environment)
        return {"wall": wall, "cpu": cpu}

    return alternating(measure, environments, runs)


def make_inputs(folder: Path) -> dict[str, tuple[Path, Path, Path]]:
    """``{name: (model, cloud, cameras)}`` of the two detection cases, written into ``folder``."""
    from workface.core.cameras.rigs import rig_preset
    from workface.core.io.camera_files import write_cameras_json
    from workface.ifc_tools.elements import load_elements

    cmu = SAMPLES / "cmu_corner.ifc"
    cmu_cameras = write_cameras_json(rig_preset("around8", load_elements(cmu).bbox).cameras("test"),
                                     folder / "cmu_cameras.json")
    cases = {"cmu_corner": (cmu, 5, cmu_cameras), "foundation": (SAMPLES / "foundation.ifc", 23, DEMO_CAMERAS)}
    inputs = {}
    for name, (model, built_through, cameras) in cases.items():
        cloud = folder / f"{name}.ply"
        subprocess.run([*workface_command(), "synth-cloud", str(model), "--built-through", str(built_through),
                        "--cameras", str(cameras), "-o", str(cloud)], cwd=REPO, check=True, stdout=subprocess.DEVNULL)
        inputs[name] = (model, cloud, Path(cameras))
    return inputs


def time_detection(model: Path, cloud: Path, cameras: Path, report_dir: Path, environments: dict[str, dict | None],
                   runs: int) -> dict[str, dict]:
    """Median process wall and CPU time, engine time, overhead and report.json stage times of ``runs``
    detections in each of ``environments``, after one untimed detection in each."""
    command = [*workface_command(), "detect", str(model), "--cloud", str(cloud), "--cameras", str(cameras),
               "-o", str(report_dir)]

    def measure(environment):
        wall, cpu = timed_run(command, environment)
        timings = json.loads((report_dir / "report.json").read_text())["timings"]
        engine = timings["run"] - timings["start_up"] - timings["report"]
        return {"wall": wall, "cpu": cpu, "engine": engine, "overhead": wall - engine,
                "untimed": wall - timings["run"], **{name: timings[name] for name in REPORT_STAGES}}

    for environment in environments.values():
        timed_run(command, environment)
    return alternating(measure, environments, runs)


def heaviest_imports(command: list[str], most: int = 12) -> list[tuple[str, float]]:
    """The ``most`` top-level packages that ``python -X importtime`` finds slowest to import in ``command`` (a
    Python module run), each with its cumulative seconds at its outermost import; Workface's own modules, which
    hold all the others, are left out."""
    result = subprocess.run([sys.executable, "-X", "importtime", *command], cwd=REPO, check=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    seconds = {}
    for line in result.stderr.splitlines():
        fields = line.removeprefix("import time:").split("|")
        if len(fields) != 3 or not fields[1].strip().isdigit():
            continue
        package = fields[2].strip().split(".")[0]
        if package != "workface" and not package.startswith("_"):
            seconds[package] = max(seconds.get(package, 0.0), int(fields[1]) / 1e6)
    return sorted(seconds.items(), key=lambda item: -item[1])[:most]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="runs per command; the table shows medians")
    parser.add_argument("--baseline", type=Path, metavar="CHECKOUT",
                        help="another clone of the repository (the last commit's, say) whose Workface runs each "
                             "command too, alternating with this one")
    args = parser.parse_args(argv)
    workface = workface_command()
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-startup-") as folder:
        environments = {"": None}
        if args.baseline is not None:
            environments[" (--baseline)"] = checkout_environment(args.baseline.resolve(), Path(folder) / "baseline")
        rows.append(("python -c pass (baseline)", time_command([sys.executable, "-c", "pass"], {"": None},
                                                               args.runs)[""]))
        for label, arguments in (("workface --help", ["--help"]),
                                 ("workface info cmu_corner.ifc", ["info", str(SAMPLES / "cmu_corner.ifc")])):
            for which, figures in time_command([*workface, *arguments], environments, args.runs).items():
                rows.append((label + which, figures))
        inputs = make_inputs(Path(folder))
        for name, (model, cloud, cameras) in inputs.items():
            measured = time_detection(model, cloud, cameras, Path(folder) / f"report_{name}", environments, args.runs)
            for which, figures in measured.items():
                rows.append((f"workface detect {model.name}{which}", figures))
        model, cloud, cameras = inputs["cmu_corner"]
        imports = heaviest_imports(["-m", "workface", "detect", str(model), "--cloud", str(cloud), "--cameras",
                                    str(cameras), "-o", str(Path(folder) / "report_imports")])
    print(f"Medians of {args.runs} runs, seconds (engine = report.json's run - start_up - report; "
          "overhead = process wall - engine; untimed = process wall - run)\n")
    print("| command | process wall | process CPU | engine | overhead | start_up | report | untimed |")
    print("|---|---|---|---|---|---|---|---|")
    for label, figures in rows:
        names = ("wall", "cpu", "engine", "overhead", "start_up", "report", "untimed")
        cells = [f"{figures[name]:.2f}" if name in figures else "" for name in names]
        print(f"| {label} | " + " | ".join(cells) + " |")
    print("\nSlowest imports of workface detect cmu_corner.ifc (python -X importtime, cumulative seconds):\n")
    print("| package | seconds |")
    print("|---|---|")
    for package, seconds in imports:
        print(f"| {package} | {seconds:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
