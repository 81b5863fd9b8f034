"""``workface detect``: the current step of an IFC plan from an as-built point cloud, and what to deliver."""

import argparse
import contextlib
import sys
import warnings
from pathlib import Path

from workface.cli.cameras import CAMERAS_HELP
from workface.errors import EvidenceInsufficient, WorkfaceError


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "detect", help="detect construction progress and list the materials to deliver",
        description="Compare an as-built point cloud (in the model's frame) with the IFC plan at every step, "
                    "find the current step and write report.json, board.csv, board.png and voxels.ply. "
                    "Defaults are the paper's parameters.")
    parser.add_argument("model", type=Path, metavar="MODEL.ifc", help="the plan: elements tagged with plan steps")
    parser.add_argument("--cloud", type=Path, required=True, metavar="ASBUILT",
                        help="as-built point cloud (PLY, PCD, XYZ, LAS, LAZ or E57) or mesh (OBJ, or PLY with "
                             "faces: sampled at the density ρ near the model), aligned to the model")
    parser.add_argument("--cameras", type=Path, required=True, metavar="CAMERAS", help=CAMERAS_HELP)
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="REPORT_DIR", help="report folder")
    add_task_graph_arguments(parser)
    add_bcf_argument(parser)
    parser.add_argument("--photos", type=Path, metavar="PHOTO_DIR",
                        help="the site photos the cameras' image names refer to, drawn behind the BCF snapshots "
                             "(--bcf); without them the snapshots show the model in grey")
    add_parameter_arguments(parser)
    add_force_argument(parser)
    parser.set_defaults(func=run)


def add_bcf_argument(parser: argparse.ArgumentParser) -> None:
    """``--bcf``: write the capture's issues as BCF topics into the report."""
    parser.add_argument("--bcf", action="store_true",
                        help="also write REPORT_DIR/progress.bcf (BCF 2.1): a topic for each task with elements "
                             "built out of sequence and, with --date, for each task behind schedule, each with a "
                             "viewpoint from the nearest capture camera and a snapshot")


def add_force_argument(parser: argparse.ArgumentParser) -> None:
    """``--force``: accept a detected state the cloud cannot support (see :func:`check_evidence`)."""
    parser.add_argument("--force", action="store_true",
                        help="report the detected state even when the evidence cannot support it (the cloud lies "
                             "off the built elements, few elements are seen, ...): a warning and exit code 0 "
                             "instead of exit code 3")


def check_evidence(result, force: bool) -> None:
    """Raise :class:`EvidenceInsufficient` (exit code 3) when the cloud cannot support ``result``'s detected
    state, unless ``force``; then print a warning. The report is written either way and says why
    (report.json's ``confidence``)."""
    evidence = result.evidence
    if evidence.sufficient:
        return
    reasons = "; ".join(evidence.shortfalls)
    where = f"report.json in {result.out_dir}, section confidence"
    if not force:
        raise EvidenceInsufficient(f"evidence insufficient: {reasons} (see {where}; --force reports the state anyway)")
    print(f"workface: warning: evidence insufficient, reported anyway (--force): {reasons}", file=sys.stderr)


def add_task_graph_arguments(parser: argparse.ArgumentParser) -> None:
    """Where the task graph comes from, and the capture date that writes progress into the schedule."""
    from workface.cli.plan import iso_date

    parser.add_argument("--task-graph", choices=("auto", "schedule", "steps"), default="auto",
                        help="the tasks whose states are found: the model's work schedule (IfcTask, IfcRelSequence), "
                             "the chain of plan steps, or auto: the schedule when its tasks build the planned "
                             "elements (default auto)")
    parser.add_argument("--schedule", metavar="NAME", help="the IfcWorkSchedule to use, by Name or GlobalId "
                                                         "(default: all of them)")
    parser.add_argument("--date", type=iso_date, metavar="YYYY-MM-DD",
                        help="capture date: also write REPORT_DIR/model.ifc, a copy of the model whose IfcTaskTime "
                             "records carry the detected progress (actual start and finish, completion)")


