"""The protocol every baseline follows: ``method(frames, K, timestamps) -> poses``.

A method is any callable taking

* ``frames``: a :class:`ClipFrames` (an image folder of the frames the method is given, one file
  per frame, names ``000000.png ...`` numbered by the frame's index in the clip; ``frames.load()``
  decodes them to uint8 (T, H, W, 3) RGB when a method wants arrays);
* ``K``: (3, 3) float64 intrinsics of the clip in the project convention (pixel centres at integer
  coordinates, ``cx = (W - 1) / 2``; COLMAP's principal point is ``cx + 0.5``);
* ``timestamps``: (T,) float64 clip times ``i / fps`` (seconds) of the given frames,

and, if it declares them, the keywords ``work_dir`` (a private scratch folder, kept in
``PRED/<run>/.work/<clip>/``) and ``timeout`` (seconds left, or None). It returns either a
(T, 4, 4) ``world_from_camera`` array (OpenCV camera axes, any world frame and scale; a NaN pose
= a frame the method did not estimate) or a :class:`MethodOutput` (the same poses plus what to
record in ``run.json``). It may raise: the runner records the error as the clip's failure.

Conventions: :mod:`orbit_dataset.conventions`.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from orbit_dataset.errors import BaselineError
from orbit_dataset.media.images import read_image

#: ``MethodOutput.failure`` of a method that ran and estimated no frame.
NO_MODEL = "no_model"


@dataclass(frozen=True)
class ClipFrames:
    """The frames a method is given: ``folder / names[i]`` is clip frame ``frame_indices[i]``.

    Attributes:
        clip_id: the clip.
        folder: image folder (PNG files).
        names: file names in ``folder``, one per given frame, in time order.
        frame_indices: (T,) int64 indices of the given frames in the full clip (``range(0, n, stride)``).
        width, height: image size in pixels.
    """

    clip_id: str
    folder: Path
    names: tuple
    frame_indices: np.ndarray
    width: int
    height: int

    def __len__(self) -> int:
        return len(self.names)

    def paths(self) -> list[Path]:
        """Absolute paths of the frames, in order."""
        return [self.folder / n for n in self.names]

    def load(self) -> np.ndarray:
        """uint8 (T, H, W, 3) RGB of every given frame."""
        return np.stack([read_image(p) for p in self.paths()]) if self.names else \
            np.zeros((0, self.height, self.width, 3), np.uint8)


@dataclass
class MethodOutput:
    """What a method produced on one clip.

    Attributes:
        poses: (T, 4, 4) float64 ``world_from_camera``, one per given frame; NaN = not estimated.
        info: JSON-able facts for ``run.json`` (models, registered frames, reprojection error, options).
        failure: None, or why nothing usable came out (e.g. :data:`NO_MODEL`); a failed clip gets no
            prediction file.
    """

    poses: np.ndarray
    info: dict = field(default_factory=dict)
    failure: str | None = None

    @property
    def registered(self) -> np.ndarray:
        """(T,) bool: the frames with a finite pose."""
        return np.all(np.isfinite(self.poses.reshape(len(self.poses), -1)), axis=1)


@runtime_checkable
class Method(Protocol):
    """A baseline: ``method(frames, K, timestamps[, work_dir=..., timeout=...]) -> poses | MethodOutput``.

    Built-in methods also have ``name`` (the run folder name: method and variant) and ``options()``
    (every option, recorded in ``run.json``); plain functions get their ``__name__``.
    """

    def __call__(self, frames: ClipFrames, K: np.ndarray, timestamps: np.ndarray, **kwargs): ...


def method_name(method) -> str:
    """The run name of ``method``: its ``name`` attribute, else the function's ``__name__``."""
    return str(getattr(method, "name", None) or getattr(method, "__name__", type(method).__name__))


def method_options(method) -> dict:
    """``method.options()`` when it has one, else ``{"callable": "module:qualname"}``."""
    if hasattr(method, "options"):
        return dict(method.options())
    mod, qual = getattr(method, "__module__", "?"), getattr(method, "__qualname__", type(method).__name__)
    return {"callable": f"{mod}:{qual}"}


def call_method(method, frames: ClipFrames, K: np.ndarray, timestamps: np.ndarray, *, work_dir: Path,
                timeout: float | None = None) -> MethodOutput:
    """Run ``method`` on one clip and check what it returns.

    Keywords ``work_dir`` / ``timeout`` are passed only when the method's signature takes them.

    Raises:
        BaselineError: the method returned something else than (T, 4, 4) poses / a MethodOutput.
    """
    kwargs = {}
    try:
        params = inspect.signature(method).parameters
    except (TypeError, ValueError):
        params = {}
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    for key, value in (("work_dir", work_dir), ("timeout", timeout)):
        if takes_any or key in params:
            kwargs[key] = value
    out = method(frames, np.array(K, dtype=np.float64), np.array(timestamps, dtype=np.float64), **kwargs)
    if not isinstance(out, MethodOutput):
        out = MethodOutput(poses=out)
    poses = np.asarray(out.poses, dtype=np.float64)
    if poses.shape != (len(frames), 4, 4):
        raise BaselineError(f"method {method_name(method)!r} on clip {frames.clip_id!r} returned poses of shape "
                            f"{poses.shape}; expected ({len(frames)}, 4, 4) world_from_camera, one per given frame "
                            "(NaN for frames it did not estimate)")
    out.poses = poses
    if out.failure is None and not out.registered.any():
        out.failure = NO_MODEL
    return out


__all__ = ["NO_MODEL", "ClipFrames", "Method", "MethodOutput", "call_method", "method_name", "method_options"]
