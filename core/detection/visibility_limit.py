"""The visibility limit a capture calls for, when the user gives none.

The paper's 4 m (``DetectionParameters.max_distance``) is for a camera at the work face. A drone
survey looks from 25 m, a scanner from 10 m or more: with 4 m no voxel would be visible, and
every step would read as not built. So when no limit is given, the cameras' distances choose
one: with most cameras within the paper's limit of the nearest planned surface it stays; else it
is the distance within which nine cameras in ten have a planned surface, grown by half to reach
the far side of what they look at.
"""

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from workface.core.cameras.camera import Camera
from workface.core.detection.occlusion import PlannedSurface
from workface.core.planned import PlannedElement

#: Share of the cameras whose nearest planned surface the chosen limit must reach.
CAMERAS_REACHED = 0.9
#: The chosen limit over that distance: a camera sees surfaces beyond the nearest one.
FAR_SIDE_FACTOR = 1.5


@dataclass(frozen=True)
class VisibilityLimit:
    """The limit in metres, and how it was chosen (``"parameters"``: as given, ``"paper"``: the least
    limit, which the cameras did not need to pass, or ``"cameras"``)."""

    metres: float
    source: str
    camera_distance: float | None = None

    def to_dict(self) -> dict:
        return {"metres": self.metres, "source": self.source, "camera_distance": self.camera_distance}

    def explanation(self) -> str | None:
        """A sentence for the report's warnings when the cameras chose the limit; None otherwise."""
        if self.source != "cameras":
            return None
        return (f"{100 * CAMERAS_REACHED:.0f}% of the cameras are within {self.camera_distance:.1f} m of a planned "
                f"surface, farther than the paper's visibility limit for a camera at the work face; the limit is "
                f"{self.metres:g} m, chosen from the cameras' distances (--max-distance sets another)")


def camera_visibility_limit(cameras: Sequence[Camera], elements: Sequence[PlannedElement],
                            paper_limit: float) -> VisibilityLimit:
    """The visibility limit for ``cameras`` looking at ``elements`` when none is given.

    Parameters
    ----------
    cameras : sequence of Camera
    elements : sequence of PlannedElement
    paper_limit : float
        The paper's limit, kept when the cameras are near enough.
    """
    centres = np.array([camera.centre_world for camera in cameras], dtype=np.float64).reshape(-1, 3)
    distances = PlannedSurface(elements).distance(centres)
    reach = float(np.quantile(distances, CAMERAS_REACHED)) if len(distances) else 0.0
    if reach <= paper_limit:
        return VisibilityLimit(paper_limit, "paper", reach)
    return VisibilityLimit(float(np.ceil(FAR_SIDE_FACTOR * reach)), "cameras", reach)


def with_visibility_limit(parameters, cameras: Sequence[Camera], elements: Sequence[PlannedElement]):
    """``parameters`` (a ``DetectionParameters``) with the visibility limit the capture calls for, and that limit.

    Where ``parameters.max_distance_from_cameras`` is set, ``max_distance`` is the least limit and
    :func:`camera_visibility_limit` chooses; the parameters returned take the choice as given, so
    a second call keeps it. Otherwise ``parameters`` are returned as they are.
    """
    if not parameters.max_distance_from_cameras:
        return parameters, VisibilityLimit(parameters.max_distance, "parameters")
    limit = camera_visibility_limit(cameras, elements, parameters.max_distance)
    return replace(parameters, max_distance=limit.metres, max_distance_from_cameras=False), limit
