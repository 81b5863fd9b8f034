"""The evaluation: Table 2 rows, scoring against the rendered step, and the quick grid end to end."""

import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from terminated_runs import assert_ended_as_terminated, terminated_once_rendering

from workface.cli import main
from workface.core.detection.pipeline import detect_progress
from workface.core.io.camera_files import read_cameras, reconstruction_from_cameras
from workface.core.io.cloud_files import read_cloud
from workface.core.reconstruction.sfm import sparse_model
from workface.core.synthetic.cloud import synthesize_cloud
from workface.core.transforms import Similarity
from workface.evaluation import grid
from workface.evaluation.capture import case_cameras, work_face
from workface.evaluation.runner import (
    case_pool,
    finished_and_next,
    kept_reconstruction_path,
    result_path,
    run_case,
    with_included,
)
from workface.evaluation.scoring import material_class, score_case, score_failed
from workface.evaluation.table import ROW_KEYS, aggregate, histogram_name, margins, margins_by_method, markdown
from workface.ifc_tools.elements import load_elements
from workface.jobs.detect import planned_elements
from workface.jobs.reconstruct import ReconstructionResult, apply_similarity, write_reconstruction


@pytest.fixture(scope="module")
def foundation(sample_dir):
    return planned_elements(load_elements(sample_dir / "foundation.ifc"))


def test_the_grid_has_the_papers_reconstruction_counts():
    assert len(grid.simulation_cases()) == 57
    counts = {setting: sum(c.setting == setting for c in grid.physical_cases())
              for setting in ("physical morning", "physical noon", "physical evening")}
    assert counts == {"physical morning": 8, "physical noon": 18, "physical evening": 8}
    assert any(c.built_through == 23 for c in grid.occluded_cases())
    keys = [case.key for case in grid.full_grid()]
    assert len(keys) == len(set(keys))


def test_the_unknown_pose_grid_photographs_every_step_count_with_every_rig_preset_under_every_lighting():
    from workface.core.cameras.rigs import RIG_PRESETS

    cases = grid.unknown_pose_cases()
    assert {(case.rig, case.lighting) for case in cases} == {
        (rig, lighting) for rig in RIG_PRESETS for lighting in ("morning", "noon", "evening")}
    steps = {(case.rig, case.lighting): [] for case in cases}
    for case in cases:
        steps[case.rig, case.lighting].append(case.built_through)
    assert all(len(set(built)) >= 5 and built[-1] == grid.CMU_CORNER_STEPS for built in steps.values())
    assert not any(case.known_poses for case in cases)
    assert set(cases) <= set(grid.full_grid(physical_preset="test"))


@pytest.mark.parametrize(("rig", "count"), [("group4", 4), ("around8", 8)])
def test_a_rig_preset_case_is_photographed_by_that_preset_aimed_at_the_work_face(sample_dir, rig, count):
    from workface.core.cameras.rigs import rig_preset
    from workface.evaluation.capture import elements_bbox

    elements = planned_elements(load_elements(sample_dir / "cmu_corner.ifc"))
    case = grid.EvaluationCase("unknown poses", "cmu_corner", 6, rig=rig, preset="test", known_poses=False)
    cameras = case_cameras(case, elements)
    expected = rig_preset(rig, elements_bbox(elements), elements_bbox(work_face(elements, 6))).cameras("test")
    assert len(cameras) == count
    np.testing.assert_allclose([c.centre_world for c in cameras], [c.centre_world for c in expected])


@pytest.mark.parametrize("per_setting", [1, 2, 5])
def test_a_subset_keeps_that_many_cases_of_each_setting_including_its_last(per_setting):
    cases = grid.physical_cases()
    kept = grid.subset(cases, per_setting)
    for setting in ("physical morning", "physical noon", "physical evening"):
        of_setting = [case for case in cases if case.setting == setting]
        kept_of_setting = [case for case in kept if case.setting == setting]
        assert len(kept_of_setting) == per_setting
        assert kept_of_setting[-1] == of_setting[-1]


