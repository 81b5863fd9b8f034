"""With no visibility limit given, the cameras' distances choose it: the paper's 4 m at the work face, more
from a drone."""

import json

import numpy as np
import pytest
from detection_scenes import wall_courses
from test_cli_detect import ring_of_cameras

from workface.cli import main
from workface.core.cameras.rigs import around
from workface.core.detection.pipeline import DetectionParameters, detect_progress
from workface.core.detection.visibility_limit import camera_visibility_limit, with_visibility_limit
from workface.core.io.camera_files import write_cameras_json
from workface.core.synthetic.cloud import synthesize_cloud
from workface.ifc_tools.elements import load_elements


def test_cameras_at_the_work_face_keep_the_papers_limit():
    elements = wall_courses((0.0, 0.0, 0.0), 1.0, 3)
    cameras = around(np.array([0.5, 0.05, 0.1]), 2.0, 1.0, count=8).cameras("test")
    limit = camera_visibility_limit(cameras, elements, 4.0)
    assert (limit.metres, limit.source) == (4.0, "paper") and limit.explanation() is None


def test_cameras_25_m_up_get_a_limit_that_reaches_the_far_side():
    elements = wall_courses((0.0, 0.0, 0.0), 1.0, 3)
    cameras = around(np.array([0.5, 0.05, 0.1]), 3.0, 25.0, count=8).cameras("test")
    limit = camera_visibility_limit(cameras, elements, 4.0)
    assert limit.source == "cameras" and 24.0 < limit.camera_distance < 25.5
    assert limit.metres == np.ceil(1.5 * limit.camera_distance)
    assert "--max-distance" in limit.explanation()


def test_parameters_that_take_the_limit_as_given_are_left_as_they_are():
    elements = wall_courses((0.0, 0.0, 0.0), 1.0, 3)
    cameras = around(np.array([0.5, 0.05, 0.1]), 3.0, 25.0, count=8).cameras("test")
    given = DetectionParameters(max_distance=6.0)
    parameters, limit = with_visibility_limit(given, cameras, elements)
    assert parameters is given and (limit.metres, limit.source) == (6.0, "parameters")


def test_a_limit_chosen_from_the_cameras_is_kept_when_chosen_again():
    elements = wall_courses((0.0, 0.0, 0.0), 1.0, 3)
    cameras = around(np.array([0.5, 0.05, 0.1]), 3.0, 25.0, count=8).cameras("test")
    chosen, limit = with_visibility_limit(DetectionParameters(max_distance_from_cameras=True), cameras, elements)
    assert limit.source == "cameras" and chosen.max_distance == limit.metres > 25.0
    again, _ = with_visibility_limit(chosen, cameras, elements)
    assert again.max_distance == chosen.max_distance


def test_the_engine_chooses_the_limit_for_cameras_25_m_up_when_asked_to():
    elements = wall_courses((0.0, 0.0, 0.0), 1.0, 3)
    cameras = around(np.array([0.5, 0.05, 0.1]), 3.0, 25.0, count=4).cameras("test")
    cloud = synthesize_cloud(elements, cameras, built_through=2).points
    fixed = detect_progress(elements, cameras, cloud, DetectionParameters(voxel_size=0.05, density=2000.0))
    chosen = detect_progress(elements, cameras, cloud, DetectionParameters(voxel_size=0.05, density=2000.0,
                                                                           max_distance_from_cameras=True))
    assert fixed.current_step == 1
    assert chosen.current_step == 3


@pytest.mark.parametrize("command", ["detect", "run", "batch"])
def test_commands_choose_the_limit_from_the_cameras_unless_a_distance_is_given(command, tmp_path):
    from workface.cli import build_parser
    from workface.cli.detect import parameters_from_args

    arguments = {"detect": ["detect", "m.ifc", "--cloud", "c.ply", "--cameras", "c.json", "-o", "r"],
                 "run": ["run", "m.ifc", "--photos", "p", "-o", "r"],
                 "batch": ["batch", "captures.csv", "-o", "r"]}[command]
    parser = build_parser()
    assert parameters_from_args(parser.parse_args(arguments)).max_distance_from_cameras
    given = parameters_from_args(parser.parse_args(arguments + ["--max-distance", "4"]))
    assert not given.max_distance_from_cameras and given.max_distance == 4.0


@pytest.mark.slow
def test_detect_from_far_cameras_chooses_the_limit_and_says_so(sample_dir, tmp_path, capsys):
    model = sample_dir / "cmu_corner.ifc"
    bbox = load_elements(model).bbox
    near = write_cameras_json(ring_of_cameras(bbox.mean(axis=0), 2.0, 1.0), tmp_path / "near.json")
    far = write_cameras_json(ring_of_cameras(bbox.mean(axis=0), 6.0, 8.0), tmp_path / "far.json")
    cloud = tmp_path / "asbuilt.ply"
    assert main(["synth-cloud", str(model), "--built-through", "4", "--cameras", str(near), "-o", str(cloud)]) == 0
    assert main(["detect", str(model), "--cloud", str(cloud), "--cameras", str(far), "-o", str(tmp_path / "r")]) == 0
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    assert report["visibility_limit"]["source"] == "cameras" and report["parameters"]["max_distance"] > 8.0
    assert report["current_step"] == 5
    assert any("chosen from the cameras' distances" in warning for warning in report["warnings"])
    capsys.readouterr()
    assert main(["detect", str(model), "--cloud", str(cloud), "--cameras", str(far), "-o", str(tmp_path / "given"),
                 "--max-distance", "4"]) == 2
    assert "within 4 m of a camera" in capsys.readouterr().err
