"""Per-clip evaluation and the paper's aggregate tables (Table 1, Table 2, the
per-rotation-pattern table and the ATE-threshold sweep).

Conventions (:mod:`orbit_dataset.conventions`): poses ``world_from_camera``,
metres, radians. Metric definitions and the choices behind them are in
:mod:`orbit_dataset.evaluation.metrics`; the fill rule for dropped frames is
:func:`orbit_dataset.trajectories.match_to_frames`.

Aggregation choices: means, standard deviations (population, ddof = 0) and
medians are taken over the clips that *have* an estimate; clips without one
count only in the failure rate (as the paper's Table 1 counts COLMAP's missing
outputs). A statistic over no clip is None, never NaN.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import asdict, dataclass, replace
from typing import Iterable, Mapping, Sequence

import numpy as np

from orbit_dataset.errors import AssociationError, DegenerateTrajectoryError, InvalidInputError
from orbit_dataset.evaluation.metrics import MIN_GT_STEP, trajectory_metrics
from orbit_dataset.trajectories.association import DEFAULT_MAX_DIFF, match_to_frames
from orbit_dataset.trajectories.container import Trajectory

#: Reason strings recorded in :attr:`ClipMetrics.reasons`.
NO_ESTIMATE = "no_estimate"
NO_MATCH = "no_matching_timestamps"
CONSTANT_ESTIMATE = "constant_estimate"
#: Prefix of the reason of a clip with fewer than ``FailureThresholds.min_estimated`` estimated
#: frames (the reason reads ``'n_estimated<10'``).
TOO_FEW_ESTIMATED = "n_estimated<"


@dataclass(frozen=True)
class FailureThresholds:
    """When a clip counts as failed (paper sec. 4.2: ATE > 0.4, RPE-R > 0.4).

    Attributes:
        ate: metres, or None to ignore ATE.
        rpe_r: paper RPE-r (sqrt of mean radians), or None.
        rpe_t: paper RPE-t (Table 1's, metres), or None (the default: the paper
            does not threshold it).
        rule: ``'any'`` (default: one exceeded threshold fails the clip) or
            ``'all'`` (every enabled threshold must be exceeded).
        min_estimated: a clip whose method estimated fewer than this many of its
            frames fails (reason ``'n_estimated<N'``), whatever ``rule`` says; the
            paper's Fig. 1 counts a method as failed below 10 tracked frames. None
            (the default) turns the test off.

    A clip without an estimate, or with a constant (degenerate) estimate, always
    fails.
    """

    ate: float | None = 0.4
    rpe_r: float | None = 0.4
    rpe_t: float | None = None
    rule: str = "any"
    min_estimated: int | None = None

    def __post_init__(self) -> None:
        if self.rule not in ("any", "all"):
            raise InvalidInputError(f"rule must be 'any' or 'all'; got {self.rule!r}")
        for name in ("ate", "rpe_r", "rpe_t"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InvalidInputError(f"threshold {name} must be a non-negative number or None; got {v!r}")
        m = self.min_estimated
        if m is not None and (isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 1):
            raise InvalidInputError(f"min_estimated must be a whole number of frames >= 1, or None; got {m!r}")


PAPER_THRESHOLDS = FailureThresholds()


def failure(ate: float | None, rpe_r: float | None, rpe_t: float | None = None, *,
            thresholds: FailureThresholds = PAPER_THRESHOLDS,
            degenerate: str | None = None, n_estimated: int | None = None) -> tuple[bool, tuple[str, ...]]:
    """Apply the failure rule to one clip's metrics.

    Args:
        ate, rpe_r, rpe_t: the clip's metrics; ``ate is None`` means no estimate.
        thresholds: :class:`FailureThresholds`.
        degenerate: :attr:`ClipMetrics.degenerate` (a constant estimate fails).
        n_estimated: frames the method estimated, for ``thresholds.min_estimated`` (None: not applied).

    Returns:
        (failed, reasons), reasons like ``('ate>0.4', 'rpe_r>0.4')``; empty when the clip passes.
    """
    if ate is None:
        return True, (NO_ESTIMATE,)
    reasons = [degenerate] if degenerate else []
    few = thresholds.min_estimated
    if few is not None and n_estimated is not None and n_estimated < few:
        reasons.append(f"{TOO_FEW_ESTIMATED}{few}")
    always = bool(reasons)  # these fail the clip whatever the rule
    exceeded = []
    for name, value in (("ate", ate), ("rpe_r", rpe_r), ("rpe_t", rpe_t)):
        limit = getattr(thresholds, name)
        if limit is None:
            continue
        exceeded.append(value is not None and value > limit)
        if exceeded[-1]:
            reasons.append(f"{name}>{limit:g}")
    hit = (any(exceeded) if thresholds.rule == "any" else bool(exceeded) and all(exceeded))
    if not hit and not always:
        return False, ()
    return True, tuple(reasons)


@dataclass(frozen=True)
class ClipMetrics:
    """Metrics of one method on one clip.

    Attributes:
        clip_id, method: labels.
        has_estimate: False when the method gave no pose that matched a frame.
        ate: Sim(3)-aligned ATE, metres (None without estimate).
        rpe_t: paper RPE-t as in its Table 1: eq. 2 without the division, mean, metres
            (``sqrt(mean | ||dg||^2 - ||de||^2 |)``).
        rpe_t_star: the supplement's normalised RPE*-t (eq. 2 as printed), dimensionless.
        rpe_r: paper RPE-r (eq. 3, mean), sqrt of radians.
        rpe_t_evo: evo RPE translation_part rmse, delta 1 frame, after the same
            Sim(3) alignment (m).
        rpe_r_evo: evo RPE rotation_angle_rad rmse, delta 1 frame (rad).
        scale: Sim(3) scale applied to the estimate.
        n_frames, n_estimated, n_filled, n_backfilled: frame counts (see
            :class:`~orbit_dataset.trajectories.FrameMatch`).
        degenerate: None or ``'constant_estimate'``.
        failed, reasons: from :func:`failure`.
        match_error: with reason :data:`NO_MATCH`, the association error (it names the time spans).

    The defaults describe a clip without an estimate; :func:`evaluate_clip` fills every field.
    """

    clip_id: str
    method: str
    has_estimate: bool
    ate: float | None = None
    rpe_t: float | None = None
    rpe_r: float | None = None
    rpe_t_evo: float | None = None
    rpe_r_evo: float | None = None
    scale: float | None = None
    rpe_t_star: float | None = None
    n_frames: int = 0
    n_estimated: int = 0
    n_filled: int = 0
    n_backfilled: int = 0
    degenerate: str | None = None
    failed: bool = True
    reasons: tuple[str, ...] = (NO_ESTIMATE,)
    match_error: str | None = None

    def to_dict(self) -> dict:
        """JSON-ready dict (reasons as a list)."""
        d = asdict(self)
        d["reasons"] = list(self.reasons)
        return d


def evaluate_clip(gt: Trajectory, est: Trajectory | None, *, clip_id: str = "", method: str = "",
                  max_diff: float = DEFAULT_MAX_DIFF, offset: float = 0.0,
                  thresholds: FailureThresholds = PAPER_THRESHOLDS, min_step: float = MIN_GT_STEP,
                  evo_variants: bool = True) -> ClipMetrics:
    """Score one method on one clip with the paper's rules.

    1. The estimate is put on the clip's frames (``gt.timestamps``) with
       :func:`~orbit_dataset.trajectories.match_to_frames` (nearest within
       ``max_diff``; dropped frames copy the last earlier estimate; frames before
       the first estimate copy it).
    2. Sim(3) Umeyama alignment of the filled estimate to the GT, over all frames.
    3. ATE, paper RPE-t / RPE-r and (``evo_variants``) evo's delta-1 RPE rmse.
    4. :func:`failure` with ``thresholds`` (and ``n_estimated``, for ``min_estimated``).

    Args:
        gt: the clip's ground truth, one pose per frame (F >= 2).
        est: the method's trajectory, or None / empty when it produced nothing.

    Returns:
        :class:`ClipMetrics`; never NaN: a missing estimate gives None metrics and ``failed=True``.

    Raises:
        DegenerateTrajectoryError: the GT has < 2 poses or does not move (a release problem).
    """
    n = len(gt)
    if n < 2:
        raise DegenerateTrajectoryError(f"clip {clip_id!r}: the ground truth has {n} pose(s); need at least 2")
    base = dict(clip_id=clip_id, method=method, n_frames=n)
    if est is None or len(est) == 0:
        return ClipMetrics(has_estimate=False, n_filled=n, **base)
    try:
        fm = match_to_frames(est, gt.timestamps, max_diff=max_diff, offset=offset)
    except AssociationError as exc:
        return ClipMetrics(has_estimate=False, n_filled=n, reasons=(NO_MATCH,), match_error=str(exc), **base)
    m = trajectory_metrics(gt, fm.trajectory, min_step=min_step, evo_variants=evo_variants)
    sim = m.alignment
    failed, reasons = failure(m.ate, m.rpe_r, m.rpe_t, thresholds=thresholds, degenerate=sim.degenerate,
                              n_estimated=fm.n_estimated)
    return ClipMetrics(
        has_estimate=True, ate=m.ate, rpe_t=m.rpe_t, rpe_t_star=m.rpe_t_star, rpe_r=m.rpe_r, rpe_t_evo=m.rpe_t_evo,
        rpe_r_evo=m.rpe_r_evo,
        scale=sim.scale, n_estimated=fm.n_estimated, n_filled=fm.n_filled, n_backfilled=fm.n_backfilled,
        degenerate=sim.degenerate, failed=failed, reasons=reasons, **base,
    )


def rethreshold(results: Iterable[ClipMetrics], thresholds: FailureThresholds) -> list[ClipMetrics]:
    """The same results with :func:`failure` re-applied under other thresholds."""
    out = []
    for r in results:
        if r.has_estimate:
            failed, reasons = failure(r.ate, r.rpe_r, r.rpe_t, thresholds=thresholds, degenerate=r.degenerate,
                                      n_estimated=r.n_estimated)
            r = replace(r, failed=failed, reasons=reasons)
        out.append(r)
    return out


# ------------------------------------------------------------ aggregation


def _stat(values: Sequence[float], how: str) -> float | None:
    if len(values) == 0:
        return None
    a = np.asarray(values, dtype=np.float64)
    return float({"mean": np.mean, "median": np.median, "std": np.std}[how](a))


@dataclass(frozen=True)
class Table1Row:
    """One method's row of the paper's Table 1.

    ATE / RPE statistics are over the ``n_with_estimate`` clips with an
    estimate (None when there are none); ``failure_rate`` is a percentage over
    all ``n_clips``.
    """

    method: str
    n_clips: int
    n_with_estimate: int
    n_failed: int
    failure_rate: float
    ate_median: float | None
    ate_mean: float | None
    ate_std: float | None
    rpe_r_mean: float | None
    rpe_r_std: float | None
    rpe_t_mean: float | None
    rpe_t_std: float | None

    def to_dict(self) -> dict:
        return asdict(self)


def _check_unique(results: Sequence[ClipMetrics]) -> None:
    seen = set()
    for r in results:
        key = (r.method, r.clip_id)
        if key in seen:
            raise InvalidInputError(f"clip {r.clip_id!r} of method {r.method!r} appears twice in the results")
        seen.add(key)


def summarize(results: Iterable[ClipMetrics], method: str | None = None) -> Table1Row:
    """Table-1 row: ATE median, mean +- std; RPE-R and RPE-T mean +- std; failure %.

    Args:
        results: one method's :class:`ClipMetrics` (one per clip of the release).
        method: label; default the results' common ``method``.
    """
    results = list(results)
    _check_unique(results)
    if method is None:
        names = {r.method for r in results}
        method = names.pop() if len(names) == 1 else ",".join(sorted(names))
    est = [r for r in results if r.has_estimate]
    ate = [r.ate for r in est]
    rpe_r = [r.rpe_r for r in est]
    rpe_t = [r.rpe_t for r in est]
    n_failed = sum(r.failed for r in results)
    return Table1Row(
        method=method, n_clips=len(results), n_with_estimate=len(est), n_failed=n_failed,
        failure_rate=100.0 * n_failed / len(results) if results else 0.0,
        ate_median=_stat(ate, "median"), ate_mean=_stat(ate, "mean"), ate_std=_stat(ate, "std"),
        rpe_r_mean=_stat(rpe_r, "mean"), rpe_r_std=_stat(rpe_r, "std"),
        rpe_t_mean=_stat(rpe_t, "mean"), rpe_t_std=_stat(rpe_t, "std"),
    )


def summarize_methods(results: Iterable[ClipMetrics]) -> list[Table1Row]:
    """One :func:`summarize` row per method, in order of first appearance."""
    by_method: dict[str, list[ClipMetrics]] = {}
    for r in results:
        by_method.setdefault(r.method, []).append(r)
    return [summarize(rs, m) for m, rs in by_method.items()]


@dataclass(frozen=True)
class GroupCell:
    """Statistics of one method on one group of clips (Table 2 cell)."""

    n_clips: int
    n_with_estimate: int
    ate_median: float | None
    ate_mean: float | None
    rpe_r_mean: float | None
    rpe_t_mean: float | None
    failure_rate: float


#: Metrics :func:`by_group` ranks groups by (lower is easier).
GROUP_METRICS = ("ate_median", "ate_mean", "rpe_r_mean", "rpe_t_mean", "failure_rate")


@dataclass(frozen=True)
class GroupTable:
    """Table 2 / the rotation-pattern table.

    Attributes:
        methods: in order of first appearance in the results.
        groups: sorted group names.
        cells: ``cells[method][group]`` -> :class:`GroupCell` (groups with no
            clip of that method are absent).
        easiest, hardest: ``easiest[method][metric]`` -> the group with the
            lowest (highest) value of ``metric``, for the ranked ``metrics``;
            ties go to the first group in sorted order; None if no group has a value.
        metrics: the metrics ranked.
        n_ungrouped: clips (over all methods) whose id has no group.
    """

    methods: list
    groups: list
    cells: dict
    easiest: dict
    hardest: dict
    metrics: tuple
    n_ungrouped: int = 0

    def to_dict(self) -> dict:
        return {
            "methods": self.methods, "groups": self.groups, "metrics": list(self.metrics),
            "cells": {m: {g: asdict(c) for g, c in gs.items()} for m, gs in self.cells.items()},
            "easiest": self.easiest, "hardest": self.hardest, "n_ungrouped": self.n_ungrouped,
        }


def _cell(rs: list[ClipMetrics]) -> GroupCell:
    est = [r for r in rs if r.has_estimate]
    return GroupCell(
        n_clips=len(rs), n_with_estimate=len(est),
        ate_median=_stat([r.ate for r in est], "median"), ate_mean=_stat([r.ate for r in est], "mean"),
        rpe_r_mean=_stat([r.rpe_r for r in est], "mean"), rpe_t_mean=_stat([r.rpe_t for r in est], "mean"),
        failure_rate=100.0 * sum(r.failed for r in rs) / len(rs),
    )


def by_group(results: Iterable[ClipMetrics], groups: Mapping[str, str | Iterable[str]], *,
             metrics: Sequence[str] = ("ate_median", "rpe_r_mean")) -> GroupTable:
    """Per-group statistics for each method, with easiest / hardest groups.

    Table 2 uses challenge tags (``groups[clip_id] = ['speed', 'crowd']``: a clip
    may be in several groups) and reports median ATE and mean RPE-R; the
    rotation-pattern figure uses ``groups[clip_id] = 'orbit'`` and mean RPE-R.

    Args:
        results: :class:`ClipMetrics` of one or several methods.
        groups: clip id -> group name or iterable of names; clips missing from
            it are in no group (counted in ``n_ungrouped``).
        metrics: which of :data:`GROUP_METRICS` to rank.
    """
    results = list(results)
    _check_unique(results)
    for m in metrics:
        if m not in GROUP_METRICS:
            raise InvalidInputError(f"metric {m!r} cannot be ranked; choose from {GROUP_METRICS}")
    members: dict[str, dict[str, list[ClipMetrics]]] = {}
    n_ungrouped = 0
    for r in results:
        tags = groups.get(r.clip_id)
        if tags is None:
            n_ungrouped += 1
            continue
        tags = [tags] if isinstance(tags, str) else list(dict.fromkeys(tags))
        if not tags:
            n_ungrouped += 1
        for t in tags:
            members.setdefault(r.method, {}).setdefault(str(t), []).append(r)
    methods = list(dict.fromkeys(r.method for r in results))
    all_groups = sorted({g for gs in members.values() for g in gs})
    cells = {m: {g: _cell(members[m][g]) for g in all_groups if g in members.get(m, {})} for m in methods}
    easiest: dict = {}
    hardest: dict = {}
    for m in methods:
        easiest[m], hardest[m] = {}, {}
        for metric in metrics:
            vals = [(getattr(c, metric), g) for g, c in cells[m].items() if getattr(c, metric) is not None]
            easiest[m][metric] = min(vals, key=lambda v: v[0])[1] if vals else None
            hardest[m][metric] = max(vals, key=lambda v: v[0])[1] if vals else None
    return GroupTable(methods, all_groups, cells, easiest, hardest, tuple(metrics), n_ungrouped)


@dataclass(frozen=True, eq=False)
class FailureSweep:
    """Failure rate (%) against the ATE threshold, one curve per method.

    ``rates[method]`` is (T,) aligned with ``thresholds`` (T,) metres. A clip
    fails at threshold T when it has no estimate, a constant estimate, or ATE > T.
    """

    thresholds: np.ndarray
    rates: dict

    def to_dict(self) -> dict:
        return {"thresholds": self.thresholds.tolist(), "rates": {m: r.tolist() for m, r in self.rates.items()}}


def failure_sweep(results: Iterable[ClipMetrics], thresholds=None) -> FailureSweep:
    """Sweep the ATE failure threshold (the paper's ATE-distribution figure).

    Args:
        results: :class:`ClipMetrics` of one or several methods.
        thresholds: (T,) metres; default 0 to 3 m in 301 steps.
    """
    t = np.linspace(0.0, 3.0, 301) if thresholds is None else np.asarray(thresholds, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(t)):
        raise InvalidInputError("thresholds must be finite")
    by_method: dict[str, list[float]] = {}
    for r in results:
        bad = (not r.has_estimate) or r.degenerate is not None
        by_method.setdefault(r.method, []).append(math.inf if bad else float(r.ate))
    rates = {m: 100.0 * np.mean(np.asarray(a)[:, None] > t[None, :], axis=0) for m, a in by_method.items()}
    return FailureSweep(t, rates)


def clip_set_signature(clip_ids: Iterable[str]) -> str:
    """SHA-256 (hex) of the sorted, de-duplicated clip ids joined by newlines: two
    reports with the same signature evaluated exactly the same set of clips."""
    ids = sorted({str(c) for c in clip_ids})
    return hashlib.sha256("\n".join(ids).encode("utf-8")).hexdigest()


__all__ = [
    "CONSTANT_ESTIMATE", "ClipMetrics", "FailureSweep", "FailureThresholds", "GROUP_METRICS", "GroupCell",
    "GroupTable", "NO_ESTIMATE", "NO_MATCH", "PAPER_THRESHOLDS", "TOO_FEW_ESTIMATED", "Table1Row",
    "by_group", "clip_set_signature", "evaluate_clip", "failure", "failure_sweep", "rethreshold",
    "summarize", "summarize_methods"
]