def _finish(work_dir, cases):
    for case in cases:
        result_path(work_dir, case).parent.mkdir(parents=True, exist_ok=True)
        result_path(work_dir, case).write_text("{}")


def test_a_run_of_new_cases_adds_that_many_unfinished_ones_in_the_widest_gaps_beside_the_finished(tmp_path):
    cases = grid.physical_cases()
    finished = cases[:3] + cases[20:22]
    _finish(tmp_path, finished)
    chosen = finished_and_next(cases, tmp_path, 3)
    new = [case for case in chosen if case not in finished]
    assert new == [cases[11], cases[27], cases[33]]
    assert [case for case in chosen if case in finished] == finished
    assert chosen == [case for case in cases if case in chosen]
    assert finished_and_next(cases, tmp_path, 0) == finished


def test_new_cases_between_the_finished_ends_of_a_grid_start_in_its_middle(tmp_path):
    cases = grid.simulation_cases("test")
    _finish(tmp_path, [cases[0], cases[-1]])
    new = [case.built_through for case in finished_and_next(cases, tmp_path, 2)][1:-1]
    assert new == [15, 29]


def test_new_cases_on_an_unstarted_grid_are_spread_over_it_to_its_last(tmp_path):
    cases = grid.simulation_cases("test")
    assert [case.built_through for case in finished_and_next(cases, tmp_path, 3)] == [1, 29, 57]


def test_material_names_fall_into_the_papers_columns():
    assert material_class("Standard brick") == "brick"
    assert material_class("CMU") == "cmu"
    assert material_class("Concrete (Nominal)") == "other"


def test_the_camera_group_faces_the_work_face_of_the_next_step(foundation):
    case = grid.EvaluationCase("simulation", "foundation", 23, preset="test")
    cameras = case_cameras(case, foundation)
    face = work_face(foundation, 23)
    assert {element.step for element in face} == {23, 24}
    points = np.concatenate([element.vertices for element in face])
    for camera in cameras:
        pixels, depth = camera.project(points)
        seen = camera.in_image(pixels) & (depth > 0)
        assert seen.mean() > 0.9


def test_a_step_found_too_early_is_mistaken_and_counts_the_brick_difference(foundation):
    built_through = 23
    case = grid.EvaluationCase("simulation", "foundation", built_through, preset="test")
    cameras = case_cameras(case, foundation)
    board = detect_progress(foundation, cameras, synthesize_cloud(foundation, cameras, built_through).points)
    materials = {element.id: element.material for element in foundation}

    right = score_case(board, materials, built_through)
    assert not right.mistaken
    assert min(right.current_p) > 0.25
    assert right.not_selected == {"brick": 0, "cmu": 0}

    # Scored as if only step 19 were built: detection's step 24 (7 bricks) is then a mistake
    # against step 20 (8 bricks), one brick not selected.
    wrong = score_case(board, materials, 19)
    assert wrong.mistaken
    assert wrong.not_selected["brick"] == 1


def test_a_failed_reconstruction_is_a_mistake_that_delivers_nothing(foundation):
    materials = {element.id: element.material for element in foundation}
    score = score_failed([e.id for e in foundation], [e.step for e in foundation], materials, built_through=23)
    bricks_of_step_24 = sum(e.step == 24 and material_class(e.material) == "brick" for e in foundation)
    assert score.mistaken and score.detected_step is None
    assert bricks_of_step_24 > 0
    assert score.not_selected == {"brick": bricks_of_step_24, "cmu": 0}
    assert score.to_dict()["current_p"] == []