def add_parameter_arguments(parser: argparse.ArgumentParser) -> None:
    """The method's parameters as options (``parameters_from_args`` reads them back)."""
    parser.add_argument("--voxel", type=float, metavar="METRES", help="voxel width δ (default 0.0254)")
    parser.add_argument("--density", type=float, metavar="POINTS_PER_M2",
                        help="as-planned sampling density ρ (default 15500)")
    parser.add_argument("--threshold", type=float, metavar="P", help="progress threshold on P = O/(O+E) (default 0.25)")
    parser.add_argument("--max-distance", type=float, metavar="METRES",
                        help="voxels farther than this from a camera are blocked for it (default: the paper's 4, "
                             "or farther when the cameras stand farther from the model, as a drone's do)")
    parser.add_argument("--min-distance", type=float, metavar="METRES",
                        help="voxels nearer than this to a camera are blocked for it (default 0)")
    parser.add_argument("--pixel-stride", type=int, metavar="N",
                        help="rasterise voxel footprints on every N-th pixel (default 1, the paper's full resolution)")
    parser.add_argument("--occlusion-aware", action="store_true",
                        help="beyond the paper: pixels hidden by unplanned objects in the cloud block the voxels "
                             "behind them, and a voxel needs two unblocked views (default off)")
    parser.add_argument("--nearest-surface", action="store_true",
                        help="beyond the paper: an as-built point counts only for the placed element whose planned "
                             "surface is nearest to it, within half a voxel, so that a built unit's edge does not "
                             "make the unbuilt unit above it look occupied (default off)")
    parser.add_argument("--paper-traversal", action="store_true",
                        help="the paper's traversal: a step no camera sees is never complete, even when a later "
                             "step is seen begun (by default such steps count as complete, and the report lists "
                             "them as implied_steps)")
    parser.add_argument("--bounds", type=float, nargs=6, metavar=("XMIN", "YMIN", "ZMIN", "XMAX", "YMAX", "ZMAX"),
                        help="only elements inside these world bounds are detected (default: the whole model)")


def parameters_from_args(args: argparse.Namespace):
    """DetectionParameters with every option the user gave overriding the paper's default."""
    import dataclasses

    import numpy as np

    from workface.core.detection.pipeline import DetectionParameters

    overrides = {name: value for name, value in (
        ("voxel_size", args.voxel), ("density", args.density), ("threshold", args.threshold),
        ("max_distance", args.max_distance), ("min_distance", args.min_distance),
        ("pixel_stride", args.pixel_stride), ("occlusion_aware", args.occlusion_aware or None),
        ("nearest_surface", args.nearest_surface or None),
        ("implied_unseen_steps", False if args.paper_traversal else None),
        ("max_distance_from_cameras", args.max_distance is None)) if value is not None}
    if args.bounds is not None:
        bounds = np.array(args.bounds, dtype=np.float64).reshape(2, 3)
        if np.any(bounds[0] >= bounds[1]):
            raise WorkfaceError("--bounds needs XMIN < XMAX, YMIN < YMAX and ZMIN < ZMAX")
        overrides["bounds"] = bounds
    try:
        return dataclasses.replace(DetectionParameters(), **overrides)
    except (TypeError, ValueError) as error:
        raise WorkfaceError(f"invalid detection parameters: {error}") from error


@contextlib.contextmanager
def detection_warnings_printed():
    """Print the detection's warnings as ``workface: warning:`` lines once the block has run (after its progress
    bar); the other warnings raised in it are not shown."""
    from workface.jobs.detect import DetectionWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DetectionWarning)
        yield
    for warning in caught:
        if issubclass(warning.category, DetectionWarning):
            print(f"workface: warning: {warning.message}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from workface.cli import STARTED
    from workface.cli._progress import ProgressBar
    from workface.cli.cameras import read_cameras_argument
    from workface.jobs.detect import run_detection

    parameters = parameters_from_args(args)
    if args.photos is not None and not args.bcf:
        raise WorkfaceError("--photos are drawn behind the BCF snapshots: give --bcf too")
    if args.photos is not None and not args.photos.is_dir():
        raise WorkfaceError(f"photo folder not found: {args.photos}")
    # Before the model: a broken cameras file is refused in a second, not after minutes of meshing.
    cameras = read_cameras_argument(args.cameras, args.photos)
    with detection_warnings_printed(), ProgressBar("detect") as progress:
        result = run_detection(args.model, args.cloud, cameras, args.output, parameters, progress=progress,
                               task_graph=args.task_graph, schedule_name=args.schedule, capture_date=args.date,
                               bcf=args.bcf, photo_dir=args.photos, started=STARTED)
    check_evidence(result, args.force)
    print_result(result)
    return 0


def print_result(result) -> None:
    """The current step, the task states and what to deliver, for the terminal."""
    board = result.board
    print(f"Last completed step: {board.last_completed_step}; current step: {board.current_step} "
          f"of {result.report['n_steps']}")
    if result.task_plan.is_chain():
        print(result.delivery.summary())
    else:
        counts = result.task_states.counts()
        print(f"Tasks: {counts['complete']} complete, {counts['in_progress']} in progress, "
              f"{counts['not_started']} not started, {counts['not_visible']} not visible "
              f"of {len(result.task_states.states)}")
        if result.task_states.out_of_sequence:
            print(f"{len(result.task_states.out_of_sequence)} elements are built out of sequence "
                  "(see out_of_sequence in report.json)")
        print(result.task_delivery.summary())
    if "bcf" in result.report:
        print(bcf_summary(result.report["bcf"]))
    print(f"Report written to {result.out_dir}")


def bcf_summary(entry: dict) -> str:
    """The line saying what report.json's ``bcf`` entry holds."""
    return (f"BCF: {entry['topics']} topics ({entry['out_of_sequence']} out of sequence, "
            f"{entry['behind_schedule']} behind schedule) in {entry['file']}")
