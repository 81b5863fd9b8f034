"""``workface evaluate``: reproduce the paper's Table 2 with Workface's own pipeline."""

import json
import shutil
from pathlib import Path

from workface.cli.simulate import RENDER_PRESETS
from workface.errors import WorkfaceError

GRIDS = ("full", "simulation", "lighting", "physical", "occluded", "nearest-surface")


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "evaluate", help="run the evaluation grid (simulator → reconstruct → detect) and write Table 2",
        description="Render the sample models at plan steps, reconstruct, detect and score each case "
                    "against the rendered step; write evaluation.json and evaluation.md.")
    parser.add_argument("--quick", action="store_true",
                        help="the CI grid: cmu_corner at 3 steps with the test preset; exits 1 on a mistaken step")
    parser.add_argument("--grid", choices=GRIDS, action="append",
                        help="rows to run; repeat for several (default: full)")
    parser.add_argument("--preset", choices=RENDER_PRESETS, default="sim-2048",
                        help="camera preset of the foundation rows (default: sim-2048)")
    parser.add_argument("--physical-preset", choices=RENDER_PRESETS, default="zed2i",
                        help="camera preset of the physical analogue's tripod sets (default: zed2i)")
    parser.add_argument("--subset", type=int, metavar="N",
                        help="run at most N cases of each setting, spread over its steps (the full grid takes hours)")
    parser.add_argument("--new", type=int, metavar="N",
                        help="run only N of the unfinished cases, in the widest gaps between finished ones "
                             "(0: none, to report on what is finished); the report holds these and the cases "
                             "already finished (in --work or taken with --reuse)")
    parser.add_argument("--work", type=Path, default=Path("evaluation-work"),
                        help="folder for photos, reports and per-case results; a re-run resumes from it")
    parser.add_argument("--reuse", type=Path, metavar="CASES_JSON",
                        help="take the finished cases recorded in an earlier run's evaluation-cases.json "
                             "instead of running them again (results already in --work are kept)")
    parser.add_argument("--include", type=Path, action="append", metavar="CASES_JSON", default=[],
                        help="add the cases recorded in another run's evaluation-cases.json to the report "
                             "(a subset at another camera preset, say); repeat for several")
    parser.add_argument("--workers", type=int, default=1, help="cases run in parallel (default: 1)")
    parser.add_argument("-o", "--output", type=Path, default=Path("docs"),
                        help="folder for evaluation.json, evaluation.md and figures (default: docs)")
    parser.set_defaults(func=run)


def _cases(args):
    from workface.evaluation import grid

    if args.quick:
        return grid.quick_grid()
    choose = {"full": lambda: grid.full_grid(args.preset, args.physical_preset),
              "simulation": lambda: grid.simulation_cases(args.preset),
              "lighting": lambda: grid.lighting_cases(args.preset),
              "occluded": lambda: grid.occluded_cases(args.preset),
              "nearest-surface": lambda: grid.nearest_surface_cases(args.preset),
              "physical": lambda: grid.physical_cases(args.physical_preset)}
    cases = [case for name in args.grid or ["full"] for case in choose[name]()]
    if args.subset is not None:
        if args.subset < 1:
            raise WorkfaceError("--subset must be at least 1")
        cases = grid.subset(cases, args.subset)
    return cases


def _model_paths() -> dict[str, Path]:
    from workface.sample_models import SAMPLE_DIR

    paths = {"foundation": SAMPLE_DIR / "foundation.ifc", "cmu_corner": SAMPLE_DIR / "cmu_corner.ifc"}
    missing = [str(path) for path in paths.values() if not path.exists()]
    if missing:
        raise WorkfaceError(f"sample models missing: {', '.join(missing)} (make them with `workface sample`)")
    return paths


def run(args) -> int:
    import sys
    import time

    from workface.cli._progress import ProgressBar
    from workface.core.detection.pipeline import DetectionParameters
    from workface.core.io.output_folders import check_output_folder
    from workface.evaluation import table
    from workface.evaluation.runner import finished_and_next, reuse_records, run_grid, with_included

    if args.workers < 1:
        raise WorkfaceError("--workers must be at least 1")
    if args.new is not None and args.new < 0:
        raise WorkfaceError("--new must be at least 0")
    cases = _cases(args)
    reused_records = None if args.reuse is None else _read_records(args.reuse)
    included = [record for path in args.include for record in _read_records(path)]
    check_output_folder(args.work, "work folder")
    check_output_folder(args.output, "report folder")
    if reused_records is not None:
        reused = reuse_records(reused_records, cases, args.work)
        print(f"reusing {reused} finished case{'' if reused == 1 else 's'} from {args.reuse}", file=sys.stderr)
    if args.new is not None:
        cases = finished_and_next(cases, args.work, args.new)
    started = time.perf_counter()
    with ProgressBar("evaluate") as progress:
        results = run_grid(cases, _model_paths(), args.work, workers=args.workers, progress=progress)
    wall_seconds = time.perf_counter() - started
    results = with_included(results, included)
    rows = table.aggregate(results)
    threshold = DetectionParameters().threshold
    margin_by_method = table.margins_by_method(results, threshold)
    output = args.output
    figures = [table.plot_distributions(group, threshold, output / table.histogram_name(method), method).name
               for method, group in table.by_detection_method(results).items()]
    failure = _copy_failure_board(results, args.work, output)
    if failure is not None:
        figures.append(failure)
    command = "workface evaluate " + " ".join(sys.argv[2:]) if len(sys.argv) > 1 else "workface evaluate"
    stage_seconds = sum(sum(r["seconds"].values()) for r in results)
    table.write_json(output / "evaluation.json", rows)
    table.write_json(output / "evaluation-cases.json", results)
    markdown = table.markdown(rows, margin_by_method, stage_seconds, figures, command)
    (output / "evaluation.md").write_text(markdown)
    print(markdown)
    mistaken = sum(row["mistaken_steps"] for row in rows if not row["setting"].startswith("sim. occluded"))
    print(f"{len(results)} reconstructions, {mistaken} mistaken step{'' if mistaken == 1 else 's'} without occlusion, "
          f"{wall_seconds:.0f} s wall time", file=sys.stderr)
    return 1 if mistaken else 0


def _read_records(path: Path) -> list[dict]:
    """The case records of an ``evaluation-cases.json``."""
    try:
        records = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise WorkfaceError(f"cannot read the case records {path}: {error}") from error
    if not isinstance(records, list) or not all(isinstance(r, dict) and "key" in r and "score" in r for r in records):
        raise WorkfaceError(f"{path} is not an evaluation-cases.json (a list of case records with key and score)")
    return records


def _copy_failure_board(results, work: Path, output: Path) -> str | None:
    """Copy the progress board of the paper's failure case (step 23 occluded), if it ran.

    A report rewritten from reused records, in a fresh work folder, has no board to copy: it keeps
    the one an earlier run of those records left in ``output``.
    """
    for result in results:
        case = result["case"]
        if case["occluders"] and case["built_through"] == 23 and not case.get("occlusion_aware"):
            board = Path(work) / result["report_dir"] / "board.png"
            target = output / "evaluation-occluded-step23-board.png"
            if board.exists():
                shutil.copyfile(board, target)
            if target.exists():
                return target.name
    return None