def test_a_cloud_the_detection_refuses_is_recorded_as_failed_and_the_grid_goes_on(foundation, sample_dir, tmp_path):
    # The detection's input check refuses some registered clouds (a ZED 2i set of cmu_corner's lone first
    # block is one): the case is then recorded as failed, and the error does not stop the grid.
    from types import SimpleNamespace

    from workface.core.io.cloud_files import PointCloud
    from workface.evaluation.runner import detection_record

    built_through = 23
    case = grid.EvaluationCase("simulation", "foundation", built_through, preset="test")
    cameras = case_cameras(case, foundation)
    cloud = synthesize_cloud(foundation, cameras, built_through).points + [40.0, 0.0, 0.0]
    materials = {element.id: element.material for element in foundation}
    record = detection_record(case, SimpleNamespace(cloud=PointCloud(cloud), cameras=cameras),
                              sample_dir / "foundation.ifc", tmp_path / "report", materials)
    assert list(record) == ["failed"] and "is the cloud aligned to the model" in record["failed"]


def _record(setting, model, current_p, mistaken, bricks=0, preset="test"):
    return {"key": f"{setting}-{model}-{preset}-{current_p}",
            "case": {"setting": setting, "model": model, "rig": "workface", "preset": preset},
            "score": {"current_p": current_p, "present_p": current_p, "absent_p": [0.0, 0.1],
                      "mistaken": mistaken, "not_selected": {"brick": bricks, "cmu": 0}},
            "seconds": {"render": 1.0, "reconstruct": 2.0, "detect": 0.5}}


def test_rows_aggregate_cases_in_the_documented_schema_beside_the_paper():
    rows = aggregate([_record("simulation", "foundation", [0.5, 1.0], False),
                      _record("simulation", "foundation", [0.3], True, bricks=1),
                      _record("quick", "cmu_corner", [0.9], False)])
    simulation, quick = rows
    assert set(ROW_KEYS) <= set(simulation)
    assert (simulation["reconstructions"], simulation["min_p"], simulation["max_p"]) == (2, 0.3, 1.0)
    assert simulation["avg_p"] == pytest.approx(0.6)
    assert (simulation["mistaken_steps"], simulation["bricks_not_selected"]) == (1, 1)
    assert simulation["seconds"] == 7.0
    assert simulation["paper"]["reconstructions"] == 57
    assert quick["paper"] is None


def test_a_setting_photographed_at_two_image_sizes_is_two_rows_side_by_side_before_the_papers():
    records = [_record("simulation", "foundation", [0.5], False), _record("quick", "cmu_corner", [0.9], False),
               _record("simulation", "foundation", [0.7], False, preset="sim-1024")]
    rows = aggregate(records)
    assert [(row["setting"], row["capture"]["width"]) for row in rows] == [
        ("simulation", 640), ("simulation", 1024), ("quick", 640)]
    table = markdown(rows, margins_by_method(records, 0.25), 1.0, [], "workface evaluate").split("## Margin")[0]
    labels = [line.split(" | ")[0].lstrip("| ") for line in table.splitlines() if line.startswith("| ")][1:]
    assert labels == ["simulation, 640 x 480", "simulation, 1024 x 768", "*paper: simulation*", "quick"]


def test_included_cases_join_the_report_once_and_this_runs_own_record_of_a_case_wins():
    own = _record("simulation", "foundation", [0.5], False)
    included = [own | {"score": own["score"] | {"current_p": [0.1]}},
                _record("simulation", "foundation", [0.7], False, preset="sim-1024")]
    merged = with_included([own], included + included[1:])
    assert [record["score"]["current_p"] for record in merged] == [[0.5], [0.7]]


