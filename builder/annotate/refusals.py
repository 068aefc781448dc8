"""Videos :mod:`orbit_builder.annotate` refuses, each with a typed error naming what was measured.

* too short (:class:`~orbit_dataset.errors.VideoTooShortError`): fewer than :data:`MIN_FRAMES`
  frames or :data:`MIN_KEYFRAMES` keyframes in the range;
* too dark (:class:`~orbit_dataset.errors.VideoTooDarkError`): median luma of the frames (poles
  left out) below :data:`DARK_LUMA` of 255;
* a cut between shots (:class:`~orbit_dataset.errors.ShotCutError`): the change between two
  consecutive frames (mean absolute difference of blurred 64x32 grey thumbnails) above
  :data:`CUT_MIN_LUMA` and :data:`CUT_RATIO` times the median change of the video;
* a static camera (:class:`~orbit_dataset.errors.StaticCameraError`): no frame differs from the
  first by more than :data:`STATIC_LUMA` (thumbnail mean absolute difference), or, after SfM, the
  camera path spans less than :data:`STATIC_BASELINE` of the median depth of the scene points.
"""

from __future__ import annotations

import numpy as np

from orbit_dataset.errors import ShotCutError, StaticCameraError, VideoTooDarkError, VideoTooShortError

MIN_FRAMES = 8
MIN_KEYFRAMES = 5
DARK_LUMA = 12.0
CUT_MIN_LUMA = 15.0
CUT_RATIO = 3.0
STATIC_LUMA = 1.0
STATIC_BASELINE = 0.01


def frame_changes(thumbs: np.ndarray) -> np.ndarray:
    """(N - 1,) mean absolute grey difference (0-255) between consecutive thumbnails."""
    if len(thumbs) < 2:
        return np.zeros(0)
    return np.abs(np.diff(thumbs.astype(np.float64), axis=0)).mean(axis=(1, 2))


def check_frames(video: str, times: np.ndarray, brightness: np.ndarray, thumbs: np.ndarray, stride: int) -> dict:
    """Raise the refusal that applies to the decoded range, else return the measurements (for the report)."""
    n = len(times)
    n_key = len(range(0, n, stride))
    if n < MIN_FRAMES or n_key < MIN_KEYFRAMES:
        raise VideoTooShortError(
            f"{video}: too short: {n} frames ({n_key} keyframes at --stride {stride}) in the range; annotation needs "
            f">= {MIN_FRAMES} frames and >= {MIN_KEYFRAMES} keyframes: widen --start/--end or lower --stride")
    luma = float(np.median(brightness))
    if luma < DARK_LUMA:
        raise VideoTooDarkError(
            f"{video}: too dark: median luma {luma:.1f} of 255 (< {DARK_LUMA}); SIFT finds too few features. "
            "Brighten the video (e.g. ffmpeg -vf eq=brightness=...) or pick a lit part")
    change = frame_changes(thumbs)
    med = float(np.median(change)) if change.size else 0.0
    jumps = np.flatnonzero((change > CUT_MIN_LUMA) & (change > CUT_RATIO * max(med, 0.5)))
    if jumps.size:
        k = int(jumps[0])
        raise ShotCutError(
            f"{video}: a cut between shots between {times[k]:.3f} s and {times[k + 1]:.3f} s (frame change "
            f"{change[k]:.1f} vs median {med:.2f}); annotate each shot on its own with --start/--end")
    drift = float(np.abs(thumbs.astype(np.float64) - thumbs[0]).mean(axis=(1, 2)).max())
    if drift < STATIC_LUMA:
        raise StaticCameraError(
            f"{video}: static camera: no frame differs from the first by more than {drift:.2f} grey levels "
            f"(< {STATIC_LUMA}); SfM needs a moving camera: pick a range where it moves")
    return {"frames": n, "keyframes": n_key, "median_luma": luma, "median_frame_change": med,
            "max_frame_change": float(change.max()) if change.size else 0.0, "max_drift_from_first": drift}


def check_baseline(video: str, positions: np.ndarray, points: np.ndarray) -> float:
    """Raise :class:`StaticCameraError` when the path extent is < STATIC_BASELINE x the median point
    distance (a camera that only turns); returns the ratio."""
    if len(points) == 0 or len(positions) < 2:
        return float("nan")
    extent = float(np.linalg.norm(positions.max(0) - positions.min(0)))
    depth = float(np.median(np.linalg.norm(points - positions.mean(0), axis=1)))
    ratio = extent / depth if depth > 0 else float("inf")
    if ratio < STATIC_BASELINE:
        raise StaticCameraError(
            f"{video}: static camera: the reconstructed path spans {ratio:.4f} of the scene depth "
            f"(< {STATIC_BASELINE}): the camera turns but does not move, so there is no baseline")
    return ratio
