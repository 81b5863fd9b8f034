"""Photos without poses: a mapping that cannot start says why, and a registration the evidence cannot
settle says so instead of reporting a confident step."""

from dataclasses import replace

import numpy as np
import pycolmap
import pytest
from detection_scenes import group4_at_the_work_face
from evidence_states import evidence_with
from plan_meshes import boxes_mesh

from workface.core.reconstruction.sfm import map_unknown_poses, sparse_model, unmapped_error
from workface.core.registration.alignment import (
    AlignmentResult,
    fit_of_distances,
    surface_samples,
    verify_alignment,
)
from workface.core.registration.plan_order import (
    FITNESS_TOLERANCE,
    JUDGED_POINTS_RATIO,
    REFINED_RMSE_RATIO,
    RIVAL_FIT_SHORTFALL,
    _most_precise_rival,
    _step_rival_warnings,
    fits_more_precisely,
    outweighed,
    pose_board,
)
from workface.core.synthetic.cloud import synthesize_cloud
from workface.core.transforms import Similarity
from workface.errors import WorkfaceError
from workface.jobs.detect import load_planned_elements
from workface.jobs.reconstruct import quiet_colmap_logging

IMAGE_SIZE = (640, 480)


def _database_of_pairs(path, pairs: dict[tuple[int, int], tuple[pycolmap.TwoViewGeometryConfiguration, int]],
                       num_images: int = 4):
    """A COLMAP database of ``num_images`` photos with 200 scattered keypoints each, whose verified pairs are
    ``pairs``: (first, second) image numbers -> (configuration, inlier matches)."""
    rng = np.random.default_rng(0)
    with pycolmap.Database.open(path) as database:
        camera = pycolmap.Camera.create_from_model_id(0, pycolmap.CameraModelId.SIMPLE_RADIAL, 480.0, *IMAGE_SIZE)
        camera_id = database.write_camera(camera)
        image_ids = []
        for number in range(num_images):
            image_id = database.write_image(pycolmap.Image(name=f"cam_{number:02d}.png", camera_id=camera_id))
            image_ids.append(image_id)
            keypoints = rng.uniform([0, 0], IMAGE_SIZE, (200, 2)).astype(np.float32)
            database.write_keypoints(image_id, keypoints)
        for (first, second), (config, count) in pairs.items():
            matches = np.column_stack([rng.permutation(200)[:count], rng.permutation(200)[:count]]).astype(np.uint32)
            database.write_matches(image_ids[first], image_ids[second], matches)
            geometry = pycolmap.TwoViewGeometry()
            geometry.config = config
            geometry.inlier_matches = matches
            database.write_two_view_geometry(image_ids[first], image_ids[second], geometry)
    return path


PLANAR = pycolmap.TwoViewGeometryConfiguration.PLANAR_OR_PANORAMIC
UNCALIBRATED = pycolmap.TwoViewGeometryConfiguration.UNCALIBRATED


def test_a_failed_mapping_counts_the_matched_pairs_and_those_matched_on_one_plane(tmp_path):
    database = _database_of_pairs(tmp_path / "database.db", {(0, 2): (PLANAR, 62), (1, 3): (PLANAR, 53),
                                                             (0, 1): (UNCALIBRATED, 17)})
    message = str(unmapped_error(database, 4))
    assert "verified 3 of the 6 image pairs" in message
    assert "at most 62 matches a pair, 2 of the pairs only on one plane" in message


def test_a_failed_mapping_advises_photos_closer_together(tmp_path):
    message = str(unmapped_error(_database_of_pairs(tmp_path / "database.db", {}), 4))
    assert "verified 0 of the 6 image pairs;" in message
    assert "too far apart" in message and "every 10-15 degrees" in message


def test_photos_too_far_apart_to_start_a_model_fail_mapping_with_the_reason(tmp_path):
    # Ten matches a pair, on one plane: too few for the mapper to start from any pair.
    database = _database_of_pairs(tmp_path / "database.db", {(0, 1): (PLANAR, 10), (1, 2): (PLANAR, 10)},
                                  num_images=3)
    with pytest.raises(WorkfaceError, match="verified 2 of the 3 image pairs .* every 10-15 degrees"):
        map_unknown_poses(3, tmp_path, database, tmp_path / "sparse")


