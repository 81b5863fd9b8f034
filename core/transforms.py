"""Transforms between frames: rigid (:class:`Rigid3`) and similarity (:class:`Similarity`).

A transform is named for the frames it joins, ``a_from_b``, and maps coordinates in ``b`` to
coordinates in ``a``. ``@`` composes them reading right to left, so ``a_from_c = a_from_b @ b_from_c``
applies ``b_from_c`` first. A rigid transform maps ``x_a = rotation @ x_b + translation``; a similarity
maps ``x_a = scale * rotation @ x_b + translation``, and its 4 x 4 matrix is
``[[scale * rotation, translation], [0, 0, 0, 1]]``.
"""

from dataclasses import dataclass

import numpy as np

from workface.errors import WorkfaceError


@dataclass(frozen=True)
class Rigid3:
    """``x_target = rotation @ x_source + translation``.

    Attributes
    ----------
    rotation : (3, 3) float64
    translation : (3,) float64
    """

    rotation: np.ndarray
    translation: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "rotation", np.asarray(self.rotation, dtype=np.float64).reshape(3, 3))
        object.__setattr__(self, "translation", np.asarray(self.translation, dtype=np.float64).reshape(3))

    @classmethod
    def identity(cls) -> "Rigid3":
        return cls(np.eye(3), np.zeros(3))

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) float64 homogeneous matrix."""
        matrix = np.eye(4)
        matrix[:3, :3] = self.rotation
        matrix[:3, 3] = self.translation
        return matrix

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Transform ``(n, 3)`` points, returns ``(n, 3) float64``."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return points @ self.rotation.T + self.translation

    def inverse(self) -> "Rigid3":
        """``b_from_a`` of this ``a_from_b``."""
        rotation = self.rotation.T
        return Rigid3(rotation, -rotation @ self.translation)

    def __matmul__(self, first: "Rigid3") -> "Rigid3":
        """The rigid transform applying ``first``, then ``self``."""
        if not isinstance(first, Rigid3):
            return NotImplemented
        return Rigid3(self.rotation @ first.rotation, self.rotation @ first.translation + self.translation)


@dataclass(frozen=True)
class Similarity:
    """``x_target = scale * rotation @ x_source + translation``.

    Attributes
    ----------
    scale : float
    rotation : (3, 3) float64
    translation : (3,) float64
    """

    scale: float
    rotation: np.ndarray
    translation: np.ndarray

    @classmethod
    def identity(cls) -> "Similarity":
        return cls(1.0, np.eye(3), np.zeros(3))

    @classmethod
    def from_matrix(cls, matrix: np.ndarray) -> "Similarity":
        """Decompose a ``(4, 4)`` (or ``(3, 4)``) similarity matrix; raises WorkfaceError if it is not one."""
        matrix = np.asarray(matrix, dtype=np.float64)
        if matrix.shape not in ((4, 4), (3, 4)) or not np.all(np.isfinite(matrix)):
            raise WorkfaceError(f"a transform must be a finite 4 x 4 matrix, got shape {matrix.shape}")
        if matrix.shape == (4, 4) and not np.allclose(matrix[3], [0, 0, 0, 1], atol=1e-9):
            raise WorkfaceError("the transform's last row must be 0 0 0 1 (no projective part)")
        linear = matrix[:3, :3]
        determinant = np.linalg.det(linear)
        if determinant <= 0:
            raise WorkfaceError("the transform mirrors or flattens space (determinant <= 0)")
        scale = float(np.cbrt(determinant))
        rotation = linear / scale
        if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-4):
            raise WorkfaceError("the transform is not a similarity (rotation, uniform scale, translation)")
        u, _, vt = np.linalg.svd(rotation)
        return cls(scale, u @ vt, matrix[:3, 3].copy())

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) float64 homogeneous matrix."""
        matrix = np.eye(4)
        matrix[:3, :3] = self.scale * self.rotation
        matrix[:3, 3] = self.translation
        return matrix

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Transform ``(n, 3)`` points, returns ``(n, 3) float64``."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return self.scale * points @ self.rotation.T + self.translation

    def inverse(self) -> "Similarity":
        """``b_from_a`` of this ``a_from_b``."""
        rotation = self.rotation.T
        return Similarity(1.0 / self.scale, rotation, -(rotation @ self.translation) / self.scale)

    def __matmul__(self, first: "Similarity") -> "Similarity":
        """The similarity applying ``first``, then ``self``."""
        if not isinstance(first, Similarity):
            return NotImplemented
        return Similarity(self.scale * first.scale, self.rotation @ first.rotation,
                          self.scale * self.rotation @ first.translation + self.translation)

    def rotation_angle_deg(self) -> float:
        """Angle of the rotation part, degrees."""
        cosine = np.clip((np.trace(self.rotation) - 1.0) / 2.0, -1.0, 1.0)
        return float(np.degrees(np.arccos(cosine)))
