"""``workface batch``: many captures on Dask distributed, each its own task graph, failures kept apart.

Captures are synthetic clouds of cmu_corner built through a step, with the cameras that saw them:
detection must deliver step S + 1 for each, a broken capture must fail alone, a rerun must reuse
what is unchanged, a killed worker must cost a retry and not the capture, and a bad manifest must be
one ``workface: error:`` line with exit code 2. The clusters are real: a LocalCluster of 2 worker
processes started by ``workface batch``, and a ``dask scheduler`` with ``dask worker`` processes.
"""

import csv
import datetime
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from batch_clusters import scheduler_and_workers
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_interrupts import with_ctrl_c

from workface.batch.input_hashes import capture_hash
from workface.batch.manifest import COLUMNS, read_manifest
from workface.batch.stages import RECORD_NAME, BatchSettings
from workface.batch.summary import SUMMARY_COLUMNS
from workface.cli import main
from workface.core.cameras.rigs import around
from workface.core.detection.pipeline import DetectionParameters
from workface.core.io.camera_files import write_cameras_json, write_colmap_model
from workface.errors import WorkfaceError
from workface.ifc_tools.elements import load_elements

REPO = Path(__file__).resolve().parents[1]
#: The built step of each good capture of the first batch.
BUILT = {"early": 2, "middle": 4, "late": 7}
#: Detection at every other pixel keeps the tests short; the step found is the same.
FAST = ("--pixel-stride", "2")


def write_manifest(folder: Path, rows: list[dict], name: str = "manifest.csv") -> Path:
    path = folder / name
    with open(path, "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows({name: row.get(name, "") for name in COLUMNS} for row in rows)
    return path


def synth_cloud(model: Path, cameras: Path, built_through: int, output: Path) -> Path:
    assert main(["synth-cloud", str(model), "--built-through", str(built_through), "--cameras", str(cameras),
                 "-o", str(output)]) == 0
    return output


def run_batch_cli(manifest: Path, out: Path, *options: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "workface", "batch", str(manifest), "-o", str(out), *FAST, *options],
                          cwd=REPO, capture_output=True, text=True, timeout=600)


def summary_rows(out: Path) -> dict[str, dict]:
    return {row["capture"]: row for row in json.loads((out / "summary.json").read_text())["captures"]}


def cloud_row(capture: str, cloud: str, cameras: str = "cameras.json", date: str = "") -> dict:
    return {"capture": capture, "model": "cmu_corner.ifc", "cloud": cloud, "cameras": cameras, "date": date}


@pytest.fixture(scope="module")
def site(sample_dir, tmp_path_factory):
    """A folder with the model, a ring of 8 cameras, rings of 40 and 320 (slower detections) and clouds built
    through 2, 4, 6 and 7 steps; the manifests use paths relative to it."""
    folder = tmp_path_factory.mktemp("site")
    model = Path(shutil.copy(sample_dir / "cmu_corner.ifc", folder / "cmu_corner.ifc"))
    centre = load_elements(model).bbox.mean(axis=0)
    write_cameras_json(around(centre, 2.0, centre[2] + 1.0, count=8).cameras("test"), folder / "cameras.json")
    write_cameras_json(around(centre, 2.0, centre[2] + 1.0, count=40).cameras("test"), folder / "ring40.json")
    write_cameras_json(around(centre, 2.0, centre[2] + 1.0, count=320).cameras("test"), folder / "ring320.json")
    for step in (2, 4, 6, 7):
        synth_cloud(model, folder / "cameras.json", step, folder / f"built_{step}.ply")
    return folder


@pytest.fixture(scope="module")
def first_batch(site):
    """Three good captures and one whose cloud is missing, on a LocalCluster of 2 worker processes."""
    rows = [cloud_row(name, f"built_{step}.ply", date="2026-12-20" if name == "early" else "")
            for name, step in BUILT.items()]
    rows.insert(2, cloud_row("broken", "missing.ply"))
    manifest = write_manifest(site, rows)
    result = run_batch_cli(manifest, site / "out", "--workers", "2")
    return result, site / "out"


@pytest.fixture(scope="module")
def dask_cluster():
    with scheduler_and_workers(2) as address:
        yield address


@pytest.mark.slow
def test_good_captures_are_ok_and_the_broken_one_fails_alone(first_batch):
    result, out = first_batch
    assert result.returncode == 1, result.stderr
    rows = summary_rows(out)
    assert list(rows) == ["early", "middle", "broken", "late"]
    for name, step in BUILT.items():
        assert rows[name]["status"] == "ok", rows[name]["error"]
        assert rows[name]["current_step"] == step + 1
        assert rows[name]["deliver"] == "1 x CMU"
        assert rows[name]["worker"].startswith("tcp://127.0.0.1:")
        assert not rows[name]["reused"]
    assert rows["broken"]["status"] == "failed"
    assert "missing.ply" in rows["broken"]["error"]
    assert "broken:" in result.stdout and "3 of 4 captures ok" in result.stdout


