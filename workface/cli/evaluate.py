"""``workface evaluate``: reproduce the paper's Table 2 with Workface's own pipeline."""

from pathlib import Path

from workface.cli.simulate import RENDER_PRESETS
from workface.errors import WorkfaceError
from workface.evaluation.grid import GRID_NAMES


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "evaluate", help="run the evaluation grid (simulator → reconstruct → detect) and write Table 2",
        description="Render the sample models at plan steps, reconstruct, detect and score each case "
                    "against the rendered step; write evaluation.json and evaluation.md.")
    parser.add_argument("--quick", action="store_true",
                        help="the CI grid: cmu_corner at 3 steps with the test preset; exits 1 on a mistaken step")
    parser.add_argument("--grid", choices=GRID_NAMES, action="append",
                        help="rows to run; repeat for several (default: full)")
    parser.add_argument("--preset", choices=RENDER_PRESETS, default="sim-2048",
                        help="camera preset of the foundation rows (default: sim-2048)")
    parser.add_argument("--physical-preset", choices=RENDER_PRESETS, default="zed2i",
                        help="camera preset of the cmu_corner sets: the physical analogue's tripod sets "
                             "and the sets without poses (default: zed2i)")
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
    kept = parser.add_mutually_exclusive_group()
    kept.add_argument("--keep-reconstructions", action="store_true",
                      help="keep the reconstruction of each set without poses in --work (5 to 50 MB a set)")
    kept.add_argument("--again-from-reconstructions", action="store_true",
                      help="register, detect and score again every case without poses whose reconstruction "
                           "--work keeps, finished or not, instead of reconstructing it (the others are "
                           "reconstructed and kept): a change to the registration or the detection measured on "
                           "the same clouds")
    parser.add_argument("--workers", type=int, default=1, help="cases run in parallel (default: 1)")
    parser.add_argument("-o", "--output", type=Path, default=Path("docs"),
                        help="folder for evaluation.json, evaluation.md and figures (default: docs)")
    parser.set_defaults(func=run)


def run(args) -> int:
    import sys

    from workface.cli._progress import ProgressBar
    from workface.core.io.output_folders import check_output_folder
    from workface.core.stage_timer import StageTimer
    from workface.evaluation import grid
    from workface.evaluation.report import mistaken_without_occlusion, write_evaluation_report
    from workface.evaluation.runner import (
        finished_and_next,
        read_records,
        reuse_records,
        run_grid,
        sample_model_paths,
        with_included,
    )

    if args.workers < 1:
        raise WorkfaceError("--workers must be at least 1")
    if args.new is not None and args.new < 0:
        raise WorkfaceError("--new must be at least 0")
    if not args.quick and args.subset is not None and args.subset < 1:
        raise WorkfaceError("--subset must be at least 1")
    cases = grid.quick_grid() if args.quick else grid.named_grids(args.grid or ["full"], args.preset,
                                                                  args.physical_preset, args.subset)
    reused_records = None if args.reuse is None else read_records(args.reuse)
    included = [record for path in args.include for record in read_records(path)]
    check_output_folder(args.work, "work folder")
    check_output_folder(args.output, "report folder")
    if reused_records is not None:
        reused = reuse_records(reused_records, cases, args.work)
        print(f"reusing {reused} finished case{'' if reused == 1 else 's'} from {args.reuse}", file=sys.stderr)
    if args.new is not None:
        cases = finished_and_next(cases, args.work, args.new)
    timer = StageTimer()
    with timer.stage("grid"), ProgressBar("evaluate", stop_between_steps=False) as progress:
        results = run_grid(cases, sample_model_paths(), args.work, workers=args.workers, progress=progress,
                           reconstructions="reuse" if args.again_from_reconstructions
                           else "keep" if args.keep_reconstructions else "new")
    results = with_included(results, included)
    command = "workface evaluate " + " ".join(sys.argv[2:]) if len(sys.argv) > 1 else "workface evaluate"
    rows, markdown = write_evaluation_report(results, args.work, args.output, command)
    print(markdown)
    mistaken = mistaken_without_occlusion(rows)
    print(f"{len(results)} reconstructions, {mistaken} mistaken step{'' if mistaken == 1 else 's'} without occlusion, "
          f"{timer.timings['grid']:.0f} s wall time", file=sys.stderr)
    return 1 if mistaken else 0
