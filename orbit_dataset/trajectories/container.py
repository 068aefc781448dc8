"""The :class:`Trajectory` container: a timed sequence of ``world_from_camera``
poses, validated on construction (part of :mod:`orbit_dataset.trajectories`).

Conventions (declared in :mod:`orbit_dataset.conventions`): poses are
``world_from_camera`` 4x4 matrices in metres; timestamps are seconds (float64);
quaternions are (x, y, z, w). Formats without timestamps number poses by frame
index (see :mod:`orbit_dataset.trajectories.readers`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from orbit_dataset.conventions import REFLECTION_ADVICE
from orbit_dataset.errors import ConventionError, InvalidInputError
from orbit_dataset.geometry.rotations import pose_from_quaternion_translation, rigid_defect
from orbit_dataset.messages import show_value

PathLike = str | os.PathLike


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A timed sequence of camera poses.

    Attributes:
        timestamps: (N,) float64 seconds, finite and non-decreasing (duplicates
            are allowed: real estimates contain them). For formats without time
            these are frame indices or ``index / fps`` (see :mod:`orbit_dataset.trajectories.readers`).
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
            raise InvalidInputError(f"timestamp{label} at index {int(np.argmax(bad))} is {show_value(stamps[bad][0])}; "
                                    "timestamps must be finite seconds")
        if len(stamps) > 1 and np.any(np.diff(stamps) < 0):
            i = int(np.argmax(np.diff(stamps) < 0))
            raise InvalidInputError(
                f"timestamps{label} must be non-decreasing; index {i + 1} ({show_value(stamps[i + 1])}) comes "
                f"after {show_value(stamps[i])}. Sort the poses by time first"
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
    """:func:`~orbit_dataset.geometry.rotations.rigid_defect` on a stack, with the index of the
    first offender and the fix in the message."""
    if len(poses) == 0:
        return
    defect = rigid_defect(poses)
    if defect is None:
        return
    k = defect.index
    if defect.problem == "nonfinite":
        raise ConventionError(f"{label} at index {k} contains NaN or inf; drop those rows "
                              "(readers: nonfinite='drop') so that the frame counts as dropped")
    if defect.problem == "reflection":
        raise ConventionError(f"{label} at index {k} has a rotation block with determinant {defect.det:.3g} < 0: "
                              f"{REFLECTION_ADVICE}")
    what = label if defect.problem == "last_row" else f"rotation part of {label}"
    raise ConventionError(f"{what} {defect.describe()} (first bad pose: index {k})")
