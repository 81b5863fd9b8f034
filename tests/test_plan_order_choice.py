"""Choosing between registrations that fit the plan's surface alike: the detections must follow the plan order."""

import json
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from detection_scenes import group4_at_the_work_face
from scipy.spatial.transform import Rotation

from workface.core.io.camera_files import read_cameras
from workface.core.io.cloud_files import PointCloud, read_cloud
from workface.core.registration.alignment import MAX_RMSE, verify_alignment
from workface.core.registration.plan_order import (
    JUDGED_POINTS_RATIO,
    OUTWEIGHING_FIT_SHORTFALL,
    REFINED_RMSE_RATIO,
    RIVAL_FIT_SHORTFALL,
    choose_by_plan_order,
    pose_board,
    pose_plan_order_fit,
)
from workface.core.synthetic.cloud import synthesize_cloud
from workface.core.transforms import Similarity
from workface.errors import WorkfaceError
from workface.evaluation.scoring import centre_error
from workface.jobs.detect import load_planned_elements
from workface.jobs.run import plan_surface

BUILT_THROUGH = 6


@pytest.fixture(scope="module")
def corner_scene(cmu_corner_ifc):
    """cmu_corner built through step 6, its cloud and cameras moved into an arbitrary SfM-like frame."""
    elements = load_planned_elements(cmu_corner_ifc)
    cameras, model_box = group4_at_the_work_face(elements, BUILT_THROUGH)
    cloud = synthesize_cloud(elements, cameras, BUILT_THROUGH).points
    sfm_from_bim = Similarity(1.0, Rotation.from_rotvec([0.1, -0.2, 0.7]).as_matrix(), np.array([3.0, -1.0, 0.5]))
    reconstruction = SimpleNamespace(cloud=PointCloud(sfm_from_bim.apply(cloud)),
                                     cameras=[c.in_frame(sfm_from_bim) for c in cameras], metric=True)
    centre = model_box.mean(axis=0)
    turn = Rotation.from_euler("z", 180, degrees=True).as_matrix()
    turned_about_centre = Similarity(1.0, turn, centre - turn @ centre)
    return SimpleNamespace(elements=elements, reconstruction=reconstruction, true=sfm_from_bim.inverse(),
                           turned=turned_about_centre @ sfm_from_bim.inverse())


def alignment_offering(scene, model, first: Similarity, alternative: Similarity):
    vertices, faces = plan_surface(model)
    result = verify_alignment(scene.reconstruction.cloud.points, vertices, faces, first, "automatic", 0.05)
    return replace(result, alternatives=(alternative,))


def choose(reconstruction, model, offered, elements):
    """:func:`choose_by_plan_order` on the reconstruction's cloud and cameras against the model's plan."""
    vertices, faces = plan_surface(model)
    return choose_by_plan_order(offered, reconstruction.cloud.points, reconstruction.cameras, reconstruction.metric,
                                elements, vertices, faces)


@pytest.mark.slow
def test_the_pose_whose_detections_follow_the_plan_wins_over_a_turned_one(corner_scene, cmu_corner_ifc):
    offered = alignment_offering(corner_scene, cmu_corner_ifc, corner_scene.turned, corner_scene.true)
    chosen = choose(corner_scene.reconstruction, cmu_corner_ifc, offered, corner_scene.elements)
    np.testing.assert_allclose(chosen.bim_from_cloud.matrix, corner_scene.true.matrix, atol=1e-9)
    assert any("plan order" in warning for warning in chosen.warnings)
    assert chosen.alternatives == ()


def test_the_geometric_choice_stays_when_it_follows_the_plan(corner_scene, cmu_corner_ifc):
    offered = alignment_offering(corner_scene, cmu_corner_ifc, corner_scene.true, corner_scene.turned)
    chosen = choose(corner_scene.reconstruction, cmu_corner_ifc, offered, corner_scene.elements)
    np.testing.assert_allclose(chosen.bim_from_cloud.matrix, corner_scene.true.matrix, atol=1e-9)
    assert chosen.warnings == ()