def test_sets_without_poses_report_how_far_their_registered_cameras_are_from_the_rendered_ones():
    def registered(camera_error, warnings=(), **symmetry):
        return _unposed_record("physical noon", "tripod12") | {
            "registration": {"fitness": 0.9, "rmse": 0.01, "warnings": list(warnings), "camera_error_m": camera_error,
                             **symmetry}}

    rows = aggregate([registered(0.01, ["chose the pose that fits the plan clearly more closely (RMSE 4.1 mm, "
                                        "reading step 7) over one whose detections follow the plan order better"],
                                 symmetric_turns_deg=[]),
                      registered(3.0, ["chose an alternative pose: its detections follow the "
                                       "plan order (fit 2.82, against 1.06 ...)"], symmetric_turns_deg=[180.0]),
                      registered(0.02), _record("simulation", "foundation", [0.5], False)])
    physical, simulation = rows
    assert physical["registration"] == {"sets": 3, "not_registered": 0, "images": None, "registered_images": None,
                                        "in_place": 2, "median_camera_error_m": 0.02, "chosen_by_plan_order": 1,
                                        "checked_for_symmetry": 2, "symmetric": 1, "mistaken_registered": 0,
                                        "flagged": 0, "right_flagged": None}
    assert "registration" not in simulation
    text = markdown(rows, margins_by_method([], 0.25), 1.0, [], "workface evaluate")
    assert "| physical noon | 3 | 0 | – | 2 | 0.02 | 1 | 1 of 2 | 0 (0 flagged) | – |" in text


def test_sets_registered_before_the_symmetry_check_are_not_counted_as_checked():
    record = _unposed_record("physical noon", "tripod12") | {
        "registration": {"fitness": 0.9, "rmse": 0.01, "warnings": [], "camera_error_m": 0.01}}
    rows = aggregate([record])
    assert rows[0]["registration"]["checked_for_symmetry"] == 0
    text = markdown(rows, margins_by_method([], 0.25), 1.0, [], "x")
    assert "| physical noon | 1 | 0 | – | 1 | 0.01 | 0 | – | 0 (0 flagged) | – |" in text


def test_sets_without_poses_that_fail_to_register_count_as_not_registered_beside_the_images_registered():
    def registered(registered_images):
        return _unposed_record("unknown poses, around8, noon", "around8") | {
            "registration": {"images": 8, "registered_images": registered_images, "fitness": 0.9, "rmse": 0.01,
                             "warnings": [], "camera_error_m": 0.01, "symmetric_turns_deg": []}}

    failed = _unposed_record("unknown poses, around8, noon", "around8", mistaken=True) | {
        "failed": "structure from motion failed: fewer than 2 images could be registered"}
    rows = aggregate([registered(8), registered(6), failed])
    summary = rows[0]["registration"]
    counts = (summary["sets"], summary["not_registered"], summary["registered_images"], summary["images"])
    assert counts == (3, 1, 14, 16)
    assert rows[0]["mistaken_steps"] == 1
    text = markdown(rows, margins_by_method([], 0.25), 1.0, [], "workface evaluate")
    assert "| unknown poses, around8, noon | 3 | 1 | 14 of 16 | 2 | 0.01 | 0 | 0 of 2 | 0 (0 flagged) | – |" in text


def test_registered_sets_count_the_mistaken_ones_the_report_flagged_and_the_right_ones_it_flagged_too():
    def registered(mistaken, verdict=None):
        record = _unposed_record("unknown poses, group4, noon", "group4", mistaken=mistaken) | {
            "registration": {"fitness": 0.9, "rmse": 0.01, "warnings": [], "camera_error_m": 0.01}}
        return record | ({} if verdict is None else {"verdict": verdict})

    rows = aggregate([registered(True, "insufficient"), registered(True, "sufficient"),
                      registered(False, "sufficient"), registered(False, "insufficient")])
    summary = rows[0]["registration"]
    assert (summary["mistaken_registered"], summary["flagged"], summary["right_flagged"]) == (2, 1, 1)
    assert "| 2 (1 flagged) | 1 |" in markdown(rows, margins_by_method([], 0.25), 1.0, [], "x")
    older = aggregate([registered(True), registered(True, "insufficient")])
    assert older[0]["registration"]["flagged"] is None
    assert "| 2 (–) |" in markdown(older, margins_by_method([], 0.25), 1.0, [], "x")


def test_sets_with_the_rendered_poses_have_no_registration_summary():
    rows = aggregate([_record("quick", "cmu_corner", [0.9], False)])
    assert "registration" not in rows[0]


