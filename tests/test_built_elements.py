"""As-built states of any set of elements: element id files, ``--built-elements`` for synth-cloud and simulate.

The CMU corner sample (10 blocks, one per step) is built in states no linear plan reaches, e.g.
the blocks of steps 1, 3, 5 and 7 only, as crews working in parallel would leave it.
"""

import numpy as np
import pytest

from workface.addon.simulator.lighting import lighting_preset
from workface.addon.simulator.render import render_preset
from workface.addon.simulator.scene_spec import build_scene_spec, site_built_ids
from workface.addon.simulator.site import render_keys
from workface.addon.simulator.truth import read_mask, read_truth, write_truth
from workface.cli import main
from workface.core.cameras.rigs import rig_preset
from workface.core.io.camera_files import read_cameras, write_cameras_json
from workface.core.io.cloud_files import read_cloud
from workface.core.io.element_id_files import read_element_ids, write_element_ids
from workface.core.synthetic.cloud import CloudOptions, synthesize_cloud
from workface.errors import WorkfaceError
from workface.ifc_tools.elements import load_elements
from workface.jobs.detect import load_planned_elements
from workface.jobs.site_rig import preset_rig

CHOSEN_STEPS = (1, 3, 5, 7)
UNKNOWN_IDS = [f"0NotInTheModel{number:08d}" for number in range(7)]


@pytest.fixture(scope="module")
def cmu_corner(sample_dir):
    return sample_dir / "cmu_corner.ifc"


@pytest.fixture(scope="module")
def corner_plan(cmu_corner):
    return load_planned_elements(cmu_corner)


@pytest.fixture(scope="module")
def corner_elements(cmu_corner):
    return load_elements(cmu_corner)


@pytest.fixture(scope="module")
def around_cameras(corner_elements):
    return rig_preset("around8", corner_elements.bbox).cameras("test")


@pytest.fixture(scope="module")
def cameras_file(around_cameras, tmp_path_factory):
    return write_cameras_json(around_cameras, tmp_path_factory.mktemp("rig") / "cameras.json")


def planned_ids(plan, steps) -> list[str]:
    """The ids of the PlannedElements of ``steps``, in plan order."""
    return [element.id for element in plan if element.step in steps]


def ids_of_steps(elements, steps) -> list[str]:
    """The GlobalIds of the IFC elements of ``steps``, in model order."""
    return [element.global_id for element in elements if element.step in steps]


# The id file format.

def test_ids_are_read_in_file_order_without_blanks_comments_or_repeats(tmp_path):
    path = tmp_path / "built.txt"
    path.write_text("# crews A and B, 12 March\n\n2O2Fr$t4X7Zf8NOew3FLOH\n  1hOSvn6df7F8_7GcBWlR72   # corner block\n"
                    "\t\n0aB9_c$deFgh1IjkLMnoPq\n2O2Fr$t4X7Zf8NOew3FLOH\n", encoding="utf-8")
    assert read_element_ids(path) == ["2O2Fr$t4X7Zf8NOew3FLOH", "1hOSvn6df7F8_7GcBWlR72", "0aB9_c$deFgh1IjkLMnoPq"]


def test_windows_line_ends_and_a_byte_order_mark_are_read(tmp_path):
    path = tmp_path / "built.txt"
    path.write_bytes("\ufeffA1\r\nB2 # two\r\n".encode())
    assert read_element_ids(path) == ["A1", "B2"]


def test_written_ids_read_back_after_the_header_comment(tmp_path):
    path = write_element_ids(tmp_path / "out" / "built.txt", ["b", "a", "b", "c"],
                             header_comment="built by crew A\n\nand crew B")
    assert path.read_text().splitlines() == ["# built by crew A", "#", "# and crew B", "b", "a", "c"]
    assert read_element_ids(path) == ["b", "a", "c"]
    assert [p.name for p in path.parent.iterdir()] == ["built.txt"]  # no temporary file is left


@pytest.mark.parametrize("content, match", [
    (b"# only a comment\n\n", "lists no element ids"),
    (b"", "lists no element ids"),
    (b"A1 B2\n", "line 1: one element id per line"),
    (b"A1\n\xff\xfe\n", "is not UTF-8 text"),
])
def test_bad_id_files_are_refused_with_their_path(tmp_path, content, match):
    path = tmp_path / "built.txt"
    path.write_bytes(content)
    with pytest.raises(WorkfaceError, match=match) as refused:
        read_element_ids(path)
    assert str(path) in str(refused.value)


def test_missing_and_unreadable_id_files_are_refused(tmp_path):
    with pytest.raises(WorkfaceError, match=f"element id file not found: {tmp_path / 'absent.txt'}"):
        read_element_ids(tmp_path / "absent.txt")
    with pytest.raises(WorkfaceError, match=f"cannot read the element id file {tmp_path}"):
        read_element_ids(tmp_path)


@pytest.mark.parametrize("ids", [[], ["a b"], ["a#b"], [" a"], [""]])
def test_ids_that_would_not_read_back_are_not_written(tmp_path, ids):
    with pytest.raises(WorkfaceError):
        write_element_ids(tmp_path / "built.txt", ids)
    assert not (tmp_path / "built.txt").exists()