def corner_scene_fit(corner_scene, transform: Similarity) -> float:
    cloud, cameras = corner_scene.reconstruction.cloud, corner_scene.reconstruction.cameras
    return pose_plan_order_fit(corner_scene.elements, cloud.points, cameras, transform)


def test_the_turned_pose_leaves_holes_in_the_plan_order(corner_scene):
    assert corner_scene_fit(corner_scene, corner_scene.true) > corner_scene_fit(corner_scene, corner_scene.turned)


@pytest.mark.parametrize("first", ["true", "turned"])
@pytest.mark.slow
def test_the_chosen_poses_plan_order_fit_is_recorded_with_it(corner_scene, cmu_corner_ifc, first):
    # The symmetry check that follows the choice compares turns against it, rather than computing it again.
    other = "turned" if first == "true" else "true"
    offered = alignment_offering(corner_scene, cmu_corner_ifc, getattr(corner_scene, first),
                                 getattr(corner_scene, other))
    chosen = choose(corner_scene.reconstruction, cmu_corner_ifc, offered, corner_scene.elements)
    assert chosen.plan_order_fit == pytest.approx(corner_scene_fit(corner_scene, corner_scene.true))
    assert chosen.to_dict()["plan_order_fit"] == chosen.plan_order_fit


def shifted(transform: Similarity, offset) -> Similarity:
    return Similarity(1.0, np.eye(3), np.asarray(offset, dtype=np.float64)) @ transform


@pytest.mark.slow
def test_a_prefix_pose_that_passes_the_gate_is_taken_where_the_whole_plans_fails_it(corner_scene, cmu_corner_ifc):
    # Registered to the whole plan a lone block can land a few centimetres off; its own
    # built prefix's pose is then the only one the gate lets through, and it must not be lost.
    offered = alignment_offering(corner_scene, cmu_corner_ifc, shifted(corner_scene.true, [0.05, 0.05, 0.05]),
                                 corner_scene.true)
    assert offered.rmse > MAX_RMSE
    chosen = choose(corner_scene.reconstruction, cmu_corner_ifc, offered, corner_scene.elements)
    np.testing.assert_allclose(chosen.bim_from_cloud.matrix, corner_scene.true.matrix, atol=1e-9)
    assert any("failed the quality gate" in warning for warning in chosen.warnings)


def test_no_pose_through_the_gate_is_refused_with_the_geometric_bests_fit(corner_scene, cmu_corner_ifc):
    off = shifted(corner_scene.true, [0.05, 0.05, 0.05])
    offered = alignment_offering(corner_scene, cmu_corner_ifc, off, shifted(corner_scene.true, [-0.05, 0.05, -0.05]))
    with pytest.raises(WorkfaceError, match=f"RMSE {offered.rmse * 1000:.1f} mm"):
        choose(corner_scene.reconstruction, cmu_corner_ifc, offered, corner_scene.elements)


@pytest.mark.slow
def test_a_prefix_pose_settled_along_a_wall_is_restarted_into_the_true_one(data_dir, cmu_corner_ifc):
    # A ZED 2i tripod set of cmu_corner built through step 10 (the evaluation's physical noon set at
    # position 0): its recorded registration to the whole plan lies 3.2 m off; a built prefix's pose stands
    # 19.6 cm along a wall, its board follows the plan order best, and step 9 is read for 11.
    cloud = read_cloud(data_dir / "cmu_corner_zed_k10_cloud.ply").points
    cameras = read_cameras(data_dir / "cmu_corner_zed_k10_cameras.json")
    registration = json.loads((data_dir / "cmu_corner_zed_k10_registration.json").read_text())
    centres = np.array([camera.centre_world for camera in cameras])
    true_centres = np.array(registration["true_camera_centres"])
    settled = Similarity.from_matrix(np.array(registration["settled_bim_from_cloud"]))
    vertices, faces = plan_surface(cmu_corner_ifc)
    geometric = verify_alignment(cloud, vertices, faces, Similarity.from_matrix(
        np.array(registration["geometric_bim_from_cloud"])), "automatic", 0.05)
    reconstruction = SimpleNamespace(cloud=PointCloud(cloud), cameras=cameras, metric=True)

    def camera_error(transform: Similarity) -> float:
        return centre_error(transform.apply(centres), true_centres)

    assert camera_error(geometric.bim_from_cloud) > 3.0 and camera_error(settled) > 0.15
    chosen = choose(reconstruction, cmu_corner_ifc, replace(geometric, alternatives=(settled,)),
                    load_planned_elements(cmu_corner_ifc))
    assert camera_error(chosen.bim_from_cloud) < 0.02


