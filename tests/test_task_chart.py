"""tasks.png (core.io.task_chart): one bar per task, coloured by its state, on the task states of real detections."""

import dataclasses
import datetime

import numpy as np
import pytest
from PIL import Image
from test_task_states import PARAMETERS, course_ids, crews_plan, crews_scene, states_of

from workface.core.detection.task_states import COMPLETE, IMPLIED, IN_PROGRESS, NOT_STARTED, NOT_VISIBLE, OBSERVED
from workface.core.io.task_chart import _IN_PROGRESS_REST, STATE_COLORS, task_chart_picture, write_task_chart
from workface.core.planning.task_plan import START_START, TaskLink

BLACK = (0, 0, 0)


def rgb(color) -> tuple[int, ...]:
    return tuple(round(255 * channel) for channel in color)


def inside(picture, index: int, inset: int = 4) -> np.ndarray:
    """``(n, 3)`` the pixels of bar ``index`` within ``inset`` pixels of its outline."""
    left, top, right, bottom = picture.bars[index]
    return picture.pixels[top + inset:bottom - inset + 1, left + inset:right - inset + 1].reshape(-1, 3)


def share_of(pixels: np.ndarray, color) -> float:
    return float(np.all(pixels == color, axis=1).mean())


@pytest.fixture(scope="module")
def implied_states():
    """Wall a and course b0 built, only wall b's camera left: a0-a3 complete by precedence, b0 seen complete."""
    elements = crews_scene(set())[0]
    built = set().union(*(course_ids(elements, "a", course) for course in range(4)), course_ids(elements, "b", 0))
    elements, cameras, cloud = crews_scene(built)
    plan = crews_plan(elements, [TaskLink("a3", "b0")])
    return states_of(elements, cameras[1:], cloud, plan, dataclasses.replace(PARAMETERS, max_distance=1.9))


@pytest.fixture(scope="module")
def started_states():
    """Two units of course b0 built; a0 starts with b0: b0 seen in progress, a0 in progress by precedence."""
    elements = crews_scene(set())[0]
    elements, cameras, cloud = crews_scene(set(sorted(course_ids(elements, "b", 0))[:2]))
    plan = crews_plan(elements, [TaskLink("a0", "b0", START_START, 2.0)])
    return states_of(elements, cameras[1:], cloud, plan, dataclasses.replace(PARAMETERS, max_distance=1.9))


def test_each_bar_is_filled_with_its_states_colour_and_implied_states_are_hatched(implied_states):
    picture = task_chart_picture(implied_states)
    assert len(picture.bars) == len(implied_states.states)
    seen = set()
    for index, state in enumerate(implied_states.states):
        pixels = inside(picture, index)
        color = rgb(STATE_COLORS[state.state])
        if state.evidence == IMPLIED:
            assert 0.5 < share_of(pixels, color) < 0.95 and share_of(pixels, BLACK) > 0.02, state.task.id
        else:
            assert share_of(pixels, color) == 1.0, state.task.id
        seen.add((state.state, state.evidence))
    assert {(COMPLETE, IMPLIED), (COMPLETE, OBSERVED)} <= seen
    assert seen & {(NOT_STARTED, OBSERVED), (NOT_VISIBLE, OBSERVED)}


def test_a_task_in_progress_fills_its_built_share_in_dark_amber(started_states):
    picture = task_chart_picture(started_states)
    by_id = {state.task.id: index for index, state in enumerate(started_states.states)}
    state = started_states.states[by_id["b0"]]
    assert state.state == IN_PROGRESS and state.evidence == OBSERVED and 0.0 < state.built_fraction < 1.0
    left, top, right, bottom = picture.bars[by_id["b0"]]
    row = picture.pixels[(top + bottom) // 2, left + 4:right - 3]
    built = np.all(row == rgb(STATE_COLORS[IN_PROGRESS]), axis=1)
    rest = np.all(row == rgb(_IN_PROGRESS_REST), axis=1)
    assert np.all(built | rest)
    # The built share is on the left, then the rest, split at the built fraction.
    assert not np.any(built[np.argmax(rest):])
    assert abs((left + 4 + built.sum() - left) / (right - left) - state.built_fraction) < 0.02


def test_frontier_tasks_are_outlined_bold(implied_states):
    picture = task_chart_picture(implied_states)
    for index, state in enumerate(implied_states.states):
        left, top, right, bottom = picture.bars[index]
        edge = picture.pixels[(top + bottom) // 2, left:left + 3]
        outline = int(np.all(edge == BLACK, axis=1).sum())
        assert outline == (3 if state.task.id in implied_states.frontier else 1), state.task.id


def test_with_schedule_dates_the_bars_span_them_and_the_capture_is_a_dashed_line(implied_states, tmp_path):
    first = datetime.datetime(2026, 3, 2)
    dated = [dataclasses.replace(state, task=dataclasses.replace(
        state.task, start=first + datetime.timedelta(days=2 * index),
        finish=first + datetime.timedelta(days=2 * index + 4))) for index, state in enumerate(implied_states.states)]
    states = dataclasses.replace(implied_states, states=dated)
    capture = datetime.date(2026, 3, 9)
    picture = task_chart_picture(states, capture)
    widths = picture.bars[:, 2] - picture.bars[:, 0]
    lefts = picture.bars[:, 0]
    # Four days long, starting two days apart.
    assert np.ptp(widths) <= 1 and np.all(np.abs(np.diff(lefts) - widths[0] / 2) <= 1)
    # The capture, seven days after the first start: a black column broken into dashes, between the bars' rows.
    # Within 2 px: the bars' ends and the line are each rounded to whole pixels.
    x = round(lefts[0] + widths[0] * 7 / 4)
    rows = slice(picture.bars[:, 1].min(), picture.bars[:, 3].max())
    dashed = max(np.all(picture.pixels[rows, column] == BLACK, axis=1).mean() for column in range(x - 2, x + 3))
    assert 0.4 < dashed < 0.9
    path = write_task_chart(tmp_path / "tasks.png", states, capture)
    assert np.array_equal(np.asarray(Image.open(path).convert("RGB")), picture.pixels)
