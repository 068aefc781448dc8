"""Reader of nerfstudio ``transforms.json`` camera poses (part of :mod:`orbit_dataset.trajectories`;
the other formats are in :mod:`orbit_dataset.trajectories.readers`).

Conventions: nerfstudio's ``transform_matrix`` is camera-to-world in OpenGL camera axes; poses are
returned as ``world_from_camera`` in OpenCV axes (:mod:`orbit_dataset.conventions`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import numpy as np

from orbit_dataset.conventions import world_from_camera_cv
from orbit_dataset.errors import OrbitFileNotFoundError, TrajectoryFormatError
from orbit_dataset.trajectories.container import PathLike, Trajectory
from orbit_dataset.trajectories.readers import (
    _frame_times,
    _handle_nonfinite,
    _rigid_from_rows,
    frame_index_from_name,
)


def read_nerfstudio(path: PathLike, *, frame_from_name: Callable[[str], int] | None = None,
                    fps: float | None = None, nonfinite: str = "raise", orthonormalize: bool = False) -> Trajectory:
    """Read the camera poses of a nerfstudio ``transforms.json`` (or the folder holding it).

    Each ``frames[k]`` has ``file_path`` and ``transform_matrix`` (4x4 camera-to-world in OpenGL
    camera axes: +x right, +y up, +z backward); the pose returned is ``world_from_camera`` in OpenCV
    axes (:func:`orbit_dataset.conventions.world_from_camera_cv`). The frame index comes from
    ``file_path`` (default :func:`frame_index_from_name`: the last digits of the stem); timestamps
    are ``index / fps`` when ``fps`` is given, else the index (like COLMAP's images).

    Raises:
        OrbitFileNotFoundError, TrajectoryFormatError (not JSON, no frames, a bad matrix, two frames
        with one index), ConventionError (reflection, unless projected with ``orthonormalize``).
    """
    p = Path(path)
    if p.is_dir():
        p = p / "transforms.json"
    if not p.is_file():
        raise OrbitFileNotFoundError(f"nerfstudio transforms file {str(p)!r} does not exist")
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise TrajectoryFormatError(f"{p}: not a JSON transforms file ({exc})") from None
    frames = doc.get("frames") if isinstance(doc, dict) else None
    if not isinstance(frames, list):
        raise TrajectoryFormatError(f"{p}: a nerfstudio transforms.json holds a 'frames' list; none found")
    to_index = frame_from_name or frame_index_from_name
    idx, mats = [], []
    for k, f in enumerate(frames):
        try:
            m = np.asarray(f["transform_matrix"], dtype=np.float64)
            name = str(f["file_path"])
        except (KeyError, TypeError, ValueError):
            raise TrajectoryFormatError(f"{p}: frames[{k}] needs file_path and a numeric transform_matrix") from None
        if m.shape not in ((4, 4), (3, 4)):
            raise TrajectoryFormatError(f"{p}: frames[{k}].transform_matrix has shape {m.shape}; expected 4x4")
        try:
            idx.append(int(to_index(name)))
        except TrajectoryFormatError as exc:
            raise TrajectoryFormatError(f"{p}: frames[{k}]: {exc}") from None
        mats.append(m[:3, :])
    if not mats:
        return Trajectory(np.zeros(0), np.zeros((0, 4, 4)), name=p.parent.name or p.name)
    idx_a, top = np.array(idx, dtype=np.int64), np.array(mats)
    ok = _handle_nonfinite(top.reshape(len(top), -1), p, [], nonfinite)
    idx_a, top = idx_a[ok], top[ok]
    order = np.argsort(idx_a, kind="stable")
    idx_a, top = idx_a[order], top[order]
    if np.any(np.diff(idx_a) == 0):
        raise TrajectoryFormatError(f"{p}: two frames map to frame {idx_a[np.flatnonzero(np.diff(idx_a) == 0)[0]]}")
    gl = _rigid_from_rows(top, p, orthonormalize)
    return Trajectory(_frame_times(idx_a, fps), world_from_camera_cv(gl), name=p.parent.name or p.name)
