"""COLMAP / GLOMAP structure from motion through pycolmap (optional dependency: ``pip install pycolmap``).

:func:`reconstruct` turns a folder of frames + intrinsics (optionally a rigid multi-camera rig) into
COLMAP models and ``world_from_camera`` / ``world_from_rig`` trajectories; :func:`track_frames` (KLT
tracks of the model's points) and :func:`register_frames` (SIFT + matching) pose extra frames against
a model; :func:`mean_reprojection_error` recomputes a saved model's error.
Conventions: :mod:`orbit_dataset.conventions` (and :mod:`orbit_dataset.sfm.colmap`'s docstring).
"""

from orbit_dataset.errors import SfmError
from orbit_dataset.sfm.colmap import mean_reprojection_error, reconstruct
from orbit_dataset.sfm.register import RegisteredFrame, register_frames, register_result_frames
from orbit_dataset.sfm.specs import (
    CameraSpec,
    RigSpec,
    SfmModel,
    SfmOptions,
    SfmResult,
)
from orbit_dataset.sfm.track import track_frames

__all__ = [
    "SfmError",
    "CameraSpec",
    "RegisteredFrame",
    "RigSpec",
    "SfmModel",
    "SfmOptions",
    "SfmResult",
    "mean_reprojection_error",
    "reconstruct",
    "register_frames",
    "register_result_frames",
    "track_frames",
]
