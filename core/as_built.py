"""The as-built state: which planned elements stand on site, as a set of element ids.

A linear plan built through step S is one such set, the elements placed at steps 1..S
(:func:`ids_built_through`); crews working a task graph in parallel leave any other set.
The synthetic cloud and the site simulator take the set; :func:`as_built_ids` turns what a
caller gives (a step or ids) into it, and refuses ids the plan does not have.
"""

from collections.abc import Iterable, Sequence

from workface.errors import WorkfaceError, listing


def ids_built_through(element_ids: Sequence[str], element_steps: Sequence[int], built_through: int) -> frozenset[str]:
    """The ids of the elements placed at steps ``<= built_through`` (0: none).

    Parameters
    ----------
    element_ids : (m,) sequence of str
        The planned elements' ids.
    element_steps : (m,) sequence of int
        Their plan steps, in the same order.
    built_through : int
        Last placed step, 0 or more.
    """
    if built_through < 0:
        raise WorkfaceError(f"--built-through must be 0 or a plan step, got {built_through}")
    return frozenset(element_id for element_id, step in zip(element_ids, element_steps, strict=True)
                     if step <= built_through)


def check_planned_ids(ids: Iterable[str], planned_ids: Iterable[str]) -> frozenset[str]:
    """``ids`` as a set; raise WorkfaceError naming those that are not among ``planned_ids``."""
    ids = list(dict.fromkeys(ids))
    planned = set(planned_ids)
    unknown = [element_id for element_id in ids if element_id not in planned]
    if unknown:
        raise WorkfaceError(f"{len(unknown)} of the {len(ids)} built element ids are not planned elements of the "
                            f"model (tagged with a plan step, with geometry): {listing(unknown)}")
    return frozenset(ids)


def as_built_ids(element_ids: Sequence[str], element_steps: Sequence[int], built_through: int | None = None,
                 built_ids: Iterable[str] | None = None) -> frozenset[str]:
    """The as-built state given either as a plan step or as the built elements' ids.

    Parameters
    ----------
    element_ids : (m,) sequence of str
        The planned elements' ids.
    element_steps : (m,) sequence of int
        Their plan steps, in the same order.
    built_through : int, optional
        The elements placed at steps ``<= built_through`` are built.
    built_ids : iterable of str, optional
        The ids of the built elements, all among ``element_ids``.

    Exactly one of ``built_through`` and ``built_ids`` is given.
    """
    if built_through is not None and built_ids is not None:
        raise WorkfaceError("give the as-built state as --built-through or as --built-elements, not both")
    if built_through is None and built_ids is None:
        raise WorkfaceError("the as-built state is missing: give --built-through or --built-elements")
    if built_ids is not None:
        return check_planned_ids(built_ids, element_ids)
    return ids_built_through(element_ids, element_steps, built_through)