@pytest.mark.slow
def test_each_capture_folder_holds_the_report_of_its_own_cloud(first_batch):
    _, out = first_batch
    for name, step in BUILT.items():
        report = json.loads((out / name / "report.json").read_text())
        assert report["current_step"] == step + 1
        assert report["inputs"]["n_points"] > 0
        assert json.loads((out / name / "alignment.json").read_text())["method"] == "identity"
    assert (out / "early" / "model.ifc").is_file(), "the capture date writes progress into a model copy"
    assert not (out / "middle" / "model.ifc").exists()
    assert not (out / "broken").exists()


@pytest.mark.slow
def test_summary_csv_json_and_page_list_every_capture(first_batch):
    _, out = first_batch
    with open(out / "summary.csv", newline="") as file:
        reader = csv.DictReader(file)
        assert tuple(reader.fieldnames) == SUMMARY_COLUMNS
        table = {row["capture"]: row for row in reader}
    json_rows = summary_rows(out)
    assert {name: row["status"] for name, row in table.items()} == {
        name: row["status"] for name, row in json_rows.items()}
    assert table["late"]["current_step"] == "8" and table["late"]["tasks_complete"] == "7"
    assert set(json_rows["late"]["stage_seconds"]) == {"align", "detect"}
    page = (out / "summary.html").read_text()
    for name in BUILT:
        assert f'<img src="{name}/board.png"' in page
        assert (out / name / "board.png").is_file()
    assert "missing.ply" in page and "3 of 4 captures ok" in page


@pytest.mark.slow
def test_a_rerun_reuses_unchanged_captures_and_runs_the_changed_one(first_batch, dask_cluster, tmp_path):
    _, out = first_batch
    site = tmp_path / "site"
    shutil.copytree(out.parent, site, symlinks=True)
    shutil.copy(site / "built_6.ply", site / "built_4.ply")
    result = run_batch_cli(site / "manifest.csv", site / "out", "--scheduler", dask_cluster)
    assert result.returncode == 1, result.stderr
    rows = summary_rows(site / "out")
    assert {name: row["reused"] for name, row in rows.items()} == {
        "early": True, "middle": False, "broken": False, "late": True}
    assert rows["middle"]["current_step"] == 7, "the changed cloud is detected again"
    assert rows["late"]["current_step"] == 8 and rows["broken"]["status"] == "failed"
    assert "(2 reused)" in result.stdout


@pytest.mark.slow
def test_a_killed_worker_is_restarted_and_its_capture_retried(site, dask_cluster, tmp_path):
    from distributed import Client

    manifest = write_manifest(site, [cloud_row("slow", "built_6.ply", "ring40.json"),
                                     cloud_row("quick", "built_2.ply")], "killed.csv")
    process = subprocess.Popen([sys.executable, "-m", "workface", "batch", str(manifest), "-o", str(tmp_path / "out"),
                                "--scheduler", dask_cluster, "--retries", "1"], cwd=REPO, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)

    def executing(dask_worker):
        return [str(state.key) for state in dask_worker.state.executing]

    with Client(dask_cluster) as client:
        victim = _wait_for(lambda: next((address for address, keys in client.run(executing).items()
                                         if any(key.startswith("detect-slow-") for key in keys)), None))
        pid = client.run(os.getpid, workers=[victim])[victim]
        os.kill(pid, signal.SIGKILL)
        stdout, stderr = process.communicate(timeout=300)
        assert process.returncode == 0, stdout + stderr
        client.wait_for_workers(2, timeout=60)
        assert victim not in client.scheduler_info()["workers"], "the nanny started a new worker process"
    rows = summary_rows(tmp_path / "out")
    assert rows["slow"]["status"] == "ok" and rows["slow"]["current_step"] == 7
    assert rows["slow"]["worker"] != victim, "the killed detection ran again elsewhere"
    assert rows["quick"]["status"] == "ok" and rows["quick"]["current_step"] == 3


def _wait_for(probe, timeout: float = 120.0, interval: float = 0.05):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = probe()
        if found is not None:
            return found
        time.sleep(interval)
    raise AssertionError("timed out")


@pytest.mark.slow
def test_ctrl_c_cancels_the_batch_keeps_finished_captures_and_exits_130(site, dask_cluster, tmp_path):
    from distributed import Client

    # The slow capture ends some 7 s after the quick one, so Ctrl-C reaches the batch while it runs: with the ring
    # of 40 it ended 0.7 s after, and Ctrl-C could land as the batch was ending (killed by the signal, code -2).
    manifest = write_manifest(site, [cloud_row("quick", "built_2.ply"),
                                     cloud_row("slow", "built_6.ply", "ring320.json")], "interrupted.csv")
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "workface", "batch", str(manifest), "-o", str(out),
                                "--scheduler", dask_cluster, *FAST], cwd=REPO, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, preexec_fn=with_ctrl_c)
    _wait_for(lambda: True if (out / "quick" / RECORD_NAME).is_file() else None)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "workface: interrupted" in stderr
    assert json.loads((out / "quick" / RECORD_NAME).read_text())["row"]["status"] == "ok"
    with Client(dask_cluster) as client:
        _wait_for(lambda: True if not any(client.processing().values()) else None, timeout=60)


