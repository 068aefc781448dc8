"""Trajectory files as a whole: telling a file's format, reading any supported
format, finding a method's predictions in a folder, and writing TUM / KITTI
(part of :mod:`orbit_dataset.trajectories`; the per-format readers are in
:mod:`orbit_dataset.trajectories.readers`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from orbit_dataset.errors import InvalidInputError, OrbitFileNotFoundError, TrajectoryFormatError
from orbit_dataset.geometry.rotations import quaternion_translation_from_pose
from orbit_dataset.trajectories.container import PathLike, Trajectory
from orbit_dataset.trajectories.nerfstudio import read_nerfstudio
from orbit_dataset.trajectories.readers import (
    open_lines,
    read_colmap_images,
    read_euroc,
    read_kitti,
    read_numpy,
    read_tum,
)

#: Trajectory formats the readers understand (``read_trajectory(format=...)``).
FORMATS = ("tum", "kitti", "euroc", "colmap", "npy", "nerfstudio")


def detect_format(path: PathLike) -> str:
    """Guess the format of ``path`` from its name and first data line.

    ``.csv`` -> euroc; ``.npy``/``.npz`` -> npy; a folder or ``images.txt`` ->
    colmap; other text -> tum (8 columns) or kitti (12 columns).
    """
    path = Path(path)
    if path.suffix.lower() == ".json" or (path.is_dir() and (path / "transforms.json").is_file()):
        return "nerfstudio"
    if path.is_dir() or path.name == "images.txt":
        return "colmap"
    suffix = path.suffix.lower()
    if suffix in (".npy", ".npz"):
        return "npy"
    if suffix == ".csv":
        return "euroc"
    path, lines = open_lines(path)
    for line in lines:
        s = line.strip()
        if s and not s.startswith("#"):
            n = len(s.split())
            if n == 8:
                return "tum"
            if n == 12:
                return "kitti"
            if "," in s:
                return "euroc"
            raise TrajectoryFormatError(
                f"{path}: cannot tell the format from a first row of {n} values "
                "(TUM has 8, KITTI 12); pass format="
            )
    return "tum"


def read_trajectory(path: PathLike, format: str | None = None, *, fps: float | None = None, **kwargs) -> Trajectory:
    """Read any supported trajectory file.

    Args:
        path: file (or COLMAP model folder).
        format: one of :data:`FORMATS`, or None to :func:`detect_format`.
        fps: frames per second for the formats numbered by frame index (kitti,
            colmap, npy without timestamps); ignored by tum and euroc, which
            carry their own time.
        kwargs: passed to the format's reader (``nonfinite``, ``orthonormalize``,
            ``frame_from_name``, ``timestamps``).
    """
    fmt = detect_format(path) if format is None else format.lower()
    readers = {"tum": read_tum, "kitti": read_kitti, "euroc": read_euroc,
               "colmap": read_colmap_images, "npy": read_numpy, "nerfstudio": read_nerfstudio}
    if fmt not in readers:
        raise InvalidInputError(f"unknown trajectory format {format!r}; choose one of {', '.join(FORMATS)}")
    if fmt in ("kitti", "colmap", "npy", "nerfstudio"):
        kwargs["fps"] = fps
    try:
        return readers[fmt](path, **kwargs)
    except TypeError as exc:  # an option the chosen reader does not take
        raise InvalidInputError(f"{fmt} reader: {exc}") from None


def find_predictions(pred_dir: PathLike) -> dict[str, Path]:
    """Map clip id -> prediction path in a method's predictions folder.

    A clip's prediction is ``<clip_id>.txt`` (TUM or KITTI), ``<clip_id>.csv``,
    ``<clip_id>.npy``/``.npz``, or a folder ``<clip_id>/`` holding a COLMAP text
    model (``images.txt``, ``sparse/0/images.txt`` or ``0/images.txt``).
    Hidden files and other names are ignored.

    Raises:
        OrbitFileNotFoundError: ``pred_dir`` is not a folder.
        TrajectoryFormatError: two files claim the same clip id.
    """
    root = Path(pred_dir)
    if not root.is_dir():
        raise OrbitFileNotFoundError(f"predictions folder {str(root)!r} does not exist")
    found: dict[str, Path] = {}
    for entry in sorted(root.iterdir()):
        if entry.name.startswith("."):
            continue
        if entry.is_dir():
            if not any((entry / rel).is_file() for rel in ("images.txt", "sparse/0/images.txt", "0/images.txt")):
                continue
            clip = entry.name
        elif entry.suffix.lower() in (".txt", ".csv", ".npy", ".npz"):
            clip = entry.stem
        else:
            continue
        if clip in found:
            raise TrajectoryFormatError(
                f"{root}: clip {clip!r} has two predictions ({found[clip].name}, {entry.name}); keep one"
            )
        found[clip] = entry
    return found


# --------------------------------------------------------------------------- #
# Writers
# --------------------------------------------------------------------------- #


def write_tum(path: PathLike, trajectory: Trajectory) -> None:
    """Write ``timestamp tx ty tz qx qy qz qw`` rows (world_from_camera, w >= 0),
    17 significant digits so that a read gives the same numbers back."""
    q, t = (quaternion_translation_from_pose(trajectory.poses) if len(trajectory)
            else (np.zeros((0, 4)), np.zeros((0, 3))))
    table = np.concatenate([trajectory.timestamps[:, None], t, q], axis=1)
    np.savetxt(path, table, fmt="%.17g", header="timestamp tx ty tz qx qy qz qw", comments="# ")


def write_kitti(path: PathLike, trajectory: Trajectory) -> None:
    """Write the 3x4 top of each world_from_camera pose as 12 numbers a row
    (timestamps are not stored: row i is frame i)."""
    np.savetxt(path, trajectory.poses[:, :3, :].reshape(-1, 12), fmt="%.17g")
