"""Which points lie in an axis-aligned box."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from workface.core.boxes import in_box


def test_points_on_the_box_faces_and_corners_are_inside_and_points_just_past_them_are_not():
    low, high = np.array([0.0, -1.0, 2.0]), np.array([1.0, 1.0, 3.0])
    points = np.array([low, high, [1.0, 0.0, 2.5], [0.5, -1.0, 3.0],
                       [np.nextafter(1.0, 2.0), 0.0, 2.5], [0.5, 0.0, np.nextafter(2.0, 0.0)]])
    assert in_box(points, low, high).tolist() == [True, True, True, True, False, False]


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 3).flatmap(lambda d: st.tuples(
    arrays(np.float64, st.tuples(st.integers(0, 50), st.just(d)), elements=st.sampled_from([-1.0, 0.0, 0.5, 1.0, 2.0])
           | st.floats(-3.0, 3.0)),
    arrays(np.float64, d, elements=st.floats(-2.0, 1.0)),
    arrays(np.float64, d, elements=st.floats(0.0, 3.0)))))
def test_a_point_is_inside_exactly_when_every_coordinate_lies_between_the_corners(case):
    points, low, high = case
    expected = np.all((points >= low) & (points <= high), axis=1)
    assert np.array_equal(in_box(points, low, high), expected)