def test_colmaps_own_error_line_for_a_mapping_that_starts_no_model_stays_off_the_terminal(tmp_path, capfd,
                                                                                          monkeypatch):
    monkeypatch.setattr(pycolmap.logging, "minloglevel", pycolmap.logging.minloglevel)
    quiet_colmap_logging()
    database = _database_of_pairs(tmp_path / "database.db", {(0, 1): (PLANAR, 10), (1, 2): (PLANAR, 10)},
                                  num_images=3)
    with pytest.raises(WorkfaceError):
        map_unknown_poses(3, tmp_path, database, tmp_path / "sparse")
    assert "sparse model" not in capfd.readouterr().err


def _fit(fitness: float, rmse: float) -> AlignmentResult:
    return AlignmentResult(Similarity.identity(), fitness, rmse, "automatic", 0.05)


#: Two registrations neither of which fits the plan clearly more closely than the other.
ALIKE = [_fit(0.99, 0.008)] * 2


def test_a_pose_fits_more_precisely_with_a_clearly_smaller_rmse_at_a_fitness_as_high():
    assert fits_more_precisely(_fit(0.999, 0.0040), _fit(0.985, 0.0102))
    assert not fits_more_precisely(_fit(0.985, 0.0102), _fit(0.999, 0.0040))


def test_a_few_per_cent_smaller_rmse_or_a_lost_share_of_points_is_no_closer_fit():
    assert not fits_more_precisely(_fit(0.99, 0.0050 * REFINED_RMSE_RATIO * 1.05), _fit(0.99, 0.0050))
    assert not fits_more_precisely(_fit(0.95, 0.0030), _fit(0.99, 0.0060))


def _scaled_fit(scale: float, fitness: float, rmse: float) -> AlignmentResult:
    return AlignmentResult(Similarity(scale, np.eye(3), np.zeros(3)), fitness, rmse, "automatic", 0.05)


def test_a_pose_fits_more_precisely_only_when_closer_on_the_plan_and_in_the_clouds_units_alike():
    true = _scaled_fit(0.95, 0.99, 0.0068)
    # Magnified, it fits closer in the cloud's units only; shrunk, on the plan only.
    magnified, shrunk = _scaled_fit(1.9, 0.99, 0.0100), _scaled_fit(0.43, 0.99, 0.0050)
    assert magnified.rmse / 1.9 < REFINED_RMSE_RATIO * true.rmse / 0.95
    assert shrunk.rmse < REFINED_RMSE_RATIO * true.rmse
    assert not fits_more_precisely(magnified, true) and not fits_more_precisely(shrunk, true)
    assert fits_more_precisely(_scaled_fit(1.05, 0.99, 0.0050), true)


def _judged_fit(distances: np.ndarray) -> AlignmentResult:
    distances = np.sort(np.abs(distances))
    fitness, rmse = fit_of_distances(distances, 0.05)
    return AlignmentResult(Similarity.identity(), fitness, rmse, "automatic", 0.05, judged_distances=distances)


def test_over_as_many_points_the_fitness_stays_each_poses_own():
    """A pose laying the loaded pallet onto unbuilt blocks judges far more points, its closest ones tight."""
    rng = np.random.default_rng(7)
    laid = _judged_fit(np.concatenate([rng.normal(0, 0.004, 30_000), rng.normal(0, 0.02, 40_000),
                                       rng.uniform(0.06, 0.2, 1_500)]))
    true = _judged_fit(rng.normal(0, 0.006, 30_000))
    assert laid.n_judged > JUDGED_POINTS_RATIO * true.n_judged
    assert laid.rmse_of_closest(true.n_judged) < REFINED_RMSE_RATIO * true.rmse
    assert laid.fitness < true.fitness - FITNESS_TOLERANCE
    assert not fits_more_precisely(laid, true)
    tight = _judged_fit(np.concatenate([rng.normal(0, 0.004, 30_000), rng.normal(0, 0.02, 40_000)]))
    assert fits_more_precisely(tight, true)


