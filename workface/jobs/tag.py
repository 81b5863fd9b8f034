"""Tagging elements of an IFC file with a plan step and/or a material, for ``workface tag``."""

import os
import re
from pathlib import Path

from workface.errors import WorkfaceError, listing

_ID_SEPARATORS = re.compile(r"[\s,;]+")


def requested_ids(ids: list[str], ids_file: Path | None) -> list[str]:
    """GlobalIds from the command line and the optional file, in order, without repeats.

    The file holds ids separated by whitespace, commas or semicolons; ``#`` starts a comment.
    """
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
    """The physical elements with these GlobalIds.

    WorkfaceError names the ids that the model lacks or that are no physical elements, and the
    GlobalIds that several elements share (tagging would reach only one of them).
    """
    from workface.ifc_tools.elements import physical_elements

    elements = {element.GlobalId: element for element in physical_elements(model)}
    found = [elements[global_id] for global_id in ids if global_id in elements]
    missing = [global_id for global_id in ids if global_id not in elements]
    if missing:
        raise WorkfaceError(f"{len(missing)} id(s) are not elements of the model: {listing(missing)}")
    return found


def tag_elements(model_path: str | os.PathLike, ids: list[str], step: int | None = None,
                 material: str | None = None, category: str | None = None,
                 output: str | os.PathLike | None = None, backup: bool = True) -> int:
    """Set the plan step and/or the material of the elements ``ids`` of the IFC file, and save it atomically.

    Parameters
    ----------
    model_path : path-like
        The IFC file to tag.
    ids : list of str
        GlobalIds of the elements (:func:`requested_ids`); all must be elements of the model.
    step : int, optional
        Plan step (property set Workface_Plan, Step); refused when it would leave a step of the
        model's plan without elements (steps run 1..N).
    material : str, optional
        Material name, replacing the elements' material; an existing IfcMaterial of that name is reused.
    category : str, optional
        Category of a newly created material (IFC4 and later).
    output : path-like, optional
        Where to write the tagged model; ``model_path`` itself by default.
    backup : bool
        Saving in place, keep the previous file as ``MODEL.ifc.bak``.

    Returns
    -------
    int
        How many elements were tagged.
    """
    from workface.ifc_tools.model_io import open_ifc, save_ifc_atomic
    from workface.ifc_tools.plan_steps import tag_step
    from workface.ifc_tools.tags import set_material

    model = open_ifc(model_path)
    elements = elements_by_id(model, ids)
    if step is not None:
        tag_step(model, elements, step)
    if material is not None:
        set_material(model, elements, material, category=category)
    in_place = output is None or _same_file(Path(output), Path(model_path))
    save_ifc_atomic(model, model_path if output is None else output, backup=in_place and backup)
    return len(elements)


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve()
    except OSError:
        return False
