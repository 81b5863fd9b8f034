"""``workface check``: is the model ready for progress detection? Workface's IDS specification, run with ifctester."""

import sys
from pathlib import Path

from workface.errors import WorkfaceError

#: Exit code of a model that fails the check (2 stays a file that cannot be read).
EXIT_FAILS = 1


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "check",
        help="check that a model has what detection needs (IDS)",
        description="Run workface.ids, an IDS 1.0 specification, on the model with ifctester: every physical "
        "element has body geometry, a material, and a plan step or a task output; plan steps are positive "
        "integers. Prints what fails. Exit code 0 when the model passes, 1 when it does not, 2 when the file "
        "cannot be read.",
    )
    parser.add_argument("model", type=Path, help="IFC file")
    parser.add_argument("--html", type=Path, metavar="REPORT.html", help="also write ifctester's HTML report")
    parser.add_argument("--ids", type=Path, metavar="FILE.ids", help="another IDS specification to run instead")
    parser.set_defaults(func=run)


def run(args) -> int:
    from workface.ifc_tools.model_check import WORKFACE_IDS, check_model, write_html_report
    from workface.ifc_tools.model_io import open_ifc

    if args.html is not None and args.html.is_dir():
        raise WorkfaceError(f"--html {args.html}: is a folder; give the name of the report file to write")
    model = open_ifc(args.model)
    check = check_model(model, args.model, args.ids or WORKFACE_IDS)
    for line in check.summary_lines():
        print(line)
    if args.html is not None:
        write_html_report(check, args.html)
        print(f"report written: {args.html}", file=sys.stderr)
    total, name = len(check.specifications), (args.ids or WORKFACE_IDS).name
    verdict = f"passes all {total}" if check.passed else f"fails {len(check.failed)} of {total}"
    print(f"{args.model}: {verdict} specifications of {name}")
    return 0 if check.passed else EXIT_FAILS