def test_a_pose_laying_a_few_points_closely_onto_one_block_fits_no_more_precisely_than_the_whole_built_row():
    vertices, faces = boxes_mesh(*(((0.4 * block, 0, 0), (0.4 * block + 0.39, 0.2, 0.2)) for block in range(10)))
    rng = np.random.default_rng(5)
    row = surface_samples(vertices, faces, spacing=0.01)
    row = row[row[:, 2] > 0.001]
    # Most of the row is reconstructed sharply, its edges and shadows roughly.
    rough = rng.random(len(row)) < 0.15
    row += rng.normal(0, 1, row.shape) * np.where(rough, 0.018, 0.002)[:, None]
    one_block = surface_samples(*boxes_mesh(((0, 0, 0.2), (0.39, 0.2, 0.2))), spacing=0.01)
    one_block[:, 2] += rng.normal(0, 0.005, len(one_block))
    whole, few = (verify_alignment(cloud, vertices, faces, method="automatic") for cloud in (row, one_block))
    assert few.n_judged < whole.n_judged / 5
    assert few.fitness >= whole.fitness and few.rmse < REFINED_RMSE_RATIO * whole.rmse
    assert not fits_more_precisely(few, whole)
    assert fits_more_precisely(whole, few)


@pytest.fixture(scope="module")
def boards_of_two_steps(cmu_corner_ifc):
    """Progress boards of cmu_corner seen by the group4 rig, built through step 3 and through step 6."""
    elements = load_planned_elements(cmu_corner_ifc)
    cameras, _ = group4_at_the_work_face(elements, 6)
    boards = [pose_board(elements, synthesize_cloud(elements, cameras, built).points, cameras, Similarity.identity())
              for built in (3, 6)]
    assert [board.current_step for board in boards] == [4, 7]
    # The lower fit is the chosen one's, so the other follows the plan order at least as well.
    return sorted(boards, key=lambda board: board.plan_order_fit())


@pytest.mark.slow
def test_a_pose_reading_another_step_that_fits_the_plan_as_closely_is_refused(boards_of_two_steps):
    chosen, rival = _fit(0.99, 0.0050), _fit(0.99, 0.0052)
    with pytest.raises(WorkfaceError, match="cannot tell the current step: .* reads step"):
        _step_rival_warnings([chosen, rival], boards_of_two_steps, [evidence_with()] * 2, 0)


@pytest.mark.slow
def test_a_pose_reading_another_step_that_fits_the_plan_clearly_less_closely_is_warned_about(boards_of_two_steps):
    chosen, rival = _fit(0.999, 0.0040), _fit(0.908, 0.0084)
    rival_step = boards_of_two_steps[1].current_step
    warnings = _step_rival_warnings([chosen, rival], boards_of_two_steps, [evidence_with()] * 2, 0)
    assert len(warnings) == 1 and f"reads step {rival_step} (plan-order fit" in warnings[0]
    assert "RMSE 8.4 mm" in warnings[0] and "RMSE 4.0 mm" in warnings[0]


@pytest.mark.slow
def test_rivals_fitting_the_plan_clearly_less_closely_make_one_warning_naming_the_best_follower_of_the_plan_order(
        boards_of_two_steps):
    chosen_board, rival_board = boards_of_two_steps
    # A board whose elements read a little less likely present follows the plan order a little less well.
    weaker_board = replace(rival_board, probability=np.where(np.isnan(rival_board.probability), np.nan,
                                                             np.clip(rival_board.probability - 0.02, 0.0, 1.0)))
    assert weaker_board.current_step == rival_board.current_step
    assert chosen_board.plan_order_fit() < weaker_board.plan_order_fit() < rival_board.plan_order_fit()
    chosen = _fit(0.999, 0.0040)
    rivals = [_fit(0.9, 0.0090), _fit(0.908, 0.0084), _fit(0.9, 0.0095)]
    rival_boards = [weaker_board, rival_board, replace(weaker_board)]
    warnings = _step_rival_warnings([chosen, *rivals], [chosen_board, *rival_boards], [evidence_with()] * 4, 0)
    assert len(warnings) == 1
    assert "RMSE 8.4 mm" in warnings[0].split(";")[0]
    assert f"2 more poses, each fitting the plan clearly less closely than the chosen one, read step " \
           f"{rival_board.current_step}" in warnings[0]


