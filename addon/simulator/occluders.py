"""Occluders: objects standing between the cameras and the workface, placed by a seed.

The paper's failure cases were occlusions, one a spotlight's leg in front of the bricks. Each
occluder is a spotlight stand, a loaded pallet or a person-sized box, standing on the ground
close in front of the workface, on the line from the cameras to it.

Pure numpy, like :mod:`workface.addon.simulator.props`.
"""

import numpy as np

from workface.addon.simulator.props import SiteObject, cylinder_mesh, merge_meshes, pallet
from workface.core.synthetic.shapes import box_mesh

OCCLUDER_KINDS = ("spotlight_stand", "pallet", "person")
#: Distance (m) across the view between neighbouring occluders: more than two pallet half-diagonals.
SLOT_SPACING = 1.9


def spotlight_stand(foot: np.ndarray, height: float = 1.8) -> tuple[np.ndarray, np.ndarray]:
    """A tripod light stand: three splayed legs, a pole and a lamp head, centred at ``foot`` (3,)."""
    foot = np.asarray(foot, float)
    hub = foot + [0.0, 0.0, 0.6]
    parts = []
    for angle in np.radians([90.0, 210.0, 330.0]):
        # The leg tip is raised by its radius so the tube rests on the ground.
        parts.append(cylinder_mesh(hub, foot + [0.5 * np.cos(angle), 0.5 * np.sin(angle), 0.015], 0.015, segments=8))
    parts.append(cylinder_mesh(hub, foot + [0.0, 0.0, height], 0.018, segments=8))
    parts.append(box_mesh(foot + [-0.2, -0.1, height], foot + [0.2, 0.1, height + 0.3]))
    return merge_meshes(parts)


def person_box(foot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A 0.5 x 0.3 x 1.75 m box standing at ``foot`` (3,)."""
    foot = np.asarray(foot, float)
    return box_mesh(foot + [-0.25, -0.15, 0.0], foot + [0.25, 0.15, 1.75])


def place_occluders(count: int, seed: int, camera_centres: np.ndarray, target: np.ndarray,
                    ground_z: float) -> list[SiteObject]:
    """``count`` occluders between the cameras and ``target``, chosen and placed by ``seed``.

    Parameters
    ----------
    count, seed : int
    camera_centres : (c, 3) float64
        Centres of the rig's cameras; occluders stand between their mean and the target.
    target : (3,) float64
        The point the rig looks at.
    ground_z : float
        Height of the ground the occluders stand on.
    """
    random = np.random.default_rng(seed)
    origin = np.asarray(camera_centres, float).reshape(-1, 3).mean(axis=0)
    target = np.asarray(target, float)
    toward = target[:2] - origin[:2]
    across = np.array([-toward[1], toward[0]]) / max(np.linalg.norm(toward), 1e-9)
    occluders = []
    # Each occluder gets its own slot across the view, so that two never interpenetrate.
    jitter = 0.5 if count == 1 else 0.15
    for index in range(count):
        kind = OCCLUDER_KINDS[int(random.integers(len(OCCLUDER_KINDS)))]
        slot = (index - (count - 1) / 2.0) * SLOT_SPACING + random.uniform(-jitter, jitter)
        # Close to the workface, as the paper's spotlight was: it hides part of it, not the whole view.
        xy = origin[:2] + random.uniform(0.55, 0.8) * toward + slot * across
        foot = np.array([xy[0], xy[1], ground_z])
        if kind == "spotlight_stand":
            mesh, material = spotlight_stand(foot), "metal"
        elif kind == "pallet":
            mesh, material = pallet(foot - [0.6, 0.5, 0.0], load_height=0.4), "wood"
        else:
            mesh, material = person_box(foot), "cloth"
        occluders.append(SiteObject(f"occluder_{index:02d}_{kind}", material, *mesh))
    return occluders
