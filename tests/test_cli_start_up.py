"""The ``workface`` command's start-up: what it loads before a job needs it, and what report.json says of it.

The cases run a fresh interpreter, as the user's command does: what a process has imported is the point.
Only the garbage collector's settings are checked in this process, which runs commands as the tests do.
"""

import gc
import json
import signal
import subprocess
import sys
import time

import pytest

from workface.cli import main
from workface.core.cameras.rigs import rig_preset
from workface.core.io.camera_files import write_cameras_json
from workface.core.io.cloud_files import read_cloud
from workface.ifc_tools.elements import load_elements

#: Modules no command loads for ``--help`` or ``info``: the engine's, the add-on's and the batch runner's.
NOT_FOR_INFO = ("bpy", "dask", "distributed", "matplotlib", "open3d", "pycolmap", "scipy", "cv2", "numba")
#: Modules a detection with the default options does without: its report draws no chart with matplotlib, only
#: the options and errors that search neighbours need SciPy's KD-tree, cameras JSON needs no pycolmap, and no
#: kernel calls SciPy's linear algebra (numba takes only its compiled BLAS module).
NOT_FOR_DETECT = ("bpy", "dask", "distributed", "matplotlib", "scipy.spatial", "pycolmap", "scipy.linalg._basic")
#: Report stages and aggregates, in seconds.
STAGES = ("start_up", "load_model", "load_cloud_and_cameras", "input_checks", "voxelization", "cloud_index",
          "ownership", "visibility", "labels_and_board", "task_states", "evidence", "report")


def loaded_modules(code: str) -> set[str]:
    """The modules, packages and their submodules, that a fresh interpreter has loaded after running ``code``."""
    script = f"import sys\n{code}\nprint('\\nloaded:', *sorted(sys.modules))"
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    return set(result.stdout.rsplit("\nloaded:", 1)[1].split())


def top_level(modules: set[str]) -> set[str]:
    return {name.split(".")[0] for name in modules}


@pytest.fixture(scope="module")
def corner_detection_inputs(sample_dir, tmp_path_factory):
    """cmu_corner with the 8 test-preset cameras of the around8 rig and a cloud built through step 4."""
    folder = tmp_path_factory.mktemp("corner")
    model = sample_dir / "cmu_corner.ifc"
    cameras = write_cameras_json(rig_preset("around8", load_elements(model).bbox).cameras("test"),
                                 folder / "cameras.json")
    subprocess.run([sys.executable, "-m", "workface", "synth-cloud", str(model), "--built-through", "4", "--cameras",
                    str(cameras), "-o", str(folder / "cloud.ply")], check=True, capture_output=True)
    return model, folder / "cloud.ply", cameras


def detect_arguments(inputs, report_dir) -> list[str]:
    model, cloud, cameras = inputs
    return ["detect", str(model), "--cloud", str(cloud), "--cameras", str(cameras), "-o", str(report_dir)]


def test_help_and_info_load_neither_the_engine_nor_blender_nor_dask(sample_dir):
    for arguments in (["--help"], ["info", str(sample_dir / "cmu_corner.ifc")]):
        loaded = loaded_modules("from workface.cli import main\n"
                                "try:\n"
                                f"    main({arguments!r})\n"
                                "except SystemExit:\n"
                                "    pass")
        assert top_level(loaded).isdisjoint(NOT_FOR_INFO), (arguments, top_level(loaded) & set(NOT_FOR_INFO))


@pytest.mark.slow
def test_a_detection_with_a_cameras_json_loads_only_what_its_stages_use(corner_detection_inputs,
                                                                                     tmp_path):
    arguments = detect_arguments(corner_detection_inputs, tmp_path / "report")
    loaded = loaded_modules(f"from workface.cli import main\nassert main({arguments!r}) == 0")
    assert (tmp_path / "report" / "tasks.png").stat().st_size > 0
    assert {"open3d", "numba", "ifcopenshell", "PIL"} <= top_level(loaded)
    assert loaded.isdisjoint(NOT_FOR_DETECT), loaded & set(NOT_FOR_DETECT)


def test_a_command_run_in_process_leaves_the_garbage_collector_as_it_found_it():
    before = gc.get_threshold()
    with pytest.raises(SystemExit):
        main(["--version"])
    assert gc.get_threshold() == before


