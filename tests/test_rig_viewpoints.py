"""A rig camera's up vector fixes the roll of its image, so it must point across the line of sight."""

import numpy as np
import pytest

from workface.core.cameras.rigs import Viewpoint
from workface.errors import WorkfaceError


@pytest.mark.parametrize("up", [[0, 0, 0], [1, 0, 0], [-2, 0, 0]])
def test_an_up_vector_that_is_zero_or_along_the_line_of_sight_is_refused(up):
    with pytest.raises(WorkfaceError, match=r"rig camera cam_00: up .* is zero or along the line of sight"):
        Viewpoint("cam_00", eye=np.zeros(3), target=np.array([3.0, 0.0, 0.0]), up=np.array(up, dtype=float))


def test_an_up_vector_at_an_angle_to_the_line_of_sight_is_kept():
    viewpoint = Viewpoint("cam_00", eye=np.zeros(3), target=np.array([3.0, 0.0, 1.0]), up=np.array([0.0, 0.0, 1.0]))
    assert viewpoint.up.tolist() == [0.0, 0.0, 1.0]
