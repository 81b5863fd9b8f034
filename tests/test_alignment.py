"""Alignment of as-built clouds to the plan: identity check, given transforms, automatic registration."""

import json

import numpy as np
import pytest
from plan_meshes import boxes_mesh, corner_site
from scipy.spatial.transform import Rotation

from workface.core.cameras.camera import Camera, cam_from_world_look_at
from workface.core.io.cloud_files import read_cloud
from workface.core.registration.alignment import (
    read_transform,
    require_quality,
    similarity_umeyama,
    surface_samples,
    verify_alignment,
)
from workface.core.registration.automatic import align_automatically, ambiguity_warnings, restarted_refinement
from workface.core.transforms import Similarity
from workface.errors import WorkfaceError
from workface.evaluation.scoring import centre_error


@pytest.fixture(scope="module")
def site():
    vertices, faces = corner_site()
    rng = np.random.default_rng(3)
    cloud = surface_samples(vertices, faces, spacing=0.02)
    cloud = cloud[cloud[:, 2] > -0.01] + rng.normal(0, 0.002, size=(len(cloud[cloud[:, 2] > -0.01]), 3))
    return vertices, faces, cloud


def random_similarity(rng: np.random.Generator) -> Similarity:
    axis = rng.normal(size=3)
    rotation = Rotation.from_rotvec(axis / np.linalg.norm(axis) * np.radians(rng.uniform(5, 30))).as_matrix()
    direction = rng.normal(size=3)
    translation = direction / np.linalg.norm(direction) * rng.uniform(0.1, 0.5)
    return Similarity(float(np.exp(rng.uniform(np.log(0.5), np.log(2.0)))), rotation, translation)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.extended
def test_automatic_alignment_recovers_a_perturbed_cloud(site, seed):
    vertices, faces, cloud = site
    perturbation = random_similarity(np.random.default_rng(seed))
    result = align_automatically(perturbation.apply(cloud), vertices, faces, estimate_scale=True, seed=seed)
    recovered = result.bim_from_cloud @ perturbation
    moved = np.linalg.norm(recovered.apply(cloud) - cloud, axis=1)
    assert moved.max() < 0.01
    assert recovered.rotation_angle_deg() < 0.5
    assert result.fitness > 0.95 and result.rmse < 0.005


def test_identity_is_verified_with_fitness_and_rmse(site):
    vertices, faces, cloud = site
    result = verify_alignment(cloud, vertices, faces)
    assert result.method == "identity"
    assert result.fitness > 0.99 and result.rmse == pytest.approx(0.002, rel=0.3)
    require_quality(result)


def test_open_ground_inside_an_l_shaped_plans_box_is_not_judged():
    """Photos of a corner see mostly the ground around it: inside the L's box but over no element."""
    vertices, faces = boxes_mesh(((0, 0, 0), (3, 0.2, 1.0)), ((0, 0.2, 0), (0.2, 3, 1.0)))
    walls = surface_samples(vertices, faces, spacing=0.02)
    walls = walls[walls[:, 2] > 0.01]
    grid = np.stack(np.meshgrid(np.arange(0.3, 3.0, 0.01), np.arange(0.3, 3.0, 0.01)), axis=-1).reshape(-1, 2)
    ground = np.column_stack([grid, np.zeros(len(grid))])
    assert len(ground) > len(walls)
    result = verify_alignment(np.vstack([walls, ground]), vertices, faces)
    assert result.fitness > 0.95
    require_quality(result)
    shifted = verify_alignment(np.vstack([walls + [0.3, 0.3, 0.0], ground]), vertices, faces)
    assert shifted.fitness < 0.5


def test_the_ground_at_a_lone_blocks_feet_is_not_judged():
    """One block built on open ground: the ground beside it lies up to the margin off its side faces."""
    vertices, faces = boxes_mesh(((0, 0, 0), (0.4, 0.2, 0.2)))
    block = surface_samples(vertices, faces, spacing=0.01)
    block = block[block[:, 2] > 0.001]
    grid = np.stack(np.meshgrid(np.arange(-1.0, 1.4, 0.01), np.arange(-1.0, 1.2, 0.01)), axis=-1).reshape(-1, 2)
    grid = grid[~np.all((grid >= 0) & (grid <= [0.4, 0.2]), axis=1)]
    ground = np.column_stack([grid, np.zeros(len(grid))])
    noise = np.random.default_rng(3).normal(0, 0.002, (len(block) + len(ground), 3))
    result = verify_alignment(np.vstack([block, ground]) + noise, vertices, faces)
    assert result.fitness > 0.99 and result.rmse < 0.004


