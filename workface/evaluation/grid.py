"""The evaluation grid: which reconstructions reproduce which row of the paper's Table 2.

A case fixes everything upstream of the photos: the sample model, how far it is built, the
camera rig, the lighting, the camera preset and the occluders. The photos are rendered from
the case; nothing downstream of the renders sees the case's ``built_through``.
"""

from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace

FOUNDATION_STEPS = 57
CMU_CORNER_STEPS = 10

#: Steps of the foundation plan evaluated under each lighting preset: as many as the paper's
#: physical sets had (8 morning, 18 afternoon, 8 evening), spread over the plan.
LIGHTING_STEP_COUNTS = {"morning": 8, "noon": 18, "evening": 8}

#: Steps of cmu_corner each rig photographs without poses, under each lighting.
UNKNOWN_POSE_STEP_COUNT = 5

#: The paper's occluded simulations failed at step 23; we add steps on other faces.
OCCLUDED_STEPS = (12, 23, 35, 48)


@dataclass(frozen=True)
class EvaluationCase:
    """One reconstruction of the grid.

    Attributes
    ----------
    setting : str
        The Table 2 row the case belongs to.
    model : str
        Sample model name: ``foundation`` or ``cmu_corner``.
    built_through : int
        Last plan step whose elements are placed in the rendered scene.
    rig : str
        ``workface`` (a 4-camera group aimed at the work face of the next step),
        ``tripod12`` (the physical sets' 12-image tripod pattern), or the ``group4`` and
        ``around8`` rig presets of ``workface simulate --rig-preset``.
    position : int
        Which of the tripod's 4 positions around the model (0 for other rigs).
    lighting : str
    preset : str
        Camera preset (``sim-2048``, ``zed2i``, ``test``).
    occluders : int
    seed : int
    occlusion_aware : bool
        Detect with Workface's occlusion-aware mode instead of the paper's method.
    nearest_surface : bool
        Detect with Workface's nearest-surface attribution of the as-built points.
    known_poses : bool
        Reconstruct with the rendered cameras' poses; without them, the photos are put through
        structure from motion and registered to the plan, as a phone's walk-around would be. The
        stereo camera's sets (``tripod12``) are always reconstructed without poses.
    """

    setting: str
    model: str
    built_through: int
    rig: str = "workface"
    position: int = 0
    lighting: str = "noon"
    preset: str = "sim-2048"
    occluders: int = 0
    seed: int = 0
    occlusion_aware: bool = False
    nearest_surface: bool = False
    known_poses: bool = True

    @property
    def key(self) -> str:
        """A file-name-safe identifier, stable between runs, used to resume."""
        return (f"{self.setting}-{self.model}-k{self.built_through:02d}-{self.rig}{self.position}"
                f"-{self.lighting}-{self.preset}-o{self.occluders}-s{self.seed}"
                + ("-aware" if self.occlusion_aware else "") + ("-nearest" if self.nearest_surface else ""))

    def to_dict(self) -> dict:
        return asdict(self)


def spread_steps(count: int, n_steps: int) -> list[int]:
    """``count`` plan steps spread evenly over ``1..n_steps``, always including the last."""
    if count >= n_steps:
        return list(range(1, n_steps + 1))
    if count == 1:
        return [n_steps]
    return sorted({round(1 + i * (n_steps - 1) / (count - 1)) for i in range(count)})


def simulation_cases(preset: str = "sim-2048") -> list[EvaluationCase]:
    """The paper's simulation row: ``foundation`` at every step, one 4-camera group, noon."""
    return [EvaluationCase("simulation", "foundation", k, preset=preset)
            for k in range(1, FOUNDATION_STEPS + 1)]


def lighting_cases(preset: str = "sim-2048") -> list[EvaluationCase]:
    """``foundation`` under the morning, noon and evening presets at a spread of steps."""
    return [EvaluationCase(lighting, "foundation", k, lighting=lighting, preset=preset)
            for lighting, count in LIGHTING_STEP_COUNTS.items()
            for k in spread_steps(count, FOUNDATION_STEPS)]