def _unposed_record(setting, rig, mistaken=False):
    record = _record(setting, "cmu_corner", [0.9], mistaken)
    return record | {"case": record["case"] | {"rig": rig, "known_poses": rig == "tripod12"}}


def test_margins_report_both_distributions_against_the_threshold():
    margin = margins([_record("quick", "cmu_corner", [0.6, 0.9], False)], threshold=0.25)
    assert margin["current_step_margin"] == pytest.approx(0.35)
    assert margin["absent_margin"] == pytest.approx(0.15)
    assert margin["absent_above_threshold"] == 0


def test_each_detection_method_has_its_own_margins_and_histogram():
    paper = _record("simulation", "foundation", [0.6], False)
    paper["score"] = paper["score"] | {"absent_p": [0.4]}
    nearest = _record("simulation, nearest-surface", "foundation", [0.7], False)
    nearest["case"] = nearest["case"] | {"nearest_surface": True}
    by_method = margins_by_method([nearest, paper], 0.25)
    assert list(by_method) == ["the paper's method", "nearest-surface"]
    assert (by_method["the paper's method"]["absent_max_p"], by_method["nearest-surface"]["absent_max_p"]) == (0.4, 0.1)
    text = markdown(aggregate([paper, nearest]), by_method, 1.0, [], "workface evaluate")
    assert ("With the paper's method (1 reconstructions):" in text
            and "With nearest-surface (1 reconstructions):" in text)
    assert histogram_name("nearest-surface") == "evaluation-p-histogram-nearest-surface.png"
    assert len(grid.nearest_surface_cases()) == 57 + 34
    assert all(case.nearest_surface and case.key.endswith("-nearest") for case in grid.nearest_surface_cases())


def test_the_report_says_on_which_side_of_the_threshold_each_margin_lies():
    leaking = _record("simulation", "foundation", [0.6], False) | {
        "score": {"current_p": [0.6], "present_p": [0.6, 0.1], "absent_p": [0.0, 0.4],
                  "mistaken": False, "not_selected": {"brick": 0, "cmu": 0}}}
    text = markdown(aggregate([leaking]), margins_by_method([leaking], 0.25), 1.0, [], "workface evaluate")
    assert "- current-step elements: min P 0.6, 0.350 above the threshold 0.25" in text
    assert "- elements not yet built: max P 0.4, 0.150 above the threshold 0.25; 1 of 2 at or above it" in text
    assert "built elements at their own step: 1 of 2 below the threshold" in text


def test_each_row_reports_the_median_case_time_from_photos_to_materials_list():
    records = [_record("simulation", "foundation", [0.5], False) | {
        "case": {"setting": "simulation", "model": "foundation", "rig": "workface", "preset": "test"},
        "seconds": {"render": 30.0, "reconstruct": reconstruct, "detect": 1.0}} for reconstruct in (10.0, 12.0, 20.0)]
    rows = aggregate(records)
    assert rows[0]["seconds_per_case"] == {"render": 30.0, "reconstruct": 12.0, "detect": 1.0,
                                           "photos_to_materials": 13.0}
    text = markdown(rows, margins_by_method(records, 0.25), 1.0, [], "workface evaluate")
    assert "| simulation | workface, 640 x 480 | 30.0 | 12.0 | 1.0 | 13.0 |" in text


class _Stopped(BaseException):
    pass


def _raise_stopped(signum, frame):
    raise _Stopped


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and has not ended (a zombie has ended)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def test_a_case_worker_waiting_between_cases_ends_on_sigterm_without_a_traceback(capfd):
    # The command's SIGTERM handler raises, and the workers inherit it: raised in a worker's wait for its
    # next case, multiprocessing would print the stopped wait's traceback.
    previous = signal.signal(signal.SIGTERM, _raise_stopped)
    try:
        pool = case_pool(1)
        pid, colmap_loaded = pool.submit(_pid_and_whether_colmap_is_loaded).result()
        assert colmap_loaded
        os.kill(pid, signal.SIGTERM)
        deadline = time.monotonic() + 30
        while _running(pid):
            assert time.monotonic() < deadline, "the worker did not end"
            time.sleep(0.05)
        pool.shutdown(wait=False, cancel_futures=True)
    finally:
        signal.signal(signal.SIGTERM, previous)
    err = capfd.readouterr().err
    assert "Traceback" not in err
    # pycolmap's logging library reports the signals its own handler catches.
    assert "Aborted at" not in err