# Synthetic clouds of a set of elements.

def test_a_cloud_of_chosen_elements_has_points_on_them_and_on_no_other(corner_plan, around_cameras):
    chosen = planned_ids(corner_plan, CHOSEN_STEPS)
    cloud = synthesize_cloud(corner_plan, around_cameras, built_ids=chosen, options=CloudOptions(noise=0.0))
    on_elements = cloud.source[cloud.source >= 0]
    assert {corner_plan[index].id for index in np.unique(on_elements)} == set(chosen)
    for index in np.unique(on_elements):
        lower, upper = corner_plan[index].bbox
        points = cloud.points[cloud.source == index]
        assert np.all((points >= lower - 1e-4) & (points <= upper + 1e-4))
    unbuilt = [element for element in corner_plan if element.id not in chosen]
    for element in unbuilt:
        lower, upper = element.bbox
        inside = np.all((cloud.points > lower + 1e-3) & (cloud.points < upper - 1e-3), axis=1)
        assert not np.any(inside)


def test_a_step_and_the_ids_of_its_elements_give_the_same_cloud(cmu_corner, corner_plan, cameras_file, tmp_path):
    ids_file = write_element_ids(tmp_path / "through_4.txt", planned_ids(corner_plan, range(1, 5)))
    degraded = ["--occluders", "2", "--holes", "0.1", "--outliers", "0.02", "--seed", "3"]
    for name, state in [("step", ["--built-through", "4"]), ("ids", ["--built-elements", str(ids_file)])]:
        assert main(["synth-cloud", str(cmu_corner), *state, "--cameras", str(cameras_file), *degraded,
                     "-o", str(tmp_path / f"{name}.ply")]) == 0
    by_step, by_ids = read_cloud(tmp_path / "step.ply"), read_cloud(tmp_path / "ids.ply")
    assert len(by_step) > 1000
    np.testing.assert_array_equal(by_step.points, by_ids.points)
    np.testing.assert_array_equal(by_step.colors, by_ids.colors)


def test_unknown_ids_are_refused_and_nothing_is_written(cmu_corner, corner_plan, cameras_file, tmp_path, capsys):
    ids_file = write_element_ids(tmp_path / "built.txt", planned_ids(corner_plan, (1, 2)) + UNKNOWN_IDS)
    assert main(["synth-cloud", str(cmu_corner), "--built-elements", str(ids_file), "--cameras", str(cameras_file),
                 "-o", str(tmp_path / "cloud.ply")]) == 2
    error_lines = capsys.readouterr().err.strip().splitlines()
    assert len(error_lines) == 1 and error_lines[0].startswith("workface: error: 7 of the 9 built element ids")
    assert all(element_id in error_lines[0] for element_id in UNKNOWN_IDS[:5])
    assert UNKNOWN_IDS[5] not in error_lines[0] and error_lines[0].endswith("and 2 more")
    assert sorted(path.name for path in tmp_path.iterdir()) == ["built.txt"]


def test_a_missing_id_file_is_one_error_line(cmu_corner, cameras_file, tmp_path, capsys):
    assert main(["synth-cloud", str(cmu_corner), "--built-elements", str(tmp_path / "absent.txt"),
                 "--cameras", str(cameras_file), "-o", str(tmp_path / "cloud.ply")]) == 2
    assert capsys.readouterr().err.strip() == f"workface: error: element id file not found: {tmp_path / 'absent.txt'}"
    assert not (tmp_path / "cloud.ply").exists()


@pytest.mark.parametrize("command", ["synth-cloud", "simulate"])
def test_exactly_one_of_built_through_and_built_elements_is_required(cmu_corner, tmp_path, command, capsys):
    rest = ["--cameras", "c.json"] if command == "synth-cloud" else ["--rig-preset", "group4"]
    for state in ([], ["--built-through", "2", "--built-elements", "built.txt"]):
        with pytest.raises(SystemExit) as refused:
            main([command, str(cmu_corner), *state, *rest, "-o", str(tmp_path / "out")])
        assert refused.value.code == 2
    errors = capsys.readouterr().err
    assert "one of the arguments --built-through --built-elements is required" in errors
    assert "not allowed with argument" in errors
    assert not (tmp_path / "out").exists()


def test_the_core_takes_a_step_or_ids_but_not_both(corner_plan, around_cameras):
    with pytest.raises(WorkfaceError, match="not both"):
        synthesize_cloud(corner_plan, around_cameras, 2, built_ids=planned_ids(corner_plan, (1,)))
    with pytest.raises(WorkfaceError, match="missing"):
        synthesize_cloud(corner_plan, around_cameras)


# The simulator's scene, cache keys, rig and truth.

def test_the_scene_shows_exactly_the_built_elements(corner_elements):
    chosen = set(ids_of_steps(corner_elements, CHOSEN_STEPS))
    spec = build_scene_spec(corner_elements, corner_elements.bbox, site_built_ids(corner_elements, built_ids=chosen),
                            lighting_preset("noon"))
    assert {obj.global_id for obj in spec.objects if obj.global_id is not None} == chosen


