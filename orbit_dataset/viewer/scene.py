"""What ``orbit show DIR CLIP`` draws, independent of the viewer library: a clip's ground truth,
its frames and each prediction as ``orbit eval`` scores it.

Each prediction is read, put on the clip's frames and Sim(3)-aligned by the very functions
``orbit eval`` uses (:func:`~orbit_dataset.evaluation.report.read_prediction`,
:func:`~orbit_dataset.evaluation.report.scored_ground_truth` with the run's stride,
:func:`~orbit_dataset.evaluation.report.clip_tolerance`,
:func:`~orbit_dataset.evaluation.report.aligned_estimate`), and scored by
:func:`~orbit_dataset.evaluation.scoring.evaluate_clip`, so the verdict and the ATE shown are
the report's. Its per-frame error is the camera-centre distance ``||g_i - (s R e_i + t)||``
(metres) whose RMS is the ATE.

Decimation touches what is drawn only: the frustums (every k-th frame, at most
:data:`MAX_FRUSTUMS`, :func:`frustum_indices`); every pose of every frame is kept.

Conventions (:mod:`orbit_dataset.conventions`): ``world_from_camera`` (F, 4, 4), OpenCV camera
axes, metres; the world's up is ``-y`` (what ``orbit annotate`` writes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from orbit_dataset.dataset.layout import Manifest, stored_release
from orbit_dataset.errors import InvalidInputError, OrbitError
from orbit_dataset.evaluation.html import clip_frames
from orbit_dataset.evaluation.report import (
    NO_PREDICTION,
    UNREADABLE,
    aligned_estimate,
    clip_tolerance,
    given_stride,
    parse_method,
    read_prediction,
    scored_ground_truth,
)
from orbit_dataset.evaluation.scoring import NO_MATCH, PAPER_THRESHOLDS, ClipMetrics, FailureThresholds, evaluate_clip
from orbit_dataset.trajectories.files import find_predictions

#: At most this many camera frustums are drawn (frames decimated evenly).
MAX_FRUSTUMS = 500


def frustum_indices(n_frames: int, every: int | None = None, max_frustums: int = MAX_FRUSTUMS) -> np.ndarray:
    """Frames that get a frustum: every ``k``-th from 0, ``k = max(every, ceil(n / max_frustums))``
    (``every`` None: 1), so never more than ``max_frustums``."""
    if isinstance(every, bool) or every is not None and (not isinstance(every, (int, np.integer)) or every < 1):
        raise InvalidInputError(f"frustum spacing must be a whole number of frames >= 1; got {every!r}")
    if max_frustums < 1:
        raise InvalidInputError(f"max_frustums must be >= 1; got {max_frustums!r}")
    k = max(int(every or 1), math.ceil(int(n_frames) / max_frustums))
    return np.arange(0, int(n_frames), k)


def error_colours(errors, limit: float) -> np.ndarray:
    """(N,) errors (m) -> (N, 3) uint8 RGB: green at 0, yellow at ``limit / 2``, red from ``limit``
    on; NaN (no error) grey."""
    e = np.asarray(errors, dtype=np.float64)
    u = np.clip(e / float(limit), 0.0, 1.0)
    rgb = np.stack([np.clip(2 * u, 0, 1), np.clip(2 - 2 * u, 0, 1), np.zeros_like(u)], axis=-1)
    out = np.round(255 * np.where(np.isfinite(u)[:, None], rgb, 0.5)).astype(np.uint8)
    return out


@dataclass(eq=False)
class PredictionTrack:
    """One method's prediction on a clip, as ``orbit eval`` scores it.

    Attributes:
        name, path: the method and its predictions folder.
        status: ``"scored"``, or why not: :data:`~orbit_dataset.evaluation.report.NO_PREDICTION`,
            :data:`~orbit_dataset.evaluation.report.UNREADABLE`,
            :data:`~orbit_dataset.evaluation.scoring.NO_MATCH`.
        cause: the read / association error (None when scored or without a file).
        metrics: the :class:`ClipMetrics` ``orbit eval`` reports (verdict, ATE, RPE).
        frames: (M,) clip frame indices scored (``0, stride, ...``).
        poses: (M, 4, 4) aligned ``world_from_camera`` (None unless scored).
        estimated: (M,) bool, False where the method gave no pose (filled by the fill rule).
        errors: (M,) camera-centre error after alignment, metres.
        scale: the Sim(3) scale applied.
    """

    name: str
    path: str
    status: str
    metrics: ClipMetrics
    frames: np.ndarray
    cause: str | None = None
    poses: np.ndarray | None = None
    estimated: np.ndarray | None = None
    errors: np.ndarray | None = None
    scale: float | None = None

    @property
    def failed(self) -> bool:
        return bool(self.metrics.failed)

    def verdict(self) -> str:
        """``"ok"`` or ``"failed (reasons)"`` (the report's)."""
        return "ok" if not self.failed else f"failed ({', '.join(self.metrics.reasons)})"


@dataclass(eq=False)
class ClipScene:
    """A clip to show: ground truth, camera, frames and predictions.

    Attributes:
        clip_id, release: labels. fps: frame rate; frame i is at ``timestamps[i] = i / fps``.
        world_from_camera: (F, 4, 4) GT poses. K: (3, 3); width, height: pixels.
        tags, mode: the clip's challenge tags and rotation mode.
        frames: ``frames(indices) -> uint8 (N, H, W, 3)``, or None when the clip has no
            decodable local render (``frames_missing`` says why).
        frustums: (n,) frames that get a textured frustum (:func:`frustum_indices`).
        predictions: one :class:`PredictionTrack` per ``--pred`` run.
        thresholds: the failure rule (its ATE colours the error: red from there on).
    """

    clip_id: str
    release: str
    fps: float
    timestamps: np.ndarray
    world_from_camera: np.ndarray
    K: np.ndarray
    width: int
    height: int
    tags: tuple = ()
    mode: str = ""
    frames: Callable[[np.ndarray], np.ndarray] | None = None
    frames_missing: str | None = None
    frustums: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    predictions: list = field(default_factory=list)
    thresholds: FailureThresholds = PAPER_THRESHOLDS

    @property
    def error_limit(self) -> float:
        return self.thresholds.ate if self.thresholds.ate is not None else PAPER_THRESHOLDS.ate


def track_prediction(clip, name: str, pred_dir, *, max_diff: float | None = None,
                     thresholds: FailureThresholds = PAPER_THRESHOLDS) -> PredictionTrack:
    """Score and align one method's prediction of ``clip`` (a release ``Clip``) as ``orbit eval``
    does (see the module docstring); a missing, unreadable or unmatched prediction gives a track
    with that status and no poses."""
    stride = given_stride(pred_dir)
    gt = scored_ground_truth(clip, stride)
    frames = np.arange(0, clip.n_frames, stride)
    tol = clip_tolerance(clip, max_diff)
    base = dict(clip_id=clip.id, method=name, has_estimate=False, n_frames=len(gt), n_filled=len(gt))
    file = find_predictions(pred_dir).get(clip.id)
    if file is None:
        return PredictionTrack(name, str(pred_dir), NO_PREDICTION, ClipMetrics(**base, reasons=(NO_PREDICTION,)),
                               frames)
    try:
        est = read_prediction(file, clip.fps)
    except Exception as exc:  # noqa: BLE001 - as orbit eval: an unreadable file fails its clip
        return PredictionTrack(name, str(pred_dir), UNREADABLE, ClipMetrics(**base, reasons=(UNREADABLE,)), frames,
                               cause=str(exc) if isinstance(exc, OrbitError) else f"{type(exc).__name__}: {exc}")
    metrics = evaluate_clip(gt, est, clip_id=clip.id, method=name, max_diff=tol, thresholds=thresholds)
    found = aligned_estimate(gt, est, tol) if metrics.has_estimate else None
    if found is None:
        return PredictionTrack(name, str(pred_dir), NO_MATCH, metrics, frames, cause=metrics.match_error)
    match, sim = found
    poses = sim.apply_poses(match.trajectory.poses)
    errors = np.linalg.norm(poses[:, :3, 3] - gt.positions, axis=1)
    return PredictionTrack(name, str(pred_dir), "scored", metrics, frames, poses=poses,
                           estimated=np.asarray(match.estimated, bool), errors=errors, scale=float(sim.scale))


def built_config(data_dir, config: str | None = None) -> str:
    """The release name built in ``data_dir`` (``config``, or the only one there)."""
    configs = sorted(Manifest.load(Path(data_dir), must_exist=True).configs)
    if config is not None:
        if config not in configs:
            raise InvalidInputError(f"{data_dir} holds no build of release {config!r}; it has {configs}")
        return config
    if len(configs) != 1:
        raise InvalidInputError(f"{data_dir} holds releases {configs}; name one with --release")
    return configs[0]


def clip_scene(data_dir, clip_id: str, predictions: Sequence = (), *, config: str | None = None,
               every: int | None = None, max_frustums: int = MAX_FRUSTUMS, max_diff: float | None = None,
               thresholds: FailureThresholds = PAPER_THRESHOLDS) -> ClipScene:
    """The :class:`ClipScene` of clip ``clip_id`` built in ``data_dir`` (a folder ``orbit build``
    wrote: the release copy it stored and the clip's video), with ``predictions`` (folders or
    ``NAME=FOLDER``, as ``orbit eval`` takes them).

    Raises:
        NotABuildError: ``data_dir`` is no build. InvalidInputError / ReleaseLookupError: no such
        release or clip there.
    """
    config = built_config(data_dir, config)
    release = stored_release(Path(data_dir), config)
    clip = release.clip(clip_id)
    scene = ClipScene(clip.id, release.name, float(clip.fps), np.asarray(clip.timestamps),
                      np.asarray(clip.world_from_camera()), np.asarray(clip.K), int(clip.width), int(clip.height),
                      tuple(clip.tags), clip.mode, frustums=frustum_indices(clip.n_frames, every, max_frustums),
                      thresholds=thresholds)
    try:
        clip_frames(data_dir, config, clip.id, [0], clip.fps)
        scene.frames = lambda idx: clip_frames(data_dir, config, clip.id, idx, clip.fps)
    except (OrbitError, OSError, ValueError) as exc:
        scene.frames_missing = str(exc)
    for arg in predictions:
        name, path = parse_method(arg)
        scene.predictions.append(track_prediction(clip, name, path, max_diff=max_diff, thresholds=thresholds))
    return scene


__all__ = ["ClipScene", "MAX_FRUSTUMS", "PredictionTrack", "built_config", "clip_scene", "error_colours",
           "frustum_indices", "track_prediction"]