def _pid_and_whether_colmap_is_loaded() -> tuple[int, bool]:
    return os.getpid(), "pycolmap" in sys.modules


def _quick_evaluation(work, tmp_path) -> list[str]:
    return ["evaluate", "--quick", "--workers", "2", "--work", str(work), "-o", str(tmp_path / "docs")]


@pytest.mark.slow
def test_a_terminated_evaluation_stops_its_cases_and_takes_up_no_more(tmp_path):
    temporary, work = tmp_path / "tmp", tmp_path / "work"
    returncode, stderr = terminated_once_rendering(_quick_evaluation(work, tmp_path), temporary, tmp_path / "cache")
    assert_ended_as_terminated(returncode, stderr, temporary)
    assert not (work / "results").exists()


@pytest.mark.slow
def test_a_sigterm_taken_by_a_thread_other_than_the_main_one_still_stops_the_evaluation(tmp_path):
    temporary, work = tmp_path / "tmp", tmp_path / "work"
    returncode, stderr = terminated_once_rendering(_quick_evaluation(work, tmp_path), temporary, tmp_path / "cache",
                                                   to_main_thread=False)
    assert_ended_as_terminated(returncode, stderr, temporary)


@pytest.mark.slow
def test_quick_grid_detects_every_step_and_writes_the_results_file(tmp_path):
    output = tmp_path / "docs"
    status = main(["evaluate", "--quick", "--workers", "2", "--work", str(tmp_path / "work"), "-o", str(output)])
    rows = json.loads((output / "evaluation.json").read_text())
    assert status == 0
    assert [row["mistaken_steps"] for row in rows] == [0]
    assert rows[0]["reconstructions"] == 3
    assert set(ROW_KEYS) <= set(rows[0])
    assert rows[0]["min_p"] > 0.25
    assert (output / "evaluation.md").read_text().startswith("# Workface evaluation")

    # The published case records let a later run, in a fresh work folder, skip what it need not re-do.
    records = json.loads((output / "evaluation-cases.json").read_text())
    assert sorted(record["key"] for record in records) == sorted(case.key for case in grid.quick_grid())
    again = tmp_path / "again"
    status = main(["evaluate", "--quick", "--reuse", str(output / "evaluation-cases.json"),
                   "--work", str(tmp_path / "fresh-work"), "-o", str(again)])
    assert status == 0
    assert json.loads((again / "evaluation.json").read_text()) == rows
    assert not (tmp_path / "fresh-work" / "cases").exists()

    # Another run's cases, at another camera preset, join the report as a row of their own.
    other = tmp_path / "other-cases.json"
    other.write_text(json.dumps([record | {"key": f"{record['key']}-larger",
                                           "case": record["case"] | {"preset": "sim-1024"}} for record in records]))
    status = main(["evaluate", "--quick", "--work", str(tmp_path / "fresh-work"), "--include", str(other),
                   "-o", str(tmp_path / "with-other")])
    assert status == 0
    widths = [row["capture"]["width"] for row in json.loads((tmp_path / "with-other" / "evaluation.json").read_text())]
    assert widths == [640, 1024]


