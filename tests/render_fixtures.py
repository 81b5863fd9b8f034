"""Session-scoped simulator renders shared by the photo-based tests.

``cmu_corner_photos`` is the paper's CMU corner built through step 3, seen by the ``group4``
rig (4 cameras, 17.5 degrees apart, facing the workface: step 4's unit) with the ``test``
preset (640 x 480, 8 samples), noon light, with the depth pass. The folder holds the PNGs,
``cameras.json`` and the ground truth (``truth.json``, ``truth/``) that only evaluation may read.
``cmu_corner_stereo_photos`` is the same scene taken as the paper's physical sets were: the
``tripod12`` rig (a stereo camera, 6 column heights), with the stereo camera's
``rig_config.json``; ``cmu_corner_lone_block_stereo_photos`` takes it built through step 1 only.
``cmu_corner_around8_photos`` is cmu_corner built through step 6 seen by the ``around8`` rig: 8
photos 45 degrees apart around it, as a planner walking round the site might take them.

Renders are cached in pytest's cache folder (``.pytest_cache``), so re-runs take seconds;
``pytest --cache-clear`` renders afresh.
"""

from pathlib import Path

import numpy as np
import pytest

SAMPLE_MODELS = Path(__file__).resolve().parents[1] / "sample_models"
CMU_CORNER_BUILT_THROUGH = 3

#: The fixtures here that render (the cache's users render on a cold cache). conftest.py marks ``slow``
#: every test that requests one, directly or through another fixture, so the fast tier never renders.
SLOW_FIXTURES = frozenset({"render_cache_dir", "cmu_corner_photos", "cmu_corner_stereo_photos",
                           "cmu_corner_lone_block_stereo_photos", "cmu_corner_around8_photos",
                           "cmu_corner_around8_evening_photos"})


def photos_without_cameras(photos: Path, folder: Path) -> list:
    """Copy the rendered images of ``photos`` into ``folder`` without their cameras file; return the true cameras."""
    import shutil

    from workface.core.io.camera_files import read_cameras

    truth = read_cameras(photos / "cameras.json")
    for camera in truth:
        shutil.copy(photos / camera.image_name, folder / camera.image_name)
    return truth


def render_rig_photos(model: Path, built_through: int, out_dir: Path, cache_dir: Path, rig_name: str = "group4",
                      **options) -> Path:
    """Render ``model`` built through ``built_through`` with a rig preset facing the workface.

    A stereo rig's photos get its ``rig_config.json``.
    """
    from workface.addon.simulator.site import render_site
    from workface.core.cameras.rigs import rig_preset, workface_bbox
    from workface.core.cameras.sensor_rig import RIG_CONFIG_NAME, write_rig_config
    from workface.ifc_tools.elements import load_elements

    elements = load_elements(model)
    shaped = [e for e in elements if e.has_geometry]
    boxes = np.array([e.bbox for e in shaped]).reshape(-1, 2, 3)
    steps = np.array([-1 if e.step is None else e.step for e in shaped])
    rig = rig_preset(rig_name, elements.bbox, workface_bbox(boxes, steps, built_through))
    preset = options.pop("preset", "test")
    photos = render_site(model, built_through, rig.cameras(preset), out_dir, cache_dir=cache_dir, elements=elements,
                         **options)
    if rig.stereo_baseline is not None:
        write_rig_config(rig.sensor_rig_config(preset), photos / RIG_CONFIG_NAME)
    return photos


@pytest.fixture(scope="session")
def render_cache_dir(request) -> Path:
    """The render cache shared by the test session (and kept between sessions)."""
    return Path(request.config.cache.mkdir("workface-renders"))


@pytest.fixture(scope="session")
def cmu_corner_ifc() -> Path:
    path = SAMPLE_MODELS / "cmu_corner.ifc"
    if not path.is_file():
        pytest.fail(f"sample model missing: {path} (python -m workface.sample_models writes it)")
    return path


@pytest.fixture(scope="session")
def cmu_corner_photos(cmu_corner_ifc, render_cache_dir, tmp_path_factory) -> Path:
    """Folder of 4 PNG photos + cameras.json of cmu_corner built through step 3 (see the module docstring)."""
    return render_rig_photos(cmu_corner_ifc, CMU_CORNER_BUILT_THROUGH, tmp_path_factory.mktemp("cmu_corner_photos"),
                             render_cache_dir, depth=True)


@pytest.fixture(scope="session")
def cmu_corner_stereo_photos(cmu_corner_ifc, render_cache_dir, tmp_path_factory) -> Path:
    """Folder of 12 stereo photos + rig_config.json (+ cameras.json) of cmu_corner built through step 3."""
    return render_rig_photos(cmu_corner_ifc, CMU_CORNER_BUILT_THROUGH,
                             tmp_path_factory.mktemp("cmu_corner_stereo_photos"), render_cache_dir, rig_name="tripod12")


@pytest.fixture(scope="session")
def cmu_corner_lone_block_stereo_photos(cmu_corner_ifc, render_cache_dir, tmp_path_factory) -> Path:
    """The tripod set of cmu_corner built through step 1: one block on the site, beside the site's pallets."""
    return render_rig_photos(cmu_corner_ifc, 1, tmp_path_factory.mktemp("cmu_corner_lone_block_stereo_photos"),
                             render_cache_dir, rig_name="tripod12")


@pytest.fixture(scope="session")
def cmu_corner_around8_photos(cmu_corner_ifc, render_cache_dir, tmp_path_factory) -> Path:
    """Folder of 8 PNG photos 45 degrees apart + cameras.json of cmu_corner built through step 6."""
    return render_rig_photos(cmu_corner_ifc, 6, tmp_path_factory.mktemp("cmu_corner_around8_photos"),
                             render_cache_dir, rig_name="around8")


@pytest.fixture(scope="session")
def cmu_corner_around8_evening_photos(cmu_corner_ifc, render_cache_dir, tmp_path_factory) -> Path:
    """The around8 photos of cmu_corner built through step 6 in the evening light, + cameras.json."""
    return render_rig_photos(cmu_corner_ifc, 6, tmp_path_factory.mktemp("cmu_corner_around8_evening_photos"),
                             render_cache_dir, rig_name="around8", lighting="evening")