@pytest.mark.slow
def test_a_pose_reading_another_step_with_seen_holes_below_it_is_warned_about_not_refused(boards_of_two_steps):
    # As a lone block slid one block along reads the next step with the first block seen empty.
    chosen, rival = _fit(0.99, 0.0050), _fit(0.99, 0.0052)
    holed = evidence_with(n_built_detected=4)
    assert holed.leaves_built_undetected and not evidence_with().leaves_built_undetected
    warnings = _step_rival_warnings([chosen, rival], boards_of_two_steps, [evidence_with(), holed], 0)
    assert len(warnings) == 1 and warnings[0].startswith("the step rests on the plan order: a pose")
    assert "leave 2 of the 6 seen elements of its completed steps undetected" in warnings[0]


@pytest.mark.slow
def test_seen_holes_below_a_rival_do_not_settle_the_step_where_the_chosen_board_has_them_too(boards_of_two_steps):
    chosen, rival = _fit(0.99, 0.0050), _fit(0.99, 0.0052)
    holed = evidence_with(n_built_detected=4)
    with pytest.raises(WorkfaceError, match="cannot tell the current step"):
        _step_rival_warnings([chosen, rival], boards_of_two_steps, [holed, holed], 0)


@pytest.mark.slow
def test_seen_holes_below_a_rival_do_not_settle_the_step_for_a_chosen_board_with_nothing_complete(
        boards_of_two_steps):
    chosen, rival = _fit(0.99, 0.0050), _fit(0.99, 0.0052)
    nothing_complete, holed = evidence_with(n_built_seen=0, n_built_detected=0), evidence_with(n_built_detected=4)
    with pytest.raises(WorkfaceError, match="cannot tell the current step"):
        _step_rival_warnings([chosen, rival], boards_of_two_steps, [nothing_complete, holed], 0)


@pytest.mark.slow
def test_poses_reading_the_same_step_are_no_rivals(boards_of_two_steps):
    chosen, rival = _fit(0.99, 0.0050), _fit(0.99, 0.0050)
    same = [boards_of_two_steps[0], replace(boards_of_two_steps[0])]
    assert _step_rival_warnings([chosen, rival], same, [evidence_with()] * 2, 0) == ()


@pytest.mark.slow
def test_a_pose_reading_another_step_that_fits_the_plan_clearly_more_closely_is_refused(boards_of_two_steps):
    # The chosen pose's board follows the plan order best, but the geometry clearly prefers the other.
    chosen, rival = _fit(0.931, 0.0082), _fit(1.0, 0.0046)
    with pytest.raises(WorkfaceError, match="reads step .* and it fits the plan clearly more closely"):
        _step_rival_warnings([rival, chosen], boards_of_two_steps, [evidence_with()] * 2, 1)


@pytest.mark.slow
def test_a_pose_reading_another_step_whose_detections_follow_the_plan_clearly_less_well_is_no_rival(
        boards_of_two_steps):
    # As on the tripod sets, where the right pose leads the best one reading another step by 7 to 13 %.
    low, high = boards_of_two_steps
    assert low.plan_order_fit() < (1 - RIVAL_FIT_SHORTFALL) * high.plan_order_fit()
    chosen, rival = _fit(0.99, 0.0069), _fit(0.99, 0.0088)
    assert _step_rival_warnings([rival, chosen], boards_of_two_steps, [evidence_with()] * 2, 1) == ()


@pytest.mark.slow
def test_a_pose_reading_another_step_that_fits_the_plan_clearly_more_closely_is_taken(boards_of_two_steps):
    # The board following the plan order best is the second, but the first pose lies on the plan's faces.
    closer, chosen = _fit(1.0, 0.0046), _fit(0.995, 0.0082)
    assert _most_precise_rival([closer, chosen], boards_of_two_steps, 1) == 0


@pytest.mark.slow
def test_of_several_poses_fitting_more_closely_the_closest_is_taken(boards_of_two_steps):
    chosen, close, closest = _fit(0.99, 0.0090), _fit(0.99, 0.0060), _fit(0.99, 0.0045)
    low, high = boards_of_two_steps
    assert _most_precise_rival([close, chosen, closest], [low, high, replace(low)], 1) == 2


@pytest.mark.slow
def test_a_pose_reading_the_same_step_or_fitting_hardly_more_closely_is_not_taken(boards_of_two_steps):
    low, high = boards_of_two_steps
    assert _most_precise_rival([_fit(1.0, 0.0046), _fit(0.99, 0.0082)], [replace(high), high], 1) is None
    assert _most_precise_rival([_fit(0.99, 0.0075), _fit(0.99, 0.0082)], [low, high], 1) is None



