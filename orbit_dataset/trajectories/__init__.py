"""Camera trajectories: the :class:`Trajectory` container, file readers and
writers, and timestamp association (evo-compatible, plus ORBIT's fill rule).

This module is the public entry point (import from here); the parts live in:

* :mod:`orbit_dataset.trajectories.container` -- the :class:`Trajectory` container;
* :mod:`orbit_dataset.trajectories.readers` -- one reader per format (TUM, KITTI,
  EuRoC, COLMAP, numpy), with the table of layouts and the conversions applied
  on read;
* :mod:`orbit_dataset.trajectories.files` -- :func:`detect_format`,
  :func:`read_trajectory`, :func:`find_predictions` and the writers
  (:func:`write_tum`, :func:`write_kitti`);
* :mod:`orbit_dataset.trajectories.association` -- :func:`matching_time_indices`,
  :func:`associate` (evo's rule) and :func:`match_to_frames` (the paper's fill
  rule).

Conventions (declared in :mod:`orbit_dataset.conventions`): poses are
``world_from_camera`` 4x4 matrices in metres; timestamps are seconds (float64);
quaternions are (x, y, z, w). Formats without timestamps (KITTI, COLMAP,
``.npy``) number poses by frame index: their timestamps are ``index / fps`` when
``fps`` is given, else the index itself (as float64).
"""

from __future__ import annotations

from orbit_dataset.trajectories.association import (
    DEFAULT_MAX_DIFF,
    FrameMatch,
    associate,
    match_to_frames,
    matching_time_indices,
)
from orbit_dataset.trajectories.container import Trajectory
from orbit_dataset.trajectories.files import (
    FORMATS,
    detect_format,
    find_predictions,
    read_trajectory,
    write_kitti,
    write_tum,
)
from orbit_dataset.trajectories.readers import (
    frame_index_from_name,
    read_colmap_images,
    read_euroc,
    read_kitti,
    read_numpy,
    read_tum,
)

__all__ = [
    "DEFAULT_MAX_DIFF", "FORMATS", "FrameMatch", "Trajectory", "associate", "detect_format",
    "find_predictions", "frame_index_from_name", "match_to_frames", "matching_time_indices",
    "read_colmap_images", "read_euroc", "read_kitti", "read_numpy", "read_trajectory", "read_tum",
    "write_kitti", "write_tum",
]
