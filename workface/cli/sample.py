"""``workface sample``: write one of the built-in masonry sample models as IFC4."""

import argparse


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "sample",
        help="write a sample masonry model (foundation, cmu-corner, site or house) as IFC4",
        description="Write a parametric masonry sample model as IFC4 with materials, plan steps and a 4D schedule.",
    )
    parser.add_argument("kind", choices=("foundation", "cmu-corner", "site", "house"), help="which sample model")
    parser.add_argument("--elements", type=int, default=None, help="number of units (site only; default 10000)")
    parser.add_argument("--seed", type=int, default=0, help="seed for GlobalIds and the site layout (default 0)")
    parser.add_argument("--bond", choices=("running", "stack"), default="running",
                        help="bond pattern (default running)")
    parser.add_argument("-o", "--output", required=True, help="IFC file to write")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from workface.cli._progress import ProgressBar
    from workface.ifc_tools.model_io import save_ifc_atomic
    from workface.sample_models.generate import generate_sample, sample_summary

    with ProgressBar(f"sample {args.kind}") as progress:
        model = generate_sample(args.kind, elements=args.elements, seed=args.seed, bond=args.bond, progress=progress)
        path = save_ifc_atomic(model, args.output, backup=False)
    print(f"wrote {path}: {sample_summary(model)}")
    return 0