def test_a_report_rewritten_from_reused_records_keeps_the_failure_cases_board(foundation, tmp_path):
    case = next(case for case in grid.occluded_cases("test") if case.built_through == 23 and not case.occlusion_aware)
    materials = {element.id: element.material for element in foundation}
    score = score_failed([e.id for e in foundation], [e.step for e in foundation], materials, case.built_through)
    records = tmp_path / "evaluation-cases.json"
    records.write_text(json.dumps([{"case": case.to_dict(), "key": case.key, "report_dir": f"cases/{case.key}/report",
                                    "seconds": {"render": 1.0, "reconstruct": 2.0}, "score": score.to_dict()}]))
    work, output = tmp_path / "work", tmp_path / "docs"
    board = work / "cases" / case.key / "report" / "board.png"
    board.parent.mkdir(parents=True)
    board.write_bytes(b"the step-23 board")

    def evaluate(work_dir):
        return main(["evaluate", "--grid", "occluded", "--preset", "test", "--reuse", str(records), "--new", "0",
                     "--work", str(work_dir), "-o", str(output)])

    assert evaluate(work) == 0
    assert "evaluation-occluded-step23-board.png" in (output / "evaluation.md").read_text()
    assert evaluate(tmp_path / "fresh-work") == 0
    assert "evaluation-occluded-step23-board.png" in (output / "evaluation.md").read_text()
    assert (output / "evaluation-occluded-step23-board.png").read_bytes() == b"the step-23 board"


def test_a_report_folder_that_is_a_file_is_refused_before_any_case_runs(tmp_path, capsys):
    (tmp_path / "docs").write_text("notes")
    status = main(["evaluate", "--quick", "--work", str(tmp_path / "work"), "-o", str(tmp_path / "docs")])
    assert status == 2
    assert "the report folder" in capsys.readouterr().err
    assert not (tmp_path / "work").exists()


def test_a_missing_included_run_is_refused_before_any_case_runs(tmp_path, capsys):
    status = main(["evaluate", "--quick", "--work", str(tmp_path / "work"), "--include", str(tmp_path / "none.json"),
                   "-o", str(tmp_path / "docs")])
    assert status == 2
    assert "cannot read the case records" in capsys.readouterr().err
    assert not (tmp_path / "work").exists()


def test_reusing_a_file_that_is_not_case_records_is_refused(tmp_path, capsys):
    records = tmp_path / "evaluation.json"
    records.write_text(json.dumps([{"setting": "quick", "min_p": 0.5}]))
    status = main(["evaluate", "--quick", "--reuse", str(records), "--work", str(tmp_path / "work"),
                   "-o", str(tmp_path / "docs")])
    assert status != 0
    assert "not an evaluation-cases.json" in capsys.readouterr().err
    assert not (tmp_path / "work").exists()


@pytest.mark.slow
def test_a_case_run_again_from_its_kept_reconstruction_detects_that_cloud(data_dir, cmu_corner_ifc, tmp_path):
    case = next(case for case in grid.unknown_pose_cases("test")
                if (case.rig, case.lighting, case.built_through) == ("around8", "morning", 8))
    # The kept set of that case: its 8 photos' cloud, put in the plan's frame by the pose its registration chose,
    # so that the replay verifies that pose instead of spending a minute and a half finding it again.
    cameras = read_cameras(data_dir / "cmu_corner_around8_morning_k08_cameras.json")
    cloud = read_cloud(data_dir / "cmu_corner_around8_morning_k08_cloud.ply")
    registration = json.loads((data_dir / "cmu_corner_around8_morning_k08_registration.json").read_text())
    kept = ReconstructionResult(cloud, cameras, sparse_model(reconstruction_from_cameras(cameras), 8), "sfm",
                                metric=False)
    write_reconstruction(apply_similarity(kept, Similarity.from_matrix(np.array(
        registration["registered_bim_from_cloud"]))), kept_reconstruction_path(tmp_path, case))
    record = run_case(case, cmu_corner_ifc, tmp_path, reconstructions="reuse")
    report = json.loads((tmp_path / record["report_dir"] / "report.json").read_text())
    assert record["reconstruction_reused"] is True
    assert record["registration"]["camera_error_m"] < 0.05
    assert report["inputs"]["n_points"] == len(cloud)
