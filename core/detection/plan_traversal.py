"""Eq. 3 and the plan traversal that finds the current step (paper §3.4.3).

The probability of observing element e when the model is evaluated at step k is
``P = O / (O + E)`` over the voxels e owns in ``V_k`` that are visible (eq. 3); with no visible
voxel (O + E = 0) the element is *not visible* (NaN, white on the board). An element is detected
when P is greater than the threshold.

The traversal goes from the last step N down to 1 along the board's diagonal: step k is complete
when its elements, evaluated at k, are detected. Not-visible elements are left out of that test:
their P is undefined, which is no evidence that they are missing; but a step with no visible
element at all gives no evidence that it was built, so it is not complete (the paper requires the
images to show the elements of the last placed step). The current step is the step after the
first complete one found; if none is complete it is the first step.

A rig that sees only the work face leaves the steps before it out of view. A step is begun only
once the step before it is finished, so unseen steps followed by a seen step with detected
elements were finished: :func:`implied_columns` finds them, and with
``DetectionParameters.implied_unseen_steps`` (the default) they count as complete, so they do
not stop the traversal. Where the seen steps show nothing built, unseen steps stay not complete.
"""

import numpy as np


def element_probability(occupied: np.ndarray, empty: np.ndarray, placed: np.ndarray) -> np.ndarray:
    """Eq. 3 for every element and step column.

    Parameters
    ----------
    occupied, empty : (E, K) int64
        Occupied and empty voxel counts.
    placed : (E, K) bool
        Whether the element is placed by the column's step.

    Returns
    -------
    (E, K) float64
        O / (O + E); NaN where not placed or O + E = 0.
    """
    total = occupied + empty
    with np.errstate(invalid="ignore", divide="ignore"):
        probability = occupied / total
    probability[(total == 0) | ~placed] = np.nan
    return probability


def detected(probability: np.ndarray, threshold: float) -> np.ndarray:
    """``(E, K) bool``: probability greater than ``threshold`` (NaN is not detected)."""
    with np.errstate(invalid="ignore"):
        return np.nan_to_num(probability, nan=-np.inf) > threshold


def own_step_probability(element_column: np.ndarray, probability: np.ndarray) -> np.ndarray:
    """``(E,) float64``: each element's P evaluated at its own step column (the board's diagonal)."""
    return probability[np.arange(len(element_column)), element_column]


def plan_order_fit(element_column: np.ndarray, probability: np.ndarray, threshold: float) -> float:
    """How well the best built prefix of the plan explains the visible elements' P, margins summed.

    A linear plan is built in order: for the true state, the elements of the steps up to some
    column are present and the others absent. For each candidate last column j this sums, over the
    visible elements (each at its own step), ``P - threshold`` for those of columns <= j and
    ``threshold - P`` for those after j; the best j's sum is returned. Holes, detections out of
    order and P near the threshold all lower it; so do elements the cameras do not see, which add
    nothing. A cloud registered onto the wrong part of a plan, or site clutter laid onto it, leaves
    such a board, so the fit tells poses apart where the geometry cannot.

    Parameters
    ----------
    element_column : (E,) int64
    probability : (E, K) float64
    threshold : float
    """
    diagonal = own_step_probability(element_column, probability)
    visible = ~np.isnan(diagonal)
    n_columns = probability.shape[1]
    margin = np.bincount(element_column[visible], weights=diagonal[visible] - threshold, minlength=n_columns)
    # Built through j: the margins of columns <= j count for the prefix, those after against it.
    built = np.concatenate([[0.0], np.cumsum(margin)])
    return float(np.max(2.0 * built - margin.sum()))


def complete_columns(element_column: np.ndarray, probability: np.ndarray, threshold: float) -> np.ndarray:
    """``(K,) bool``: for each step column j, whether the step's own elements, evaluated at j, make it complete.

    Parameters
    ----------
    element_column : (E,) int64
        Step column of each element.
    probability : (E, K) float64
    threshold : float
    """
    seen, missed, _ = _step_evidence(element_column, probability, threshold)
    return seen & ~missed


def implied_columns(element_column: np.ndarray, probability: np.ndarray, threshold: float) -> np.ndarray:
    """``(K,) bool``: step columns with no visible element whose next column with one has a detected element.

    Parameters are those of :func:`complete_columns`.
    """
    seen, _, found = _step_evidence(element_column, probability, threshold)
    implied = np.zeros(len(seen), dtype=bool)
    next_seen_started = False
    for column in range(len(seen) - 1, -1, -1):
        if seen[column]:
            next_seen_started = bool(found[column])
        else:
            implied[column] = next_seen_started
    return implied


def _step_evidence(element_column: np.ndarray, probability: np.ndarray,
                   threshold: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Three ``(K,) bool`` per step column, over the step's elements evaluated at their own column: whether one
    is visible, one is visible and not detected, one is detected."""
    n_columns = probability.shape[1]
    diagonal = own_step_probability(element_column, probability)
    visible = ~np.isnan(diagonal)
    found = detected(diagonal, threshold)
    return tuple(np.bincount(element_column[mask], minlength=n_columns) > 0
                 for mask in (visible, visible & ~found, found))


def counted_columns(element_column: np.ndarray, probability: np.ndarray, threshold: float,
                    implied_unseen_steps: bool) -> tuple[np.ndarray, np.ndarray]:
    """``(K,) bool`` twice: the step columns the traversal counts as complete (complete, or implied with
    ``implied_unseen_steps``), and the implied ones among them.

    Parameters are those of :func:`complete_columns`.
    """
    implied = np.zeros(probability.shape[1], dtype=bool)
    if implied_unseen_steps:
        implied = implied_columns(element_column, probability, threshold)
    return complete_columns(element_column, probability, threshold) | implied, implied


def traverse_plan(steps: np.ndarray, complete: np.ndarray) -> tuple[int, int]:
    """The backwards traversal from step N.

    Parameters
    ----------
    steps : (K,) int64
        Sorted plan steps.
    complete : (K,) bool
        :func:`complete_columns`.

    Returns
    -------
    last_completed_step : int
        Plan step of the last complete column found going backwards, 0 if none.
    current_step : int
        The next plan step after it (``steps[0]`` if none, ``steps[-1] + 1`` when the last step is complete).
    """
    found = np.flatnonzero(complete)
    if len(found) == 0:
        return 0, int(steps[0]) if len(steps) else 1
    column = int(found[-1])
    if column == len(steps) - 1:
        return int(steps[column]), int(steps[column]) + 1
    return int(steps[column]), int(steps[column + 1])