def kept_set(data_dir, model, name, registered_key):
    """A kept SfM set of cmu_corner (``cmu_corner_{name}_*`` in tests/data): the reconstruction in the SfM frame,
    its registration ``registered_key`` verified against the whole plan, its other poses by key, the plan's
    elements, and the cameras' error under a pose."""
    registration = json.loads((data_dir / f"cmu_corner_{name}_registration.json").read_text())
    cloud = read_cloud(data_dir / f"cmu_corner_{name}_cloud.ply").points
    cameras = read_cameras(data_dir / f"cmu_corner_{name}_cameras.json")
    vertices, faces = plan_surface(model)
    registered = verify_alignment(cloud, vertices, faces, Similarity.from_matrix(
        np.array(registration[registered_key])), "automatic", 0.05)
    centres = np.array([camera.centre_world for camera in cameras])
    true_centres = np.array(registration["true_camera_centres"])
    return SimpleNamespace(reconstruction=SimpleNamespace(cloud=PointCloud(cloud), cameras=cameras, metric=False),
                           registered=registered, pose=lambda key: Similarity.from_matrix(np.array(registration[key])),
                           elements=load_planned_elements(model),
                           camera_error=lambda transform: centre_error(transform.apply(centres), true_centres))


@pytest.fixture(scope="module")
def slid_corner(data_dir, cmu_corner_ifc):
    """8 SfM photos around cmu_corner built through step 8 (the evaluation's around8 noon set): ``registered``, the
    best geometric fit to the whole plan (cameras 7-9 cm off, step 9 read), and ``slid``, a built prefix's pose
    slid by about a block along the wall (cameras 0.33-0.48 m off, step 3 read)."""
    kept = kept_set(data_dir, cmu_corner_ifc, "around8_k08", "geometric_bim_from_cloud")
    kept.slid = kept.pose("slid_bim_from_cloud")
    return kept


@pytest.mark.slow
def test_a_pose_sliding_the_built_corner_out_of_the_plans_box_follows_the_plan_order_better(slid_corner):
    cloud, cameras = slid_corner.reconstruction.cloud.points, slid_corner.reconstruction.cameras
    assert slid_corner.camera_error(slid_corner.registered.bim_from_cloud) < 0.1
    assert slid_corner.camera_error(slid_corner.slid) > 0.3
    assert (pose_plan_order_fit(slid_corner.elements, cloud, cameras, slid_corner.slid)
            > pose_plan_order_fit(slid_corner.elements, cloud, cameras, slid_corner.registered.bim_from_cloud) + 0.5)


@pytest.mark.slow
def test_a_pose_leaving_the_built_part_standing_beside_the_plans_box_is_not_chosen(slid_corner, cmu_corner_ifc):
    offered = replace(slid_corner.registered, alternatives=(slid_corner.slid,))
    chosen = choose(slid_corner.reconstruction, cmu_corner_ifc, offered, slid_corner.elements)
    np.testing.assert_allclose(chosen.bim_from_cloud.matrix, slid_corner.registered.bim_from_cloud.matrix, atol=1e-9)


@pytest.fixture(scope="module")
def thin_corner(data_dir, cmu_corner_ifc):
    """8 SfM photos around cmu_corner built through step 1 at evening light, whose cloud is thin: ``registered``,
    a registration to the plan (cameras 9 cm off, step 2 read); ``far``, a built prefix's pose 9 m off that lays
    part of the site onto the first four blocks (step 4 read); ``slid``, one 0.4 m off (step 3 read)."""
    kept = kept_set(data_dir, cmu_corner_ifc, "around8_evening_k01", "registered_bim_from_cloud")
    kept.far, kept.slid = kept.pose("four_blocks_bim_from_cloud"), kept.pose("slid_bim_from_cloud")
    return kept