def test_ground_laid_under_the_lowest_elements_is_not_judged():
    """A pose shrinking an SfM cloud packs the site's ground under the blocks, onto their undersides."""
    vertices, faces = boxes_mesh(*(((0.4 * block, 0, 0), (0.4 * block + 0.39, 0.2, 0.2)) for block in range(3)))
    rng = np.random.default_rng(4)
    blocks = surface_samples(vertices, faces, spacing=0.01)
    blocks = blocks[blocks[:, 2] > 0.001]
    blocks += rng.normal(0, 0.004, blocks.shape)
    grid = np.stack(np.meshgrid(np.arange(0.0, 1.19, 0.005), np.arange(0.0, 0.2, 0.005)), axis=-1).reshape(-1, 2)
    under = np.column_stack([grid, rng.normal(0, 0.0005, len(grid))])
    assert len(under) > len(blocks)
    alone = verify_alignment(blocks, vertices, faces)
    with_ground = verify_alignment(np.vstack([blocks, under]), vertices, faces)
    assert with_ground.n_judged == alone.n_judged
    assert with_ground.rmse == pytest.approx(alone.rmse)


def test_a_plan_no_taller_than_twice_the_fits_distance_is_judged_to_its_base():
    vertices, faces = boxes_mesh(((0, 0, 0), (2.0, 1.0, 0.08)))
    slab = surface_samples(vertices, faces, spacing=0.01)
    slab = slab[slab[:, 2] > 0.001]
    result = verify_alignment(slab, vertices, faces, max_distance=0.05)
    assert result.n_judged == len(slab)
    assert result.fitness > 0.99


@pytest.mark.slow
def test_a_registration_settled_in_the_next_basin_is_restarted_into_the_true_one(data_dir, sample_dir):
    # A 12-image tripod set of cmu_corner built through step 10 (the evaluation's physical morning set at
    # position 0): the registration kept with it lies 16 cm along a wall and 4 cm down, inside the quality gate,
    # and detection through it reports step 9. No slide reaches that far; a restart two feature voxels away does.
    from workface.jobs.run import plan_surface

    cloud = read_cloud(data_dir / "cmu_corner_tripod_k10_cloud.ply").points
    registration = json.loads((data_dir / "cmu_corner_tripod_k10_registration.json").read_text())
    centres, true_centres = np.array(registration["camera_centres"]), np.array(registration["true_camera_centres"])
    settled = Similarity.from_matrix(np.array(registration["settled_bim_from_cloud"]))
    vertices, faces = plan_surface(sample_dir / "cmu_corner.ifc")

    def camera_error(transform: Similarity) -> float:
        return centre_error(transform.apply(centres), true_centres)

    assert camera_error(settled) > 0.15
    restarted = restarted_refinement(cloud, vertices, faces, settled, ground=0.0, estimate_scale=False,
                                     camera_centres=centres)
    # Measured 1.3 cm, as the set's best registration.
    assert camera_error(restarted) < 0.02
    assert camera_error(restarted_refinement(cloud, vertices, faces, restarted, ground=0.0, estimate_scale=False,
                                             camera_centres=centres)) < 0.02


@pytest.mark.slow
def test_the_two_best_levelled_poses_are_restarted_not_only_the_winner(data_dir, sample_dir):
    # A ZED 2i tripod set of cmu_corner built through step 10 (the evaluation's physical noon set at position
    # 0): at full density (1.9 million points near the cameras) its levelled hypothesis with the right yaw,
    # 19 cm off, settles along a wall and loses to a half-turned one. With only the winner restarted the
    # registration lies 3.2 m from the truth; with that hypothesis restarted too, 7 mm. Thinned as kept here the
    # right hypothesis wins either way, so the test holds the registration and that both are restarted.
    from workface.core.io.camera_files import read_cameras
    from workface.jobs.run import plan_surface

    cloud = read_cloud(data_dir / "cmu_corner_zed_k10_cloud.ply").points
    centres = np.array([camera.centre_world for camera in read_cameras(data_dir / "cmu_corner_zed_k10_cameras.json")])
    true_centres = np.array(json.loads((data_dir / "cmu_corner_zed_k10_registration.json").read_text())
                            ["true_camera_centres"])
    vertices, faces = plan_surface(sample_dir / "cmu_corner.ifc")
    stages = []
    result = align_automatically(cloud, vertices, faces, estimate_scale=False, camera_centres=centres,
                                 progress=lambda fraction, stage: stages.append(stage))
    assert centre_error(result.bim_from_cloud.apply(centres), true_centres) < 0.02
    assert "alignment: restarting pose 2 of 2 from shifted starts" in stages


def test_a_shifted_cloud_fails_the_quality_gate(site):
    vertices, faces, cloud = site
    result = verify_alignment(cloud + [0.3, 0.2, 0.1], vertices, faces)
    with pytest.raises(WorkfaceError, match="too poor to report progress"):
        require_quality(result)


def test_cloudcompare_transformation_matrix_text_is_read(tmp_path):
    rotation = Rotation.from_euler("z", 20, degrees=True).as_matrix()
    matrix = np.eye(4)
    matrix[:3, :3] = 1.5 * rotation
    matrix[:3, 3] = [1.0, -2.0, 0.5]
    text = "Timestamp: 2024\ntransformation matrix:\n" + "\n".join(" ".join(f"{v:.12f}" for v in row) for row in matrix)
    (tmp_path / "t.txt").write_text(text + "\n")
    transform = read_transform(tmp_path / "t.txt")
    assert transform.scale == pytest.approx(1.5)
    np.testing.assert_allclose(transform.matrix, matrix, atol=1e-9)
    (tmp_path / "t.json").write_text(json.dumps({"matrix": matrix.tolist()}))
    np.testing.assert_allclose(read_transform(tmp_path / "t.json").matrix, matrix, atol=1e-12)