@pytest.mark.slow
def test_open3d_loads_its_plotly_viewer_only_when_it_is_used():
    loaded = loaded_modules("from workface.cli._deferred_imports import defer_open3d_plotting\n"
                            "defer_open3d_plotting()\n"
                            "import open3d\n"
                            "loaded_with_open3d = 'dash' in sys.modules or 'plotly' in sys.modules\n"
                            "cloud = open3d.geometry.PointCloud(open3d.utility.Vector3dVector([[0.0, 0.0, 0.0]]))\n"
                            "figure = open3d.visualization.get_plotly_fig([cloud])\n"
                            "assert not loaded_with_open3d and type(figure).__name__ == 'Figure'")
    assert {"open3d", "dash", "plotly"} <= loaded


@pytest.mark.slow
def test_scipys_linear_algebra_loads_when_it_is_used_not_when_numba_looks_for_a_blas():
    loaded = loaded_modules("import numpy as np\n"
                            "from numba import njit\n"
                            "from workface.cli._deferred_imports import defer_scipy_linalg\n"
                            "defer_scipy_linalg()\n"
                            "product = njit(lambda a, b: np.dot(a, b))(np.eye(2), np.array([1.0, 2.0]))\n"
                            "loaded_with_numba = 'scipy.linalg._basic' in sys.modules\n"
                            "from scipy.linalg import solve\n"
                            "solved = solve(np.diag([2.0, 4.0]), np.array([1.0, 2.0]))\n"
                            "assert not loaded_with_numba and product.tolist() == [1.0, 2.0]\n"
                            "assert solved.tolist() == [0.5, 0.5]")
    assert {"numba", "scipy.linalg.cython_blas", "scipy.linalg._basic"} <= loaded


def sigterm_after_pycolmap_loads(disposition: str) -> subprocess.CompletedProcess:
    """A process that keeps its SIGTERM handler over pycolmap, runs ``disposition`` (Python lines setting one,
    or none), loads pycolmap, sends itself SIGTERM and prints 'survived'."""
    code = ("import os, signal\n"
            "from workface.cli._deferred_imports import keep_sigterm_handler_over_colmap\n"
            "keep_sigterm_handler_over_colmap()\n"
            f"{disposition}"
            "import pycolmap\n"
            "os.kill(os.getpid(), signal.SIGTERM)\n"
            "print('survived')\n")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)


def test_sigterm_reaches_the_command_after_pycolmap_loads():
    result = sigterm_after_pycolmap_loads("def handler(signum, frame):\n"
                                          "    print('handled')\n"
                                          "    raise SystemExit(0)\n"
                                          "signal.signal(signal.SIGTERM, handler)\n")
    assert (result.returncode, result.stdout.strip()) == (0, "handled"), result.stderr[-2000:]


def test_an_ignored_sigterm_stays_ignored_after_pycolmap_loads():
    result = sigterm_after_pycolmap_loads("signal.signal(signal.SIGTERM, signal.SIG_IGN)\n")
    assert (result.returncode, result.stdout.strip()) == (0, "survived"), result.stderr[-2000:]


def test_a_default_sigterm_ends_the_process_without_a_stack_trace_after_pycolmap_loads():
    result = sigterm_after_pycolmap_loads("")
    assert result.returncode == -signal.SIGTERM and result.stdout == "", result.stdout
    assert "stack trace" not in result.stderr, result.stderr[-2000:]


@pytest.mark.slow
def test_report_timings_cover_the_whole_run_and_state_the_voxel_count(corner_detection_inputs, tmp_path):
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "workface", *detect_arguments(corner_detection_inputs, tmp_path / "report")],
                   check=True, capture_output=True)
    wall = time.perf_counter() - started
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    timings = report["timings"]
    assert set(STAGES) <= set(timings) and all(timings[stage] >= 0 for stage in STAGES)
    # The stages account for the run, from the process's start to the report; the process ends soon after.
    assert 0.9 * timings["run"] <= sum(timings[stage] for stage in STAGES)
    assert timings["run"] <= wall
    # The grid holds every step's voxels; voxels.ply those of the current step.
    assert report["n_voxels"] >= len(read_cloud(tmp_path / "report" / "voxels.ply")) > 0
