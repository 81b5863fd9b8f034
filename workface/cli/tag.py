"""``workface tag``: give many elements a plan step and/or a material, stored in the IFC file."""

from pathlib import Path

from workface.errors import WorkfaceError


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "tag",
        help="tag elements with a plan step and/or a material",
        description="Set the plan step (property set Workface_Plan, Step) and/or the material "
        "(IfcRelAssociatesMaterial, replacing the old one) of the elements with the given GlobalIds, "
        "then save the model atomically. Saving in place keeps MODEL.ifc.bak unless --no-backup.",
    )
    parser.add_argument("model", type=Path, help="IFC file to tag")
    parser.add_argument("--step", type=int,
                        help="plan step: a positive integer that leaves no step of the plan without elements "
                             "(steps run 1..N, so a model tagged up to step N takes at most N+1)")
    parser.add_argument("--material", help="material name; an existing IfcMaterial of that name is reused")
    parser.add_argument("--category", help="category of a newly created material (IFC4 and later), e.g. masonry")
    parser.add_argument("--ids", nargs="+", default=[], metavar="GUID", help="GlobalIds of the elements to tag")
    parser.add_argument(
        "--ids-from", type=Path, metavar="FILE",
        help="file of GlobalIds separated by whitespace, commas or semicolons; '#' starts a comment",
    )
    parser.add_argument("-o", "--output", type=Path, help="write the tagged model here instead of in place")
    parser.add_argument("--no-backup", action="store_true", help="do not keep MODEL.ifc.bak when saving in place")
    parser.set_defaults(func=run)


def run(args) -> int:
    from workface.jobs.tag import requested_ids, tag_elements

    if args.step is None and args.material is None:
        raise WorkfaceError("nothing to tag: give --step and/or --material")
    ids = requested_ids(args.ids, args.ids_from)
    target = args.output if args.output is not None else args.model
    tagged = tag_elements(args.model, ids, args.step, args.material, args.category, args.output,
                          backup=not args.no_backup)
    what = [f"step {args.step}" if args.step is not None else None,
            f"material {args.material!r}" if args.material is not None else None]
    print(f"tagged {tagged} elements with {' and '.join(t for t in what if t)}: {target}")
    return 0
