"""``workface run``: photos to progress report in one command (reconstruct, align, detect)."""

import sys
from pathlib import Path

from workface.cli.cameras import CAMERAS_HELP
from workface.cli.detect import (
    add_bcf_argument,
    add_force_argument,
    add_parameter_arguments,
    add_task_graph_arguments,
)


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "run", help="reconstruct, align and detect in one command",
        description="Reconstruct the photos (as `workface reconstruct`), align the cloud to the model (identity "
                    "verified with known cameras, automatic without) and detect progress (as `workface detect`). "
                    "REPORT_DIR receives asbuilt.ply with its sparse model and cameras, alignment.json and the report.")
    parser.add_argument("model", type=Path, metavar="MODEL.ifc", help="the plan: elements tagged with plan steps")
    parser.add_argument("--photos", type=Path, required=True, metavar="PHOTO_DIR", help="folder of site photos")
    parser.add_argument("--cameras", type=Path, metavar="CAMERAS", help=CAMERAS_HELP)
    parser.add_argument("--rig-config", type=Path, metavar="RIG_CONFIG.json",
                        help="photos without poses from a calibrated camera rig (a stereo camera): COLMAP rig config")
    parser.add_argument("--dense", choices=("sgbm", "patchmatch", "none"), default="sgbm", help="dense method")
    parser.add_argument("--quality", choices=("low", "high"), default="low", help="reconstruction quality")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="REPORT_DIR", help="report folder")
    add_task_graph_arguments(parser)
    add_bcf_argument(parser)
    add_parameter_arguments(parser)
    add_force_argument(parser)
    parser.set_defaults(func=run)


def run(args) -> int:
    from workface.cli import STARTED
    from workface.cli._progress import ProgressBar
    from workface.cli.cameras import read_cameras_argument
    from workface.cli.detect import bcf_summary, check_evidence, detection_warnings_printed, parameters_from_args
    from workface.jobs.reconstruct import quiet_colmap_logging
    from workface.jobs.run import run_pipeline

    # Before the model: a broken cameras file is refused in a second, not after minutes of meshing.
    cameras = None if args.cameras is None else read_cameras_argument(args.cameras, args.photos)
    quiet_colmap_logging()
    with detection_warnings_printed(), ProgressBar("run") as progress:
        result = run_pipeline(args.model, args.photos, args.output, cameras, args.dense, args.quality,
                              parameters=parameters_from_args(args), progress=progress, rig_config=args.rig_config,
                              task_graph=args.task_graph, schedule_name=args.schedule, capture_date=args.date,
                              bcf=args.bcf, started=STARTED)
    # Before the evidence verdict: a photo set registered wrongly is the likeliest reason it fails.
    for warning in result.registration["warnings"]:
        print(f"workface: warning: {warning}", file=sys.stderr)
    print(registration_line(result.registration))
    check_evidence(result.detection, args.force)
    board = result.detection.board
    print(f"current step {board.current_step} (last completed {board.last_completed_step}) -> {args.output}")
    counts = result.detection.task_states.counts()
    if not result.detection.task_plan.is_chain():
        print(f"tasks: {counts['complete']} complete, {counts['in_progress']} in progress, "
              f"{counts['not_started']} not started, {counts['not_visible']} not visible")
    if "bcf" in result.detection.report:
        print(bcf_summary(result.detection.report["bcf"]))
    return 0


def registration_line(registration: dict) -> str:
    """How well the photos registered and the cloud fitted the plan, in one line
    (:func:`workface.jobs.run.registration_summary`)."""
    from workface.core.reconstruction.sfm import FEATURE_NAMES

    alignment = registration["alignment"]
    features = "" if registration["features"] == "sift" else f" on {FEATURE_NAMES[registration['features']]}"
    return (f"registered {registration['registered']} of {registration['images']} images{features}, reprojection "
            f"{registration['reprojection_error_px']:.2f} px; alignment ({alignment['method']}): fitness "
            f"{alignment['fitness']:.3f}, RMSE {alignment['rmse_m'] * 1000:.1f} mm")