def physical_cases(preset: str = "zed2i") -> list[EvaluationCase]:
    """The physical experiment's analogue on ``cmu_corner`` with the ZED 2i and tripod sets.

    ``preset`` is the ZED 2i's by default; ``test`` takes the same sets at 640 × 480.

    Steps 6 and 10 under each lighting at 4 positions about 90° apart, plus every step at one
    position in the afternoon (noon preset): the paper's 34 variations.
    """
    cases = [EvaluationCase(f"physical {lighting}", "cmu_corner", k, rig="tripod12", position=position,
                            lighting=lighting, preset=preset)
             for lighting in ("morning", "noon", "evening")
             for k in (6, 10)
             for position in range(4)]
    # The every-step series is captured on its own (seed 1), so its steps 6 and 10
    # count apart from the station sets: 8 + 10 = the paper's 18 afternoon reconstructions.
    cases += [EvaluationCase("physical noon", "cmu_corner", k, rig="tripod12", position=0,
                             lighting="noon", preset=preset, seed=1)
              for k in range(1, CMU_CORNER_STEPS + 1)]
    return cases


def occluded_cases(preset: str = "sim-2048") -> list[EvaluationCase]:
    """``foundation`` with an occluder in front of the work face, including the paper's step 23.

    Each scene is detected twice: with the paper's method and with the occlusion-aware mode.
    """
    return [EvaluationCase(setting, "foundation", k, occluders=1, seed=k, preset=preset, occlusion_aware=aware)
            for setting, aware in (("sim. occluded", False), ("sim. occluded, occlusion-aware", True))
            for k in OCCLUDED_STEPS]


def nearest_surface_cases(preset: str = "sim-2048") -> list[EvaluationCase]:
    """The simulation and lighting scenes again, detected with the nearest-surface attribution."""
    return [replace(case, setting=f"{case.setting}, nearest-surface", nearest_surface=True)
            for case in simulation_cases(preset) + lighting_cases(preset)]


def unknown_pose_cases(preset: str = "test") -> list[EvaluationCase]:
    """``cmu_corner`` photographed by every rig preset under every lighting, reconstructed without poses."""
    from workface.core.cameras.rigs import RIG_PRESETS

    return [EvaluationCase(f"unknown poses, {rig}, {lighting}", "cmu_corner", k, rig=rig, lighting=lighting,
                           preset=preset, known_poses=False)
            for rig in RIG_PRESETS
            for lighting in ("morning", "noon", "evening")
            for k in spread_steps(UNKNOWN_POSE_STEP_COUNT, CMU_CORNER_STEPS)]


def full_grid(preset: str = "sim-2048", physical_preset: str = "zed2i") -> list[EvaluationCase]:
    """Every row of Table 2, and Workface's rows beyond the paper's method."""
    return (simulation_cases(preset) + lighting_cases(preset) + physical_cases(physical_preset)
            + occluded_cases(preset) + nearest_surface_cases(preset) + unknown_pose_cases(physical_preset))


#: The grids ``workface evaluate --grid`` runs, by name.
GRID_NAMES = ("full", "simulation", "lighting", "physical", "occluded", "nearest-surface", "unknown-poses")


def named_grids(names: Sequence[str], preset: str = "sim-2048", physical_preset: str = "zed2i",
                per_setting: int | None = None) -> list[EvaluationCase]:
    """The cases of the grids ``names`` (of :data:`GRID_NAMES`), one grid after the other.

    ``preset`` photographs the foundation rows, ``physical_preset`` the cmu_corner sets (the physical
    analogue's tripod sets and the sets without poses); with ``per_setting``, at most that many cases
    of each setting are kept (:func:`subset`).
    """
    choose = {"full": lambda: full_grid(preset, physical_preset),
              "simulation": lambda: simulation_cases(preset),
              "lighting": lambda: lighting_cases(preset),
              "occluded": lambda: occluded_cases(preset),
              "nearest-surface": lambda: nearest_surface_cases(preset),
              "physical": lambda: physical_cases(physical_preset),
              "unknown-poses": lambda: unknown_pose_cases(physical_preset)}
    cases = [case for name in names for case in choose[name]()]
    return cases if per_setting is None else subset(cases, per_setting)


def quick_grid() -> list[EvaluationCase]:
    """The CI grid: ``cmu_corner`` at 3 steps with the small test preset."""
    return [EvaluationCase("quick", "cmu_corner", k, preset="test") for k in (3, 6, 10)]


def subset(cases: list[EvaluationCase], per_setting: int) -> list[EvaluationCase]:
    """At most ``per_setting`` cases of each setting, spread evenly over its steps, in grid order."""
    by_setting: dict[str, list[EvaluationCase]] = {}
    for case in cases:
        by_setting.setdefault(case.setting, []).append(case)
    kept = set()
    for group in by_setting.values():
        kept.update(group[index - 1] for index in spread_steps(per_setting, len(group)))
    return [case for case in cases if case in kept]