def test_a_manifest_with_repeated_capture_ids_is_one_error_line(tmp_path, capsys):
    manifest = write_manifest(tmp_path, [cloud_row("a", "x.ply"), cloud_row("A", "y.ply")])
    assert main(["batch", str(manifest), "-o", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert error.startswith("workface: error:") and error.count("\n") == 1 and "more than once: A" in error
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("text, message", [
    ("capture,model,photos,cloud\nsite,m.ifc,,c.ply\n", "lacks the columns cameras, date"),
    ("", "is empty"),
    ("capture,model,photos,cloud,cameras,date\n", "lists no capture"),
    ("capture,model,photos,cloud,cameras,date\nsite,m.ifc,p,c.ply,cams.json,\n", "not both"),
    ("capture,model,photos,cloud,cameras,date\nsite,m.ifc,,c.ply,,\n", "no cameras"),
    ("capture,model,photos,cloud,cameras,date\n../up,m.ifc,p,,,\n", "cannot name a folder"),
    ("capture,model,photos,cloud,cameras,date\nsite,m.ifc,p,,,20.12.2026\n", "not YYYY-MM-DD"),
])
def test_a_bad_manifest_is_refused_with_its_reason(tmp_path, text, message):
    path = tmp_path / "manifest.csv"
    path.write_text(text)
    with pytest.raises(WorkfaceError, match=message):
        read_manifest(path)


def test_an_unreadable_manifest_is_a_workface_error(tmp_path):
    with pytest.raises(WorkfaceError, match="cannot read the manifest"):
        read_manifest(tmp_path / "absent.csv")
    (tmp_path / "binary.csv").write_bytes(b"\xff\xfe\x00capture")
    with pytest.raises(WorkfaceError, match="cannot read the manifest"):
        read_manifest(tmp_path / "binary.csv")


def test_manifest_paths_are_relative_to_its_folder(tmp_path):
    path = write_manifest(tmp_path, [{"capture": "s1", "model": "plans/m.ifc", "photos": "/abs/photos",
                                      "date": "2026-12-20"}])
    (capture,) = read_manifest(path)
    assert capture.model == tmp_path / "plans" / "m.ifc" and capture.photos == Path("/abs/photos")
    assert capture.cloud is None and capture.date == datetime.date(2026, 12, 20)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(content=st.one_of(st.binary(max_size=300),
                         st.lists(st.lists(st.sampled_from(["capture", "model", "photos", "cloud", "cameras", "date",
                                                            "", "a", "b.ply", "2026-01-02", "x\ny", '"', ".."]),
                                           max_size=8), max_size=5)
                         .map(lambda rows: "\n".join(",".join(row) for row in rows).encode())))
def test_reading_any_file_as_a_manifest_loads_or_raises_a_workface_error(tmp_path, content):
    path = tmp_path / "manifest.csv"
    path.write_bytes(content)
    try:
        captures = read_manifest(path)
    except WorkfaceError:
        return
    assert captures and all(capture.capture and (capture.photos is None) != (capture.cloud is None)
                            for capture in captures)


def test_the_inputs_hash_follows_contents_and_parameters_not_file_names(sample_dir, tmp_path):
    (tmp_path / "cloud.ply").write_bytes(b"ply\n" + bytes(range(256)) * 64)
    shutil.copy(tmp_path / "cloud.ply", tmp_path / "moved.ply")
    (tmp_path / "cameras.json").write_text("{}")
    manifest = write_manifest(tmp_path, [cloud_row("a", "cloud.ply"), cloud_row("b", "moved.ply"),
                                         cloud_row("c", "gone.ply")])
    shutil.copy(sample_dir / "cmu_corner.ifc", tmp_path / "cmu_corner.ifc")
    a, b, c = read_manifest(manifest)
    paper = BatchSettings().to_dict()
    finer = BatchSettings(DetectionParameters(voxel_size=0.02)).to_dict()
    assert capture_hash(a, paper) == capture_hash(b, paper)
    assert capture_hash(a, paper) != capture_hash(a, finer)
    assert capture_hash(c, paper) is None
    before = capture_hash(a, paper)
    with open(tmp_path / "cloud.ply", "r+b") as file:
        file.seek(100)
        file.write(b"\x00")
    assert capture_hash(a, paper) != before, "one byte of the cloud changes the hash"


def test_a_sparse_model_travels_between_processes_whole(tmp_path):
    import numpy as np
    import pycolmap

    cameras = around(np.zeros(3), 2.0, 1.0, count=8).cameras("test")
    write_colmap_model(cameras, tmp_path / "model")
    model = pycolmap.Reconstruction(str(tmp_path / "model"))
    import workface.batch.portable_models  # noqa: F401

    copy = pickle.loads(pickle.dumps(model))
    assert copy.num_cameras() == model.num_cameras() and copy.num_images() == model.num_images() == 8
    for image_id, image in model.images.items():
        assert copy.images[image_id].name == image.name
        assert np.allclose(copy.images[image_id].projection_center(), image.projection_center())