def test_a_pose_is_outweighed_by_one_following_the_plan_order_nearly_as_well_that_lays_over_twice_its_points():
    few, many = evidence_with(n_judged_points=1_000), evidence_with(n_judged_points=2_200)
    assert outweighed([2.50, 2.40], [few, many], [400, 400], ALIKE) == [True, False]


def test_a_pose_following_the_plan_order_clearly_better_is_not_outweighed_by_more_points():
    # The site's pallet laid onto the plan with the lone block lays more points than the block alone.
    few, many = evidence_with(n_judged_points=1_000), evidence_with(n_judged_points=2_200)
    assert outweighed([2.58, 1.60], [few, many], [400, 400], ALIKE) == [False, False]


def test_twice_the_points_or_fewer_than_the_least_judged_outweigh_nothing():
    assert outweighed([2.50, 2.40], [evidence_with(n_judged_points=1_000), evidence_with(n_judged_points=2_000)],
                      [400, 400], ALIKE) == [False, False]
    nothing_placed = evidence_with(n_placed=0, near_share=None, residual=None, n_judged_points=100)
    assert outweighed([2.50, 2.40], [nothing_placed, evidence_with(n_judged_points=200)],
                      [400, 400], ALIKE) == [False, False]
    assert outweighed([2.50, 2.40], [nothing_placed, evidence_with(n_judged_points=220)],
                      [400, 400], ALIKE) == [True, False]


def test_a_pose_is_outweighed_by_one_filling_over_twice_its_voxels_that_follows_the_plan_order_less_but_near():
    # A thin cloud laid beside the built part reads blocks absent, which the fit credits.
    alike = [evidence_with()] * 2
    assert outweighed([2.20, 1.63], alike, [209, 1_481], ALIKE) == [True, False]
    assert outweighed([2.50, 2.40], alike, [170, 418], ALIKE) == [True, False]


def test_a_pose_following_the_plan_order_clearly_better_is_not_outweighed_by_more_voxels():
    # The site's clutter laid onto the plan fills more voxels than the lone block, but its board reads holes.
    assert outweighed([2.12, 1.27], [evidence_with()] * 2, [279, 849], ALIKE) == [False, False]


def test_a_pose_fitting_the_plan_clearly_more_closely_is_not_outweighed():
    # The site's loaded pallet laid onto unbuilt blocks fills them, at a looser fit to the plan's faces.
    alike = [evidence_with()] * 2
    assert outweighed([2.60, 3.28], alike, [300, 900], ALIKE) == [True, False]
    assert outweighed([2.60, 3.28], alike, [300, 900], [_fit(0.99, 0.0080), _fit(0.976, 0.0151)]) == [False, False]


def test_twice_the_voxels_or_fewer_than_the_least_outweighing_outweigh_nothing():
    alike = [evidence_with()] * 2
    assert outweighed([2.50, 2.40], alike, [300, 600], ALIKE) == [False, False]
    assert outweighed([2.50, 2.40], alike, [90, 199], ALIKE) == [False, False]
    assert outweighed([2.50, 2.40], alike, [90, 200], ALIKE) == [True, False]


def test_implausible_cameras_from_structure_from_motion_are_refused_as_its_failure():
    reconstruction = pycolmap.Reconstruction()
    reconstruction.add_camera_with_trivial_rig(pycolmap.Camera(
        model="SIMPLE_RADIAL", width=640, height=480, params=[500.0, 320.0, 240.0, -0.5], camera_id=1))
    for image_id in (1, 2):
        reconstruction.add_image_with_trivial_frame(
            pycolmap.Image(name=f"cam_0{image_id}.png", camera_id=1, image_id=image_id),
            pycolmap.Rigid3d(pycolmap.Rotation3d(), np.array([0.1 * image_id, 0.0, 0.0])))
    with pytest.raises(WorkfaceError, match=r"structure from motion estimated implausible cameras from the 2 of 8 "
                                            r"photos it registered, .*: camera cam_0[12]\.png: its radial distortion"):
        sparse_model(reconstruction, 8)
