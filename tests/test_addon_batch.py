"""The headless main job, run as written with Debian's blender binary: addon/batch.py on cmu_corner photos."""

import json
import shutil
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
BATCH = REPO_ROOT / "addon" / "batch.py"

pytestmark = [pytest.mark.blender, pytest.mark.slow]


@pytest.fixture(scope="module")
def expected_step(cmu_corner_photos) -> int:
    return json.loads((Path(cmu_corner_photos) / "truth.json").read_text())["built_through"] + 1


@pytest.fixture(scope="module")
def batch_run(blender, sample_dir, cmu_corner_photos, expected_step, tmp_path_factory):
    out = tmp_path_factory.mktemp("batch")
    completed = blender(BATCH, str(sample_dir / "cmu_corner.ifc"), "--photos", str(cmu_corner_photos),
                        "--expect-step", str(expected_step), "-o", str(out))
    return completed, out


def test_batch_detects_the_built_step_and_exits_0(batch_run, expected_step):
    completed, _ = batch_run
    assert completed.returncode == 0, completed.stdout[-3000:] + completed.stderr[-3000:]
    assert f"current_step: {expected_step}" in completed.stdout
    assert "deliver: 1 x CMU" in completed.stdout


def test_batch_writes_blend_render_report_and_ifc(batch_run, expected_step):
    import numpy as np
    from PIL import Image

    from workface.ifc_tools import model_io
    from workface.ifc_tools.progress_pset import read_progress

    _, out = batch_run
    report = json.loads((out / "report.json").read_text())
    assert report["current_step"] == expected_step
    assert (out / "model.blend").stat().st_size > 0
    pixels = np.asarray(Image.open(out / "coloured.png").convert("RGB"), dtype=np.int64).reshape(-1, 3)
    red, green, blue = pixels.T
    assert np.count_nonzero((green > red + 20) & (green > blue + 40)) > 2000, "built elements are rendered green"
    assert np.count_nonzero((red > green + 60) & (red > blue + 60)) > 2000, "elements still to build are rendered red"
    model = model_io.open_ifc(out / "model.ifc")
    assert all(read_progress(model.by_guid(row["id"])) is not None for row in report["elements"])


def test_batch_exits_1_when_the_step_differs(blender, sample_dir, cmu_corner_photos, expected_step, tmp_path):
    # Two of the four photos (one stereo pair instead of six) keep this second full run short;
    # photos named in cameras.json but absent from the folder are skipped.
    photos = tmp_path / "photos"
    photos.mkdir()
    for name in ("cam_00.png", "cam_01.png", "cameras.json"):
        shutil.copy(cmu_corner_photos / name, photos / name)
    completed = blender(BATCH, str(sample_dir / "cmu_corner.ifc"), "--photos", str(photos),
                        "--expect-step", "11", "-o", str(tmp_path / "out"))
    assert completed.returncode == 1, completed.stdout[-3000:] + completed.stderr[-3000:]
    assert "expected current step 11, detected" in completed.stderr


def test_batch_exits_2_on_a_missing_model_without_traceback(blender, cmu_corner_photos, tmp_path):
    completed = blender(BATCH, str(tmp_path / "missing.ifc"), "--photos", str(cmu_corner_photos), "-o", str(tmp_path))
    assert completed.returncode == 2
    assert "workface: error:" in completed.stderr and "Traceback" not in completed.stderr


def test_batch_module_with_the_bpy_module_exits_2_on_a_missing_photo_folder(sample_dir, tmp_path):
    import subprocess
    import sys

    completed = subprocess.run([sys.executable, "-m", "workface.addon.batch", str(sample_dir / "cmu_corner.ifc"),
                                "--photos", str(tmp_path / "no-photos"), "-o", str(tmp_path / "out")],
                               capture_output=True, text=True, timeout=120)
    assert completed.returncode == 2
    assert "no such folder of photos" in completed.stderr and "Traceback" not in completed.stderr