@pytest.mark.slow
def test_a_pose_filling_far_fewer_of_the_plans_voxels_is_not_chosen_though_it_follows_the_plan_order_better(
        thin_corner, cmu_corner_ifc):
    cloud, cameras = thin_corner.reconstruction.cloud.points, thin_corner.reconstruction.cameras
    assert thin_corner.camera_error(thin_corner.registered.bim_from_cloud) < 0.15
    assert thin_corner.camera_error(thin_corner.far) > 5.0
    assert (pose_plan_order_fit(thin_corner.elements, cloud, cameras, thin_corner.far)
            > pose_plan_order_fit(thin_corner.elements, cloud, cameras, thin_corner.registered.bim_from_cloud))
    # Were the far pose chosen, the slid one, fitting the plan clearly more closely, would be taken over it.
    offered = replace(thin_corner.registered, alternatives=(thin_corner.far, thin_corner.slid))
    chosen = choose(thin_corner.reconstruction, cmu_corner_ifc, offered, thin_corner.elements)
    np.testing.assert_allclose(chosen.bim_from_cloud.matrix, thin_corner.registered.bim_from_cloud.matrix, atol=1e-9)


@pytest.mark.slow
def test_a_geometric_best_filling_far_fewer_of_the_plans_voxels_is_passed_over_with_a_note(
        thin_corner, cmu_corner_ifc):
    offered = alignment_offering(thin_corner, cmu_corner_ifc, thin_corner.far, thin_corner.registered.bim_from_cloud)
    chosen = choose(thin_corner.reconstruction, cmu_corner_ifc, offered, thin_corner.elements)
    assert thin_corner.camera_error(chosen.bim_from_cloud) < 0.15
    assert any("lays far more of the cloud onto the plan than the best geometric fit" in warning
               for warning in chosen.warnings)


@pytest.fixture(scope="module")
def beside_corner(data_dir, cmu_corner_ifc):
    """8 SfM photos around cmu_corner built through step 8 at morning light, whose cloud is thin: ``registered``,
    the best geometric fit to the whole plan (cameras 3 cm off, step 9 read), and two built prefixes' poses that
    lay the cloud beside the built corner: ``step_two`` (3.8 m off, step 2 read) and ``step_five`` (1.9 m off,
    step 5 read)."""
    kept = kept_set(data_dir, cmu_corner_ifc, "around8_morning_k08", "registered_bim_from_cloud")
    kept.step_two, kept.step_five = kept.pose("step_two_bim_from_cloud"), kept.pose("step_five_bim_from_cloud")
    return kept


@pytest.mark.slow
def test_poses_laying_a_thin_cloud_beside_the_built_part_follow_the_plan_order_better_but_fill_few_voxels(
        beside_corner):
    cloud, cameras = beside_corner.reconstruction.cloud.points, beside_corner.reconstruction.cameras
    assert beside_corner.camera_error(beside_corner.registered.bim_from_cloud) < 0.1
    registered = pose_board(beside_corner.elements, cloud, cameras, beside_corner.registered.bim_from_cloud)
    for beside in (beside_corner.step_two, beside_corner.step_five):
        assert beside_corner.camera_error(beside) > 1.5
        board = pose_board(beside_corner.elements, cloud, cameras, beside)
        assert board.plan_order_fit() > registered.plan_order_fit() + 0.2
        assert registered.n_occupied_voxels > 4 * board.n_occupied_voxels


@pytest.mark.slow
def test_the_pose_filling_the_plans_voxels_is_chosen_over_poses_laying_a_thin_cloud_beside_the_built_part(
        beside_corner, cmu_corner_ifc):
    offered = replace(beside_corner.registered, alternatives=(beside_corner.step_two, beside_corner.step_five))
    chosen = choose(beside_corner.reconstruction, cmu_corner_ifc, offered, beside_corner.elements)
    np.testing.assert_allclose(chosen.bim_from_cloud.matrix, beside_corner.registered.bim_from_cloud.matrix,
                               atol=1e-9)


