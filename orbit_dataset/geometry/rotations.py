"""Rotations and rigid poses (pure numpy/scipy).

Conventions (declared in :mod:`orbit_dataset.conventions`):
    * yaw, pitch, roll in degrees; ``rig_from_view = Ry(yaw) @ Rx(pitch) @ Rz(roll)``,
      the intrinsic sequence ``"YXZ"``; yaw > 0 turns right, pitch > 0 looks up,
      roll > 0 turns the camera clockwise seen from behind.
    * quaternions scalar-last ``(x, y, z, w)`` with ``w >= 0``.
    * poses are 4x4 ``a_from_b`` matrices, ``x_a = a_from_b @ x_b``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from orbit_dataset.conventions import EULER_SEQUENCE
from orbit_dataset.errors import ConventionError

#: Tolerance on ``|R^T R - I|`` and ``|det R - 1|`` for a matrix to count as a rotation.
ORTHONORMAL_TOL = 1e-6


def rotation_from_ypr(yaw, pitch, roll) -> np.ndarray:
    """Rotation matrices ``Ry(yaw) @ Rx(pitch) @ Rz(roll)`` from angles in degrees.

    Args:
        yaw, pitch, roll: scalars or arrays of one broadcastable shape (...), degrees.

    Returns:
        (..., 3, 3) float64 rotation matrices (``rig_from_view`` for a view).
    """
    yaw, pitch, roll = np.broadcast_arrays(
        np.asarray(yaw, dtype=np.float64),
        np.asarray(pitch, dtype=np.float64),
        np.asarray(roll, dtype=np.float64),
    )
    shape = yaw.shape
    angles = np.stack([yaw.ravel(), pitch.ravel(), roll.ravel()], axis=-1)
    if not np.all(np.isfinite(angles)):
        raise ConventionError("yaw/pitch/roll must be finite numbers (degrees); got NaN or inf")
    mats = Rotation.from_euler(EULER_SEQUENCE, angles, degrees=True).as_matrix()
    return mats.reshape(*shape, 3, 3)


def ypr_from_rotation(rotation: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rotation_from_ypr`.

    Args:
        rotation: (..., 3, 3) rotation matrices.

    Returns:
        (..., 3) array of (yaw, pitch, roll) in degrees, yaw and roll in
        (-180, 180], pitch in [-90, 90]. At pitch = +-90 (gimbal lock) roll is
        set to 0 and the whole turn about the vertical goes into yaw.
    """
    rotation = check_rotation(rotation)
    shape = rotation.shape[:-2]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # scipy's gimbal-lock warning
        ypr = Rotation.from_matrix(rotation.reshape(-1, 3, 3)).as_euler(EULER_SEQUENCE, degrees=True)
    return ypr.reshape(*shape, 3)


@dataclass(frozen=True)
class PoseDefect:
    """Why a matrix of a stack is not a rotation / rigid pose (:func:`rigid_defect`).

    Attributes:
        index: position of the first offending matrix in the flattened stack.
        problem: ``"nonfinite"``, ``"last_row"`` (a 4x4 pose whose last row is not
            (0, 0, 0, 1)), ``"reflection"`` (det < 0) or ``"not_orthonormal"``.
        orthonormal_error: max |R^T R - I| of that matrix's 3x3 block (nan if not finite).
        det: det R of that block.
    """

    index: int
    problem: str
    orthonormal_error: float
    det: float

    def describe(self, tol: float = ORTHONORMAL_TOL) -> str:
        """The defect in words (no advice: callers add the fix that fits their context)."""
        if self.problem == "nonfinite":
            return "contains NaN or inf"
        if self.problem == "last_row":
            return "must have last row (0, 0, 0, 1)"
        return (f"is not a rotation matrix (max |R^T R - I| = {self.orthonormal_error:.2e}, "
                f"max |det R - 1| = {abs(self.det - 1.0):.2e}, tolerance {tol:.0e})")