@pytest.mark.parametrize("content", ["transformation matrix:\n1 0 0\n0 1 0", '{"matrix": [[1, 0], [0, 1]]}',
                                     "transformation matrix:\n-1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1"])
def test_bad_transform_files_are_refused(tmp_path, content):
    (tmp_path / "bad.txt").write_text(content)
    with pytest.raises(WorkfaceError):
        read_transform(tmp_path / "bad.txt")


def test_umeyama_recovers_a_similarity_exactly():
    rng = np.random.default_rng(5)
    truth = random_similarity(rng)
    source = rng.normal(size=(20, 3))
    estimate = similarity_umeyama(source, truth.apply(source))
    np.testing.assert_allclose(estimate.matrix, truth.matrix, atol=1e-10)


def test_similarity_moves_cameras_with_the_scene():
    rng = np.random.default_rng(8)
    transform = random_similarity(rng)
    camera = Camera("a.png", "PINHOLE", 640, 480, [500, 500, 320, 240],
                    cam_from_world_look_at(np.array([1.0, -3.0, 1.5]), np.zeros(3)))
    points = rng.uniform(-0.5, 0.5, size=(10, 3))
    moved = camera.in_frame(transform)
    np.testing.assert_allclose(moved.project(transform.apply(points))[0], camera.project(points)[0], atol=1e-8)
    np.testing.assert_allclose(moved.centre_world, transform.apply(camera.centre_world[None])[0], atol=1e-9)


@pytest.mark.extended
def test_a_metric_cloud_reaching_the_horizon_is_registered_on_what_its_cameras_saw():
    vertices, faces = corner_site()
    rng = np.random.default_rng(3)
    site_points = surface_samples(vertices, faces, spacing=0.02)
    site_points = site_points[site_points[:, 2] > -0.01]
    # A photographed site: ground out to 30 m and buildings 15-25 m away, far more of them than of the plan.
    ground = np.column_stack([rng.uniform(-30, 30, size=(200_000, 2)), np.zeros(200_000)])
    ground = ground[(np.abs(ground[:, 0] - 2.0) > 2.5) | (np.abs(ground[:, 1] - 1.5) > 2.0)]
    buildings = [surface_samples(*boxes_mesh(((x, y, 0), (x + 4, y + 6, 5))), spacing=0.05)
                 for x, y in ((12, 8), (-10, 15), (20, -12))]
    cloud = np.vstack([site_points, ground, *buildings])
    cloud += rng.normal(0, 0.002, size=cloud.shape)
    camera_centres = np.array([[2.0, -2.5, 1.6], [2.5, -2.5, 1.6], [3.0, -2.4, 1.7]])
    seed_rng = np.random.default_rng(2)
    perturbation = Similarity(1.0, Rotation.from_rotvec(seed_rng.normal(size=3) * 0.3).as_matrix(),
                              seed_rng.normal(size=3) * 0.5)
    result = align_automatically(perturbation.apply(cloud), vertices, faces, estimate_scale=False, seed=2,
                                 camera_centres=perturbation.apply(camera_centres))
    recovered = result.bim_from_cloud @ perturbation
    assert recovered.scale == pytest.approx(1.0, abs=1e-9)
    assert np.linalg.norm(recovered.apply(site_points) - site_points, axis=1).max() < 0.01
    assert recovered.rotation_angle_deg() < 0.5


def test_camera_centres_are_refused_for_a_cloud_of_unknown_scale(site):
    vertices, faces, cloud = site
    with pytest.raises(WorkfaceError, match="metric cloud only"):
        align_automatically(cloud, vertices, faces, estimate_scale=True, camera_centres=np.zeros((1, 3)))


def _turned(angle_deg: float) -> Similarity:
    return Similarity(1.0, Rotation.from_euler("z", angle_deg, degrees=True).as_matrix(), np.zeros(3))


def test_a_pose_turned_half_way_round_that_fits_almost_as_well_makes_the_alignment_ambiguous():
    warnings = ambiguity_warnings([(_turned(0.0), 1.0), (_turned(180.0), 0.95)])
    assert len(warnings) == 1
    assert "ambiguous: one 180 degrees away" in warnings[0] and "score 0.95 of the best" in warnings[0]


def test_a_turned_pose_that_fits_clearly_worse_is_no_ambiguity():
    assert ambiguity_warnings([(_turned(0.0), 1.0), (_turned(180.0), 0.85)]) == ()


def test_poses_a_few_degrees_or_only_a_shift_from_the_best_are_no_ambiguity():
    shifted = Similarity(1.0, np.eye(3), np.array([0.5, 0.0, 0.0]))
    assert ambiguity_warnings([(_turned(0.0), 1.0), (_turned(5.0), 0.99), (shifted, 0.98)]) == ()