@pytest.fixture(scope="module")
def slid_block(data_dir, cmu_corner_ifc):
    """4 SfM photos of cmu_corner's lone block of step 1 at morning light: ``registered`` (cameras 1 cm off, step 2
    read) and ``slid``, a built prefix's pose that lays the block onto the next one along the wall (0.41 m off,
    step 3 read with block 1 seen empty)."""
    kept = kept_set(data_dir, cmu_corner_ifc, "group4_morning_k01", "registered_bim_from_cloud")
    kept.slid = kept.pose("slid_bim_from_cloud")
    return kept


@pytest.mark.slow
def test_a_pose_reading_the_next_step_over_a_seen_hole_does_not_make_the_step_ambiguous(slid_block, cmu_corner_ifc):
    cloud, cameras = slid_block.reconstruction.cloud.points, slid_block.reconstruction.cameras
    slid_board = pose_board(slid_block.elements, cloud, cameras, slid_block.slid)
    registered_fit = pose_plan_order_fit(slid_block.elements, cloud, cameras, slid_block.registered.bim_from_cloud)
    # It follows the plan order nearly as well, and the geometry cannot tell the two apart.
    assert slid_board.plan_order_fit() > (1 - RIVAL_FIT_SHORTFALL) * registered_fit
    offered = replace(slid_block.registered, alternatives=(slid_block.slid,))
    chosen = choose(slid_block.reconstruction, cmu_corner_ifc, offered, slid_block.elements)
    assert slid_block.camera_error(chosen.bim_from_cloud) < 0.05
    assert any(warning.startswith("the step rests on the plan order") and "reads step 3" in warning
               and "leave 1 of the 2 seen elements of its completed steps undetected" in warning
               for warning in chosen.warnings)


@pytest.fixture(scope="module")
def thin_evening_corner(data_dir, cmu_corner_ifc):
    """8 SfM photos around cmu_corner built through step 6 at evening light, whose cloud is thin: ``registered``
    (cameras 2 cm off, step 7 read) and ``beside``, a built prefix's pose laying the cloud beside the built corner
    (0.42 m off, step 3 read)."""
    kept = kept_set(data_dir, cmu_corner_ifc, "around8_evening_k06", "registered_bim_from_cloud")
    kept.beside = kept.pose("beside_bim_from_cloud")
    return kept


@pytest.mark.slow
def test_a_pose_laying_far_more_of_the_cloud_onto_the_plan_is_taken_for_its_closer_fit_over_as_many_points(
        thin_evening_corner, cmu_corner_ifc):
    kept = thin_evening_corner
    cloud, cameras = kept.reconstruction.cloud.points, kept.reconstruction.cameras
    assert kept.camera_error(kept.registered.bim_from_cloud) < 0.05 and kept.camera_error(kept.beside) > 0.3
    registered = pose_board(kept.elements, cloud, cameras, kept.registered.bim_from_cloud)
    beside = pose_board(kept.elements, cloud, cameras, kept.beside)
    assert (registered.current_step, beside.current_step) == (7, 3)
    # Too far short for either count alone to outweigh the pose beside the corner.
    assert registered.plan_order_fit() < (1 - OUTWEIGHING_FIT_SHORTFALL) * beside.plan_order_fit()
    assert registered.n_occupied_voxels > 2 * beside.n_occupied_voxels
    # Over all the points each judges, the two fit the plan alike.
    vertices, faces = plan_surface(cmu_corner_ifc)
    beside_fit = verify_alignment(cloud, vertices, faces, kept.beside, "automatic", 0.05)
    assert kept.registered.rmse > REFINED_RMSE_RATIO * beside_fit.rmse
    assert kept.registered.n_judged > JUDGED_POINTS_RATIO * beside_fit.n_judged
    offered = replace(kept.registered, alternatives=(kept.beside,))
    chosen = choose(kept.reconstruction, cmu_corner_ifc, offered, kept.elements)
    assert kept.camera_error(chosen.bim_from_cloud) < 0.05
    assert any(warning.startswith("chose the pose that fits the plan clearly more closely")
               and f"each over its {beside_fit.n_judged:,} points closest to the plan" in warning
               and "reading step 7" in warning for warning in chosen.warnings)