def rigid_defect(matrices, tol: float = ORTHONORMAL_TOL) -> PoseDefect | None:
    """The one validity rule of rotations and rigid poses in this package.

    Args:
        matrices: (..., 3, 3) rotations or (..., 4, 4) poses ``[R | t; 0 0 0 1]``.
        tol: largest accepted |R^T R - I|, |det R - 1| and (poses) last-row deviation.

    Returns:
        None when every matrix is finite, (poses) has last row (0, 0, 0, 1) and a rotation
        block R with R^T R = I and det R = 1 within ``tol``; else the first defect (in
        C order of the leading axes). Shapes are the caller's to check.
    """
    m = np.asarray(matrices, dtype=np.float64)
    n = m.shape[-1]
    flat = m.reshape(-1, n, n)
    finite = np.isfinite(flat).all(axis=(1, 2))
    r = np.where(finite[:, None, None], flat[:, :3, :3], np.eye(3))
    err = np.abs(np.swapaxes(r, 1, 2) @ r - np.eye(3)).max(axis=(1, 2), initial=0.0)
    det = np.linalg.det(r) if len(r) else np.zeros(0)
    row = (np.abs(flat[:, 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1) if n == 4
           else np.zeros(len(flat)))
    problems = [(~finite, "nonfinite"), (finite & (row > tol), "last_row"), (finite & (det < 0), "reflection"),
                (finite & ((err > tol) | (np.abs(det - 1.0) > tol)), "not_orthonormal")]
    first = None
    for bad, name in problems:
        if bad.any():
            k = int(np.argmax(bad))
            if first is None or k < first[0]:
                first = (k, name)
    if first is None:
        return None
    k, name = first
    return PoseDefect(k, name, float(err[k]) if finite[k] else float("nan"), float(det[k]) if finite[k] else float("nan"))


def check_rotation(rotation, name: str = "rotation", tol: float = ORTHONORMAL_TOL) -> np.ndarray:
    """Return ``rotation`` as float64 (..., 3, 3) after checking it is a proper rotation
    (:func:`rigid_defect`).

    Raises:
        ConventionError: wrong shape, non-finite entries, not orthonormal, or a
            reflection (det = -1). The message names ``name``.
    """
    r = np.asarray(rotation, dtype=np.float64)
    if r.ndim < 2 or r.shape[-2:] != (3, 3):
        raise ConventionError(f"{name} must have shape (..., 3, 3); got {r.shape}")
    defect = rigid_defect(r, tol)
    if defect is not None:
        advice = "" if defect.problem == "nonfinite" else (
            "; orthonormalise it (e.g. orbit_dataset.geometry.rotations.nearest_rotation) first")
        raise ConventionError(f"{name} {defect.describe(tol)}{advice}")
    return r


def nearest_rotation(matrix: np.ndarray) -> np.ndarray:
    """Project (..., 3, 3) matrices onto SO(3) (closest rotation in Frobenius norm, via SVD)."""
    m = np.asarray(matrix, dtype=np.float64)
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    u = u.copy()
    u[..., :, -1] *= d[..., None]
    return u @ vt


def quaternion_from_rotation(rotation: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations -> (..., 4) unit quaternions (x, y, z, w) with w >= 0."""
    r = check_rotation(rotation)
    q = Rotation.from_matrix(r.reshape(-1, 3, 3)).as_quat()  # scipy: scalar-last
    q = np.where(q[:, 3:4] < 0, -q, q)
    return q.reshape(*r.shape[:-2], 4)


def rotation_from_quaternion(quaternion: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (x, y, z, w), any norm > 0 -> (..., 3, 3) rotations."""
    q = np.asarray(quaternion, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ConventionError(f"quaternions must have shape (..., 4) in (x, y, z, w) order; got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ConventionError("quaternion contains NaN or inf")
    norms = np.linalg.norm(q, axis=-1)
    if np.any(norms < 1e-12):
        raise ConventionError("quaternion of zero length cannot be a rotation")
    return Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(*q.shape[:-1], 3, 3)


def rotation_angle(rotation: np.ndarray) -> np.ndarray:
    """Geodesic angle in radians of (..., 3, 3) rotations, acos((tr R - 1) / 2) clamped to [-1, 1]."""
    r = np.asarray(rotation, dtype=np.float64)
    cos = (np.trace(r, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(cos, -1.0, 1.0))


def make_pose(rotation: np.ndarray, translation=None) -> np.ndarray:
    """Stack (..., 3, 3) rotations and (..., 3) translations into (..., 4, 4) poses."""
    r = check_rotation(rotation)
    t = np.zeros(r.shape[:-1]) if translation is None else np.asarray(translation, dtype=np.float64)
    if t.shape != r.shape[:-1]:
        raise ConventionError(f"translation must have shape {r.shape[:-1]}; got {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ConventionError("translation contains NaN or inf")
    pose = np.zeros(r.shape[:-2] + (4, 4))
    pose[..., :3, :3] = r
    pose[..., :3, 3] = t
    pose[..., 3, 3] = 1.0
    return pose


def check_pose(pose, name: str = "pose") -> np.ndarray:
    """Return ``pose`` as float64 (..., 4, 4) after checking it is a rigid transform
    (:func:`rigid_defect`). Raises ConventionError naming ``name``."""
    p = np.asarray(pose, dtype=np.float64)
    if p.ndim < 2 or p.shape[-2:] != (4, 4):
        raise ConventionError(f"{name} must have shape (..., 4, 4); got {p.shape}")
    defect = rigid_defect(p)
    if defect is not None:
        what = name if defect.problem in ("nonfinite", "last_row") else f"rotation part of {name}"
        advice = "" if defect.problem in ("nonfinite", "last_row") else (
            "; orthonormalise it (e.g. orbit_dataset.geometry.rotations.nearest_rotation) first")
        raise ConventionError(f"{what} {defect.describe()}{advice}")
    return p


def invert_pose(pose: np.ndarray) -> np.ndarray:
    """Invert (..., 4, 4) rigid transforms exactly: ``b_from_a = invert_pose(a_from_b)``."""
    p = check_pose(pose)
    r_t = np.swapaxes(p[..., :3, :3], -1, -2)
    out = np.zeros_like(p)
    out[..., :3, :3] = r_t
    out[..., :3, 3] = -(r_t @ p[..., :3, 3, None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def pose_from_quaternion_translation(quaternion: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (x, y, z, w) and (..., 3) translations -> (..., 4, 4) poses."""
    return make_pose(rotation_from_quaternion(quaternion), translation)


def quaternion_translation_from_pose(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 4, 4) poses -> ((..., 4) quaternions (x, y, z, w), (..., 3) translations)."""
    p = check_pose(pose)
    return quaternion_from_rotation(p[..., :3, :3]), p[..., :3, 3].copy()


def random_rotations(n: int, seed: int = 0) -> np.ndarray:
    """(n, 3, 3) rotations drawn uniformly from SO(3) (for tests and examples)."""
    return Rotation.random(n, random_state=np.random.default_rng(seed)).as_matrix()
