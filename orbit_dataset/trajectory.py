"""The :class:`Trajectory` container: a timed sequence of ``world_from_camera``
poses, validated on construction (part of :mod:`orbit_dataset.trajectory_io`).

Conventions (declared in :mod:`orbit_dataset.conventions`): poses are
``world_from_camera`` 4x4 matrices in metres; timestamps are seconds (float64);
quaternions are (x, y, z, w). Formats without timestamps number poses by frame
index (see :mod:`orbit_dataset.trajectory_readers`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from .conventions import REFLECTION_ADVICE
from .errors import ConventionError, InvalidInputError
from .rotations import check_pose, pose_from_quaternion_translation

PathLike = str | os.PathLike


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A timed sequence of camera poses.

    Attributes:
        timestamps: (N,) float64 seconds, finite and non-decreasing (duplicates
            are allowed: real estimates contain them). For formats without time
            these are frame indices or ``index / fps`` (see :mod:`orbit_dataset.trajectory_readers`).
        poses: (N, 4, 4) float64 ``world_from_camera`` rigid transforms, metres.
        name: free text (file name, method), used in messages only.

    The arrays are copied and made read-only. ``N = 0`` is allowed (a method
    that wrote an empty file); metrics need N >= 2.

    Raises:
        ConventionError: a pose is not finite, not rigid (rotation block not
            orthonormal within ``rotations.ORTHONORMAL_TOL``, or det -1), or has
            a wrong last row; the message gives the first bad index.
        InvalidInputError: wrong shapes, or timestamps not finite / decreasing.
    """

    timestamps: np.ndarray
    poses: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        label = f" of trajectory {self.name!r}" if self.name else ""
        poses = np.array(self.poses, dtype=np.float64)
        if poses.ndim != 3 or poses.shape[1:] != (4, 4):
            raise InvalidInputError(f"poses{label} must have shape (N, 4, 4); got {poses.shape}")
        stamps = np.array(self.timestamps, dtype=np.float64).reshape(-1) if np.ndim(self.timestamps) else None
        if stamps is None or stamps.shape != (len(poses),):
            raise InvalidInputError(
                f"timestamps{label} must have shape ({len(poses)},) to match the poses; "
                f"got {np.shape(self.timestamps)}"
            )
        bad = ~np.isfinite(stamps)
        if bad.any():
            raise InvalidInputError(f"timestamp{label} at index {int(np.argmax(bad))} is {_show(stamps[bad][0])}; "
                                    "timestamps must be finite seconds")
        if len(stamps) > 1 and np.any(np.diff(stamps) < 0):
            i = int(np.argmax(np.diff(stamps) < 0))
            raise InvalidInputError(
                f"timestamps{label} must be non-decreasing; index {i + 1} ({_show(stamps[i + 1])}) comes "
                f"after {_show(stamps[i])}. Sort the poses by time first"
            )
        _check_poses(poses, f"pose{label}")
        poses.flags.writeable = False
        stamps.flags.writeable = False
        object.__setattr__(self, "poses", poses)
        object.__setattr__(self, "timestamps", stamps)

    @classmethod
    def _trusted(cls, timestamps: np.ndarray, poses: np.ndarray, name: str = "") -> "Trajectory":
        """Build without validation, from arrays derived from validated ones."""
        obj = object.__new__(cls)
        timestamps = np.asarray(timestamps, dtype=np.float64)
        poses = np.asarray(poses, dtype=np.float64)
        object.__setattr__(obj, "timestamps", timestamps)
        object.__setattr__(obj, "poses", poses)
        object.__setattr__(obj, "name", name)
        return obj

    @classmethod
    def from_positions_quaternions(cls, timestamps, positions, quaternions_xyzw, name: str = "") -> "Trajectory":
        """Build from (N,) times, (N, 3) camera centres and (N, 4) quaternions (x, y, z, w).

        Quaternions of any non-zero length are normalised; they describe the
        rotation block of ``world_from_camera``.
        """
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        quats = np.asarray(quaternions_xyzw, dtype=np.float64).reshape(-1, 4)
        if len(positions) == 0:
            return cls(np.zeros(0), np.zeros((0, 4, 4)), name)
        return cls(timestamps, pose_from_quaternion_translation(quats, positions), name)

    def __len__(self) -> int:
        return len(self.poses)

    @property
    def positions(self) -> np.ndarray:
        """(N, 3) camera centres in the world, metres (the translation column)."""
        return self.poses[:, :3, 3]

    @property
    def rotations(self) -> np.ndarray:
        """(N, 3, 3) ``world_from_camera`` rotation blocks."""
        return self.poses[:, :3, :3]

    def subset(self, indices) -> "Trajectory":
        """The poses at ``indices`` (int array or boolean mask), in that order."""
        idx = np.asarray(indices)
        stamps = self.timestamps[idx]
        if len(stamps) > 1 and np.any(np.diff(stamps) < 0):
            raise InvalidInputError("subset indices must keep the timestamps non-decreasing")
        return Trajectory._trusted(stamps, self.poses[idx], self.name)

    def with_timestamps(self, timestamps) -> "Trajectory":
        """The same poses with new (N,) timestamps (e.g. frame index -> seconds)."""
        return Trajectory(timestamps, self.poses, self.name)


def _check_poses(poses: np.ndarray, label: str) -> None:
    """check_pose on a stack, with the index of the first offender in the message."""
    if len(poses) == 0:
        return
    finite = np.isfinite(poses).all(axis=(1, 2))
    if not finite.all():
        i = int(np.argmin(finite))
        raise ConventionError(
            f"{label} at index {i} contains NaN or inf; drop those rows "
            "(readers: nonfinite='drop') so that the frame counts as dropped"
        )
    try:
        check_pose(poses, name=label)
    except ConventionError as exc:
        r = poses[:, :3, :3]
        err = np.abs(np.swapaxes(r, 1, 2) @ r - np.eye(3)).max(axis=(1, 2))
        det_err = np.abs(np.linalg.det(r) - 1.0)
        row_err = np.abs(poses[:, 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
        worst = int(np.argmax(np.maximum(np.maximum(err, det_err), row_err)))
        det = float(np.linalg.det(r[worst]))
        if det < 0:
            raise ConventionError(f"{label} at index {worst} has a rotation block with determinant {det:.3g} < 0: "
                                  f"{REFLECTION_ADVICE}") from None
        raise ConventionError(f"{exc} (first bad pose: index {worst})") from None


def _show(value) -> str:
    """``repr`` of a value for a message, with numpy scalars shown as plain Python numbers
    (``1305031128.690449``, not ``np.float64(1305031128.690449)``)."""
    return repr(value.item() if isinstance(value, np.generic) else value)