def test_different_sets_never_share_cached_images_and_a_step_shares_with_its_ids(cmu_corner, corner_elements,
                                                                                 around_cameras):
    def keys(built):
        return render_keys("sha", built, around_cameras[:2], lighting_preset("noon"), render_preset("test"), "bpy",
                           occluders=0, seed=0)

    through_3 = site_built_ids(corner_elements, 3)
    same_as_ids = site_built_ids(corner_elements, built_ids=reversed(ids_of_steps(corner_elements, (1, 2, 3))))
    assert keys(through_3) == keys(same_as_ids)
    one_more = site_built_ids(corner_elements, built_ids=ids_of_steps(corner_elements, (1, 2, 3, 5)))
    one_less = site_built_ids(corner_elements, built_ids=ids_of_steps(corner_elements, (1, 3)))
    all_keys = [key for built in (through_3, one_more, one_less) for key in keys(built)]
    assert len(set(all_keys)) == len(all_keys)


def test_simulator_refuses_ids_outside_the_plan(corner_elements):
    with pytest.raises(WorkfaceError, match="1 of the 2 built element ids .*: 0NotInTheModel00000000$"):
        site_built_ids(corner_elements, built_ids=ids_of_steps(corner_elements, (1,)) + UNKNOWN_IDS[:1])


def test_simulate_refuses_unknown_ids_before_any_render(cmu_corner, corner_elements, tmp_path, capsys):
    ids_file = write_element_ids(tmp_path / "built.txt", UNKNOWN_IDS + ids_of_steps(corner_elements, (1,)))
    assert main(["simulate", str(cmu_corner), "--built-elements", str(ids_file), "--rig-preset", "group4",
                 "--cache-dir", str(tmp_path / "cache"), "-o", str(tmp_path / "photos")]) == 2
    captured = capsys.readouterr()
    error_lines = captured.err.strip().splitlines()
    assert error_lines[-1].startswith("workface: error: 7 of the 8 built element ids")
    assert error_lines[-1].endswith("and 2 more") and "rendered" not in captured.err
    assert sorted(path.name for path in tmp_path.iterdir()) == ["built.txt"]


def test_the_rig_preset_faces_the_lowest_step_not_wholly_built(corner_elements):
    by_step = {element.step: element for element in corner_elements}
    through_3 = preset_rig(corner_elements, "group4", site_built_ids(corner_elements, 3))
    np.testing.assert_allclose(through_3.viewpoints[0].target, by_step[4].bbox.mean(axis=0))
    gap_at_2 = preset_rig(corner_elements, "group4", set(ids_of_steps(corner_elements, (1, 3, 4))))
    np.testing.assert_allclose(gap_at_2.viewpoints[0].target, by_step[2].bbox.mean(axis=0))
    everything = preset_rig(corner_elements, "group4", site_built_ids(corner_elements, 10))
    np.testing.assert_allclose(everything.viewpoints[0].target, by_step[10].bbox.mean(axis=0))


def test_truth_records_the_built_elements_and_the_step_when_given(tmp_path):
    write_truth(tmp_path, ["cam_00.png"], {}, False, model="m.ifc", built_through=None, built_elements=["b", "a"],
                lighting="noon")
    truth = read_truth(tmp_path)
    assert truth["built_through"] is None and truth["built_elements"] == ["b", "a"]
    assert read_element_ids(tmp_path / truth["built_elements_file"]) == ["b", "a"]
    write_truth(tmp_path, ["cam_00.png"], {}, False, model="m.ifc", built_through=0, built_elements=[],
                lighting="noon")
    truth = read_truth(tmp_path)
    assert truth["built_through"] == 0 and truth["built_elements"] == [] and truth["built_elements_file"] is None
    assert not (tmp_path / "truth" / "built_elements.txt").exists()


@pytest.mark.slow
def test_simulated_photos_of_chosen_elements_show_those_elements_only(cmu_corner, corner_elements, tmp_path):
    chosen = ids_of_steps(corner_elements, CHOSEN_STEPS)
    ids_file = write_element_ids(tmp_path / "built.txt", chosen[::-1])
    photos = tmp_path / "photos"
    assert main(["simulate", str(cmu_corner), "--built-elements", str(ids_file), "--rig-preset", "group4",
                 "--samples", "1", "--no-cache", "-o", str(photos)]) == 0
    truth = read_truth(photos)
    assert truth["built_through"] is None and truth["built_elements"] == chosen  # model order
    assert read_element_ids(photos / truth["built_elements_file"]) == chosen
    shown = {int(index): entry["global_id"] for index, entry in truth["objects"].items()}
    assert set(shown.values()) == set(chosen)
    seen = set()
    for camera in read_cameras(photos / "cameras.json"):
        indices = set(np.unique(read_mask(photos, camera.image_name))) - {0}
        assert indices <= set(shown)
        seen |= {shown[int(index)] for index in indices}
    assert seen == set(chosen)
