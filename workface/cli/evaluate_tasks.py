"""``workface evaluate-tasks``: detect random parallel-crew states of a schedule and score the task states."""

from pathlib import Path

from workface.errors import WorkfaceError

DEFAULT_MODEL = Path("sample_models/house.ifc")


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "evaluate-tasks", help="score the task-graph detection against the linear method on random crew states",
        description="Draw random as-built states of MODEL's work schedule (a random prefix of a random "
                    "topological order complete, one or two ready tasks half built), detect each from a "
                    "synthetic cloud with the task graph and with the linear plan, and from simulated photos "
                    "for the first few; write evaluation-tasks.json and evaluation-tasks.md.")
    parser.add_argument("model", type=Path, nargs="?", default=DEFAULT_MODEL, metavar="MODEL.ifc",
                        help=f"a model with a work schedule (default {DEFAULT_MODEL})")
    parser.add_argument("--states", type=int, default=10, metavar="N", help="random states (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="seed drawing the states (default 0)")
    parser.add_argument("--photos-states", type=int, default=2, metavar="N",
                        help="of the states, how many are also rendered and reconstructed (default 2, 0 to skip)")
    parser.add_argument("--pixel-stride", type=int, default=1, help="detection's pixel stride (default 1)")
    parser.add_argument("--preset", choices=("sim-2048", "sim-1024", "test"), default="sim-2048",
                        help="camera preset of the synthetic states (default sim-2048)")
    parser.add_argument("--nearest-surface", action="store_true", help="detect with the nearest-surface reading")
    parser.add_argument("--work", type=Path, default=Path("evaluation-tasks-work"),
                        help="folder for the photo states' photos and reports")
    parser.add_argument("-o", "--output", type=Path, default=Path("docs"),
                        help="folder for evaluation-tasks.json and evaluation-tasks.md (default: docs)")
    parser.set_defaults(func=run)


def run(args) -> int:
    import sys

    from workface.cli._progress import ProgressBar
    from workface.core.detection.pipeline import DetectionParameters
    from workface.core.io.output_folders import check_output_folder
    from workface.evaluation.task_states import evaluate, write_documents

    if args.states < 1:
        raise WorkfaceError("--states must be at least 1")
    if not 0 <= args.photos_states <= args.states:
        raise WorkfaceError("--photos-states must be between 0 and --states")
    check_output_folder(args.output, "report folder")
    if args.photos_states:
        check_output_folder(args.work, "work folder")
    parameters = DetectionParameters(pixel_stride=args.pixel_stride, nearest_surface=args.nearest_surface)
    command = "workface evaluate-tasks " + " ".join(sys.argv[2:])
    with ProgressBar("evaluate-tasks") as progress:
        document = evaluate(args.model, args.states, args.seed, args.photos_states, args.work, parameters,
                            preset=args.preset, progress=progress,
                            on_update=lambda partial: write_documents(partial, command, args.output))
    json_path, md_path = write_documents(document, command, args.output)
    total = document["totals"]["synthetic"]
    print(f"{total['states']} states: task graph {total['graph_mistaken']} mistaken, {total['graph_unknown']} "
          f"unknown; linear {total['linear_mistaken']} mistaken -> {json_path}, {md_path}")
    return 0
