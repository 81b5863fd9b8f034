"""Point cloud files: PLY, PCD, XYZ, LAS, LAZ and E57 in; atomic PLY (and PCD, XYZ) out."""

import laspy
import numpy as np
import open3d as o3d
import pytest

from workface.core.io.cloud_files import PointCloud, read_cloud, write_cloud
from workface.errors import WorkfaceError


@pytest.fixture
def cloud() -> PointCloud:
    rng = np.random.default_rng(3)
    normals = rng.normal(size=(200, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    # Far from the origin, as site coordinates are: float32 would lose millimetres here.
    return PointCloud(rng.uniform(0, 10, (200, 3)) + [512_000.0, 4_300_000.0, 120.0],
                      rng.uniform(0, 1, (200, 3)), normals)


def test_ply_round_trip_keeps_float64_coordinates_colours_and_normals(tmp_path, cloud):
    path = write_cloud(tmp_path / "cloud.ply", cloud)
    back = read_cloud(path)
    np.testing.assert_array_equal(back.points, cloud.points)
    np.testing.assert_allclose(back.colors, cloud.colors, atol=0.5 / 255 + 1e-9)
    np.testing.assert_allclose(back.normals, cloud.normals, atol=1e-6)


def test_written_ply_is_read_by_open3d_itself(tmp_path, cloud):
    geometry = o3d.io.read_point_cloud(str(write_cloud(tmp_path / "cloud.ply", cloud)))
    np.testing.assert_array_equal(np.asarray(geometry.points), cloud.points)
    assert geometry.has_colors() and geometry.has_normals()


@pytest.mark.parametrize("suffix", [".xyz", ".xyzrgb", ".pcd"])
def test_other_open3d_formats_round_trip(tmp_path, cloud, suffix):
    near_origin = PointCloud(cloud.points - cloud.points.min(axis=0), cloud.colors)
    back = read_cloud(write_cloud(tmp_path / f"cloud{suffix}", near_origin))
    np.testing.assert_allclose(back.points, near_origin.points, atol=1e-5)
    if suffix != ".xyz":
        np.testing.assert_allclose(back.colors, near_origin.colors, atol=1 / 255)


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_las_and_laz_give_scaled_coordinates_and_unit_colours(tmp_path, cloud, suffix):
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = [0.001, 0.001, 0.001]
    header.offsets = cloud.points.min(axis=0).round()
    las = laspy.LasData(header)
    las.x, las.y, las.z = cloud.points.T
    red, green, blue = (cloud.colors * 65535).astype(np.uint16).T
    las.red, las.green, las.blue = red, green, blue
    las.write(str(tmp_path / f"cloud{suffix}"))

    back = read_cloud(tmp_path / f"cloud{suffix}")
    np.testing.assert_allclose(back.points, cloud.points, atol=0.0006)
    np.testing.assert_allclose(back.colors, cloud.colors, atol=1 / 65535 + 1e-9)


def test_transform_moves_points_and_only_rotates_normals(tmp_path, cloud):
    angle = np.pi / 3
    rotation = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    transform = np.eye(4)
    transform[:3, :3] = 2.0 * rotation
    transform[:3, 3] = [1.0, -2.0, 3.0]
    back = read_cloud(write_cloud(tmp_path / "cloud.ply", cloud), transform=transform)
    np.testing.assert_allclose(back.points, 2.0 * cloud.points @ rotation.T + [1.0, -2.0, 3.0])
    np.testing.assert_allclose(back.normals, cloud.normals @ rotation.T, atol=1e-6)


def test_a_file_that_declares_no_points_reads_as_an_empty_cloud(tmp_path):
    back = read_cloud(write_cloud(tmp_path / "empty.ply", PointCloud(np.empty((0, 3)))))
    assert back.points.shape == (0, 3)


def write_e57_scans(path, scans) -> None:
    """Write E57 scans ``(local points, uint8 colours or None, rotation quaternion wxyz, translation)`` with pye57."""
    import pye57

    with pye57.E57(str(path), mode="w") as e57:
        for points, colors, rotation, translation in scans:
            data = dict(zip(("cartesianX", "cartesianY", "cartesianZ"), points.T))
            if colors is not None:
                data.update(zip(("colorRed", "colorGreen", "colorBlue"), colors.T))
            e57.write_scan_raw(data, rotation=rotation, translation=translation)


def test_e57_scans_are_read_in_the_file_frame_with_their_poses_and_colours(tmp_path):
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(4)
    # pye57 writes single-precision coordinates, so the points are scanner-local and the pose carries the site offset.
    local = rng.uniform(-10, 10, (300, 3))
    colors = rng.integers(0, 256, (300, 3)).astype(np.uint8)
    poses = [Rotation.from_euler("zyx", [30, 5, -3], degrees=True), Rotation.from_euler("z", -70, degrees=True)]
    offsets = [np.array([512_000.0, 4_300_000.0, 120.0]), np.array([512_004.5, 4_300_001.0, 120.2])]
    write_e57_scans(tmp_path / "scans.e57", [(local[:200], colors[:200], _wxyz(poses[0]), offsets[0]),
                                             (local[200:], colors[200:], _wxyz(poses[1]), offsets[1])])
    back = read_cloud(tmp_path / "scans.e57")
    expected = np.vstack([poses[0].apply(local[:200]) + offsets[0], poses[1].apply(local[200:]) + offsets[1]])
    np.testing.assert_allclose(back.points, expected, atol=1e-5)
    np.testing.assert_allclose(back.colors, colors / 255.0, atol=1e-12)


def test_e57_colours_are_dropped_when_a_scan_has_none(tmp_path):
    rng = np.random.default_rng(5)
    local = rng.uniform(-2, 2, (50, 3))
    identity = np.array([1.0, 0.0, 0.0, 0.0])
    colours = rng.integers(0, 256, (50, 3)).astype(np.uint8)
    write_e57_scans(tmp_path / "mixed.e57", [(local, colours, identity, np.zeros(3)),
                                             (local, None, identity, np.array([0.0, 0.0, 1.0]))])
    back = read_cloud(tmp_path / "mixed.e57")
    assert back.colors is None
    np.testing.assert_allclose(back.points, np.vstack([local, local + [0, 0, 1]]), atol=1e-6)


def _wxyz(rotation) -> np.ndarray:
    """E57 stores a pose's rotation as a (w, x, y, z) quaternion; scipy's is (x, y, z, w)."""
    x, y, z, w = rotation.as_quat()
    return np.array([w, x, y, z])


@pytest.mark.parametrize("suffix", [".ply", ".pcd", ".las", ".e57"])
def test_a_corrupt_file_is_a_clear_error(tmp_path, suffix):
    path = tmp_path / f"broken{suffix}"
    path.write_text("this is not a point cloud\n")
    with pytest.raises(WorkfaceError, match="broken"):
        read_cloud(path)


def test_missing_file_and_unknown_format_are_clear_errors(tmp_path):
    with pytest.raises(WorkfaceError, match="not found"):
        read_cloud(tmp_path / "absent.ply")
    (tmp_path / "cloud.obj").write_text("v 0 0 0\n")
    with pytest.raises(WorkfaceError, match="unsupported point cloud format .obj"):
        read_cloud(tmp_path / "cloud.obj")


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, cloud):
    target = write_cloud(tmp_path / "cloud.pcd", cloud)
    before = target.read_bytes()
    with pytest.raises(WorkfaceError, match="empty cloud"):
        write_cloud(target, PointCloud(np.empty((0, 3))))
    assert target.read_bytes() == before
    assert sorted(path.name for path in tmp_path.iterdir()) == ["cloud.pcd"]


def test_writing_where_no_folder_can_be_made_is_a_clear_error(tmp_path, cloud):
    (tmp_path / "a_file").write_text("")
    with pytest.raises(WorkfaceError, match="cannot write"):
        write_cloud(tmp_path / "a_file" / "cloud.ply", cloud)


def ply_bytes(points, file_format="binary_little_endian", declared=None, extra_header=""):
    """A PLY file of ``points`` (float32 x, y, z) declaring ``declared`` vertices."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    count = len(points) if declared is None else declared
    header = (f"ply\nformat {file_format} 1.0\n{extra_header}element vertex {count}\n"
              "property float x\nproperty float y\nproperty float z\nend_header\n").encode()
    if file_format == "ascii":
        return header + "".join(f"{x} {y} {z}\n" for x, y, z in points).encode()
    order = "<" if file_format == "binary_little_endian" else ">"
    return header + points.astype(order + "f4").tobytes()


@pytest.mark.parametrize("file_format", ["ascii", "binary_little_endian", "binary_big_endian"])
def test_ply_files_of_every_encoding_read_alike(tmp_path, file_format):
    points = np.random.default_rng(0).uniform(-5.0, 5.0, (50, 3)).astype(np.float32)
    path = tmp_path / "cloud.ply"
    path.write_bytes(ply_bytes(points, file_format))
    np.testing.assert_allclose(read_cloud(path).points, points, rtol=1e-6)


def test_a_truncated_ply_is_refused_with_the_counts(tmp_path):
    path = tmp_path / "cut.ply"
    data = ply_bytes(np.ones((1000, 3)))
    path.write_bytes(data[:len(data) // 2])
    with pytest.raises(WorkfaceError, match="truncated: its header declares 1000 points, it holds 4"):
        read_cloud(path)


def test_a_ply_declaring_billions_of_points_is_refused_before_reading_them(tmp_path):
    path = tmp_path / "huge.ply"
    path.write_bytes(ply_bytes(np.ones((10, 3)), declared=99999999999))
    with pytest.raises(WorkfaceError, match="declares 99999999999 points, it holds 10"):
        read_cloud(path)


@pytest.mark.parametrize("value", [np.inf, np.nan, 1e30])
def test_a_ply_with_impossible_coordinates_is_refused(tmp_path, value):
    points = np.ones((20, 3))
    points[3, 1] = value
    path = tmp_path / "bad.ply"
    path.write_bytes(ply_bytes(points))
    with pytest.raises(WorkfaceError, match="1 of 20 points"):
        read_cloud(path)


def test_random_bytes_after_a_valid_ply_header_are_refused(tmp_path):
    path = tmp_path / "noise.ply"
    header = ply_bytes(np.zeros((0, 3)), declared=5000)
    path.write_bytes(header + np.random.default_rng(1).bytes(5000 * 12))
    with pytest.raises(WorkfaceError, match="a corrupt file"):
        read_cloud(path)


def test_a_mesh_ply_gives_its_vertices(tmp_path):
    path = tmp_path / "mesh.ply"
    header = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\n"
              "property uchar red\nproperty uchar green\nproperty uchar blue\n"
              "element face 1\nproperty list uchar int vertex_indices\nend_header\n")
    path.write_text(header + "0 0 0 255 0 0\n1 0 0 0 255 0\n0 1 0 0 0 255\n3 0 1 2\n")
    cloud = read_cloud(path)
    np.testing.assert_array_equal(cloud.points, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    np.testing.assert_array_equal(cloud.colors, np.eye(3))


def test_a_file_that_is_no_ply_is_refused(tmp_path):
    path = tmp_path / "photo.ply"
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(100))
    with pytest.raises(WorkfaceError, match="not a PLY file"):
        read_cloud(path)
