"""Timestamp association: evo-compatible nearest-timestamp pairing and ORBIT's
fill rule for putting an estimate on a clip's frames (part of
:mod:`orbit_dataset.trajectories`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orbit_dataset.errors import AssociationError, InvalidInputError
from orbit_dataset.messages import show_value
from orbit_dataset.trajectories.container import Trajectory

#: Default time tolerance for associating timestamps, seconds (evo's default).
DEFAULT_MAX_DIFF = 0.01


def matching_time_indices(stamps_1, stamps_2, max_diff: float = DEFAULT_MAX_DIFF,
                          offset_2: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """For each of ``stamps_1``, the nearest of ``stamps_2`` within ``max_diff``.

    A vectorised re-implementation of evo's ``sync.matching_time_indices``
    (sorted case), with the same tie rule: at equal distance the earlier stamp
    of ``stamps_2`` wins, and among duplicates of one stamp the last.

    Args:
        stamps_1: (N,) seconds.
        stamps_2: (M,) seconds, non-decreasing.
        max_diff: largest accepted ``|t1 - (t2 + offset_2)|``, seconds.
        offset_2: added to ``stamps_2`` before matching.

    Returns:
        (idx_1, idx_2): int arrays of equal length K; ``stamps_1[idx_1]`` is
        increasing in ``idx_1``; ``idx_2`` may repeat.
    """
    s1 = np.asarray(stamps_1, dtype=np.float64).reshape(-1)
    s2 = np.asarray(stamps_2, dtype=np.float64).reshape(-1) + offset_2
    if not (np.isfinite(max_diff) and max_diff >= 0):
        raise InvalidInputError(f"max_diff must be a non-negative number of seconds; got {show_value(max_diff)}")
    if len(s1) == 0 or len(s2) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    if np.any(np.diff(s2) < 0):
        raise InvalidInputError("stamps_2 must be non-decreasing")
    inside = (s1 >= s2[0] - max_diff) & (s1 <= s2[-1] + max_diff)
    j = np.minimum(np.searchsorted(s2, s1, side="right"), len(s2) - 1)
    diff_ub = s2[j] - s1
    diff_lb = np.where(j > 0, s1 - s2[np.maximum(j - 1, 0)], np.inf)
    take_ub = (diff_ub <= max_diff) & (diff_ub < diff_lb)
    take_lb = ~take_ub & (diff_lb <= max_diff) & (diff_lb <= diff_ub)
    keep = inside & (take_ub | take_lb)
    best = np.where(take_ub, j, j - 1)
    return np.flatnonzero(keep), best[keep].astype(np.int64)


def associate(reference: Trajectory, estimate: Trajectory, *, max_diff: float = DEFAULT_MAX_DIFF,
              offset: float = 0.0) -> tuple[Trajectory, Trajectory]:
    """Pair poses by nearest timestamp, exactly as evo's ``associate_trajectories``.

    The shorter trajectory (the estimate when lengths are equal) keeps each pose
    that has a partner within ``max_diff``; the longer contributes its nearest
    pose (which may repeat). ``offset`` is added to the estimate's timestamps
    for matching only.

    Returns:
        (reference_matched, estimate_matched), each of length K, in
        correspondence: pose k of one goes with pose k of the other.

    Raises:
        AssociationError: no pair within ``max_diff``.
    """
    est_longer = len(estimate) > len(reference)
    short, long_ = (reference, estimate) if est_longer else (estimate, reference)
    i_short, i_long = matching_time_indices(short.timestamps, long_.timestamps, max_diff,
                                            offset if est_longer else -offset)
    if len(i_short) == 0:
        raise AssociationError(
            f"no timestamps of {estimate.name or 'the estimate'} ({_span(estimate)}) lie within "
            f"max_diff={show_value(max_diff)} s of {reference.name or 'the reference'} ({_span(reference)}); "
            "check the time unit (seconds) and offset, or raise max_diff"
        )
    short_m, long_m = short.subset(i_short), long_.subset(i_long)
    return (short_m, long_m) if est_longer else (long_m, short_m)


def _span(traj: Trajectory) -> str:
    if len(traj) == 0:
        return "no poses"
    return f"{len(traj)} poses, t in [{traj.timestamps[0]:.6f}, {traj.timestamps[-1]:.6f}]"


@dataclass(frozen=True, eq=False)
class FrameMatch:
    """An estimate resampled on a clip's frames with the paper's fill rule.

    Attributes:
        trajectory: (F,) frame timestamps and (F, 4, 4) world_from_camera poses,
            one per frame.
        estimated: (F,) bool, True where the method reported this frame.
        source: (F,) int, index into the estimate of the pose used (reported
            or copied).
        n_estimated: frames the method reported.
        n_filled: frames filled by copying (``F - n_estimated``), including
            ``n_backfilled``.
        n_backfilled: frames before the first reported one, filled with that first
            estimate (the paper leaves this case open).
    """

    trajectory: Trajectory
    estimated: np.ndarray
    source: np.ndarray
    n_estimated: int
    n_filled: int
    n_backfilled: int


def match_to_frames(estimate: Trajectory, frame_timestamps, *, max_diff: float = DEFAULT_MAX_DIFF,
                    offset: float = 0.0) -> FrameMatch:
    """Put an estimate on a clip's frames and fill the frames it dropped.

    Each frame takes the nearest estimated pose within ``max_diff`` (evo's rule);
    an estimated pose serves at most one frame (the nearest in time, the earlier
    on a tie), so ``n_estimated`` counts real estimates. Then the paper's rule
    (sec. 3.5 and supplement B): a dropped frame copies the pose of the last
    earlier frame that has an estimate. Frames before the first estimate copy
    that first estimate (back-fill) and are counted in ``n_backfilled``.

    Args:
        estimate: the method's trajectory.
        frame_timestamps: (F,) non-decreasing frame times of the clip, same unit
            as ``estimate.timestamps``.
        max_diff: tolerance in seconds; keep it below half the frame interval.
        offset: added to the estimate's timestamps before matching.

    Raises:
        AssociationError: the estimate is empty or matches no frame (the clip
            then has no estimate and counts as failed).
    """
    frames = np.asarray(frame_timestamps, dtype=np.float64).reshape(-1)
    if len(frames) == 0:
        raise InvalidInputError("frame_timestamps is empty")
    if not np.all(np.isfinite(frames)) or np.any(np.diff(frames) < 0):
        raise InvalidInputError("frame_timestamps must be finite and non-decreasing")
    i_frame, i_est = matching_time_indices(frames, estimate.timestamps, max_diff, offset)
    if len(i_frame) == 0:
        raise AssociationError(
            f"{estimate.name or 'the estimate'} ({_span(estimate)}) has no pose within "
            f"max_diff={show_value(max_diff)} s of the {len(frames)} frames (t in [{frames[0]:.6f}, {frames[-1]:.6f}]); "
            "check the time unit and offset"
        )
    if len(i_est) > 1 and np.any(np.diff(i_est) == 0):
        # One estimate matched several frames: keep the nearest frame (earlier on ties).
        dt = np.abs(frames[i_frame] - (estimate.timestamps[i_est] + offset))
        order = np.lexsort((i_frame, dt, i_est))
        first = np.ones(len(order), dtype=bool)
        first[1:] = i_est[order][1:] != i_est[order][:-1]
        keep = np.sort(order[first])
        i_frame, i_est = i_frame[keep], i_est[keep]
    n = len(frames)
    estimated = np.zeros(n, dtype=bool)
    estimated[i_frame] = True
    src_at = np.full(n, -1, dtype=np.int64)
    src_at[i_frame] = i_est
    last = np.maximum.accumulate(np.where(estimated, np.arange(n), -1))
    n_back = int(i_frame[0])
    last[:n_back] = i_frame[0]
    source = src_at[last]
    traj = Trajectory._trusted(frames, estimate.poses[source], estimate.name)
    n_est = int(estimated.sum())
    return FrameMatch(traj, estimated, source, n_est, n - n_est, n_back)
