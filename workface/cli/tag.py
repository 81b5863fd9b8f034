"""``workface tag``: give many elements a plan step and/or a material, stored in the IFC file."""

import re
from pathlib import Path

from workface.errors import WorkfaceError

_ID_SEPARATORS = re.compile(r"[\s,;]+")


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "tag",
        help="tag elements with a plan step and/or a material",
        description="Set the plan step (property set Workface_Plan, Step) and/or the material "
        "(IfcRelAssociatesMaterial, replacing the old one) of the elements with the given GlobalIds, "
        "then save the model atomically. Saving in place keeps MODEL.ifc.bak unless --no-backup.",
    )
    parser.add_argument("model", type=Path, help="IFC file to tag")
    parser.add_argument("--step", type=int, help="plan step (positive integer)")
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
    from workface.ifc_tools.model_io import open_ifc, save_ifc_atomic
    from workface.ifc_tools.tags import set_material, set_step

    if args.step is None and args.material is None:
        raise WorkfaceError("nothing to tag: give --step and/or --material")
    ids = requested_ids(args.ids, args.ids_from)
    model = open_ifc(args.model)
    elements = elements_by_id(model, ids)
    if args.step is not None:
        set_step(model, elements, args.step)
    if args.material is not None:
        set_material(model, elements, args.material, category=args.category)
    target = args.output if args.output is not None else args.model
    in_place = args.output is None or _same_file(args.output, args.model)
    save_ifc_atomic(model, target, backup=in_place and not args.no_backup)
    tagged = [f"step {args.step}" if args.step is not None else None,
              f"material {args.material!r}" if args.material is not None else None]
    print(f"tagged {len(elements)} elements with {' and '.join(t for t in tagged if t)}: {target}")
    return 0


def requested_ids(ids: list[str], ids_file: Path | None) -> list[str]:
    """GlobalIds from the command line and the optional file, in order, without repeats."""
    collected = list(ids)
    if ids_file is not None:
        try:
            text = ids_file.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            raise WorkfaceError(f"{ids_file}: cannot read the id file ({error.__class__.__name__})") from error
        for line in text.splitlines():
            collected += [token for token in _ID_SEPARATORS.split(line.split("#", 1)[0]) if token]
    if not collected:
        raise WorkfaceError("no elements given: use --ids GUID ... and/or --ids-from FILE")
    return list(dict.fromkeys(collected))


def elements_by_id(model, ids: list[str]) -> list:
    """The entities with these GlobalIds; WorkfaceError naming the ids that the model lacks or that are no elements."""
    found, missing = [], []
    for global_id in ids:
        try:
            entity = model.by_guid(global_id)
        except RuntimeError:
            entity = None
        if entity is None or not entity.is_a("IfcElement"):
            missing.append(global_id)
        else:
            found.append(entity)
    if missing:
        shown = ", ".join(missing[:5]) + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
        raise WorkfaceError(f"{len(missing)} id(s) are not elements of the model: {shown}")
    return found


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve()
    except OSError:
        return False
