"""Trajectory metrics of the ORBIT paper (ATE, RPE-t, RPE-r) and evo-compatible
variants (APE, RPE). Pure numpy/scipy, vectorised over poses. The failure rule,
the supplement's GT cross-validation and the tables are in
:mod:`orbit_dataset.evaluation.scoring`.

Conventions (:mod:`orbit_dataset.conventions`): poses are ``world_from_camera``
(N, 4, 4), metres; angles inside metrics are radians. ``gt`` and ``est`` are in
correspondence (pose i of one goes with pose i of the other): use
:func:`orbit_dataset.trajectories.associate` (evo's rule) or
:func:`orbit_dataset.trajectories.match_to_frames` (the paper's fill rule) first.

Choices the paper leaves open (docs/metrics.md, section *Metrics*, "Choices the paper leaves open"):

* **Means, not sums.** Eqs. (1)-(3) are written as square roots of *sums*; a sum
  grows with clip length, so a fixed threshold (0.4, 0.2, 1.0) would mean
  different things on 150- and 1000-frame clips. Here every sum is a mean:
  ATE is the RMSE (evo's ``rmse``), RPE-t = sqrt(mean |.|), RPE-r = sqrt(mean angle).
* **Alignment.** The estimate is Sim(3)-aligned to the GT with Umeyama over all
  poses (evo ``-a -s``) before ATE and RPE-t; RPE-r is invariant to it.
* **RPE-t guard.** Steps whose GT length is <= ``min_step`` (default 1e-6 m) are
  left out of RPE-t (eq. 2 divides by the GT step).
* **RPE-r.** acos argument clamped to [-1, 1]; radians.
* **Degenerate estimates.** A constant estimate (all centres equal) has no
  Umeyama solution; the least-squares limit is scale 0 (every aligned centre at
  the GT centroid), which is what is returned, with ``degenerate =
  'constant_estimate'``. A collinear estimate is aligned normally (its residual is
  well defined). A GT that never moves, or fewer than 2 poses, raises
  :class:`~orbit_dataset.errors.DegenerateTrajectoryError`.

The alignment (:class:`Similarity`, :func:`umeyama`, :func:`fit_alignment`) is in
:mod:`orbit_dataset.evaluation.alignment` and re-exported here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from orbit_dataset.errors import DegenerateTrajectoryError, InvalidInputError
from orbit_dataset.evaluation.alignment import (
    ALIGNMENTS,
    Similarity,
    fit_alignment,
    fit_similarity,
    paired_poses,
    umeyama,
)
from orbit_dataset.geometry.rotations import rotation_angle
from orbit_dataset.messages import show_value

#: evo PoseRelation values that :func:`rpe_evo` supports (:func:`ape` is translation_part).
POSE_RELATIONS = ("translation_part", "rotation_angle_rad", "rotation_angle_deg", "rotation_part",
                  "full_transformation", "point_distance", "point_distance_error_ratio")

#: GT steps at most this long (metres) are left out of RPE-t (eq. 2 divides by them).
MIN_GT_STEP = 1e-6


# --------------------------------------------------------------------------- #
# Error statistics (evo's StatisticsType)
# --------------------------------------------------------------------------- #


@dataclass(frozen=True, eq=False)
class ErrorStats:
    """Per-pose (APE) or per-pair (RPE) errors and evo's statistics of them.

    Attributes:
        errors: (K,) errors (unit given by ``unit``).
        unit: ``'m'``, ``'rad'``, ``'deg'``, ``'%'`` or ``''``.
        pairs: (K, 2) index pairs (RPE) or None (APE).
        alignment: the similarity applied to the estimate first.
    """

    errors: np.ndarray
    unit: str
    pairs: np.ndarray | None = None
    alignment: Similarity | None = None

    @property
    def rmse(self) -> float:
        return math.sqrt(float(np.mean(self.errors**2)))

    @property
    def mean(self) -> float:
        return float(np.mean(self.errors))

    @property
    def median(self) -> float:
        return float(np.median(self.errors))

    @property
    def std(self) -> float:
        """Population standard deviation (ddof = 0), as evo."""
        return float(np.std(self.errors))

    @property
    def min(self) -> float:
        return float(np.min(self.errors))

    @property
    def max(self) -> float:
        return float(np.max(self.errors))

    @property
    def sse(self) -> float:
        return float(np.sum(self.errors**2))

    def stats(self) -> dict[str, float]:
        """``{'rmse', 'mean', 'median', 'std', 'min', 'max', 'sse'}`` like evo's
        ``get_all_statistics``."""
        return {k: getattr(self, k) for k in ("rmse", "mean", "median", "std", "min", "max", "sse")}


# --------------------------------------------------------------------------- #
# ATE / APE
# --------------------------------------------------------------------------- #


def ape(gt, est, *, align: str = "sim3") -> ErrorStats:
    """Absolute position error per pose after aligning ``est`` to ``gt``.

    ``errors[i] = ||g_i - (s R e_i + t)||`` (metres), the camera-centre distance;
    this is evo's APE with ``pose_relation=translation_part``.

    Args:
        gt, est: (N, 4, 4) world_from_camera poses or :class:`Trajectory`, N >= 2,
            in correspondence.
        align: see :func:`fit_alignment`; ``'sim3'`` reproduces ``evo_ape -a -s``.

    Returns:
        :class:`ErrorStats` (unit ``'m'``) with the alignment used.
    """
    g, e = paired_poses(gt, est)
    sim = fit_similarity(g[:, :3, 3], e[:, :3, 3], align)
    err = np.linalg.norm(g[:, :3, 3] - sim.apply_points(e[:, :3, 3]), axis=1)
    return ErrorStats(err, "m", None, sim)


def ate(gt, est, *, align: str = "sim3") -> float:
    """Absolute trajectory error, paper eq. (1) as an RMSE (metres).

    ``ATE = sqrt(mean_i ||g_i - (s R e_i + t)||^2)`` with (s, R, t) the Umeyama
    Sim(3) alignment of the estimated camera centres e to the GT centres g.
    The paper writes a sum; the mean (RMSE) keeps the value independent of the
    clip length and equals evo's ``evo_ape ... -a -s`` rmse.

    Args:
        gt, est: (N, 4, 4) world_from_camera poses or :class:`Trajectory`, N >= 2.
        align: ``'sim3'`` (default, the paper), or another :data:`ALIGNMENTS` mode.

    Returns:
        ATE in metres. Two poses give 0 (a similarity fits two points exactly).
        A constant estimate gives the RMS distance of the GT centres to their
        centroid (see module docstring).
    """
    return ape(gt, est, align=align).rmse


# --------------------------------------------------------------------------- #
# The paper's RPE
# --------------------------------------------------------------------------- #


def _rpe_t_positions(g_pos, e_pos, delta: int, normalized: bool, min_step: float) -> tuple[float, int]:
    dg = np.sum((g_pos[delta:] - g_pos[:-delta]) ** 2, axis=1)
    de = np.sum((e_pos[delta:] - e_pos[:-delta]) ** 2, axis=1)
    if not normalized:
        return math.sqrt(float(np.mean(np.abs(dg - de)))), len(dg)
    use = dg > min_step**2
    n = int(use.sum())
    if n == 0:
        raise DegenerateTrajectoryError(
            f"no GT step of {delta} frame(s) is longer than min_step={min_step} m, so the normalised "
            "RPE-t (paper eq. 2) is undefined; the ground truth does not move"
        )
    return math.sqrt(float(np.mean(np.abs(dg[use] - de[use]) / dg[use]))), n


def _rotation_errors(g_rot: np.ndarray, e_rot: np.ndarray, delta: int) -> np.ndarray:
    """(N - d, 3, 3) matrices conjugate to ``(G_i^T G_{i+d})^T (E_i^T E_{i+d})``.

    With ``M_i = G_i E_i^T``, ``G_{i+d} [(G_i^T G_{i+d})^T (E_i^T E_{i+d})] G_{i+d}^T
    = M_i M_{i+d}^T``: same rotation angle and trace, two batched products
    instead of four. Any global rotation of the estimate cancels in ``M_i M_{i+d}^T``.
    """
    m = g_rot @ np.swapaxes(e_rot, 1, 2)
    return m[:-delta] @ np.swapaxes(m[delta:], 1, 2)


def _angle_atan2(r: np.ndarray) -> np.ndarray:
    """Rotation angle of (K, 3, 3) rotations, accurate at 0 and pi (atan2 of the
    antisymmetric part and the trace), as the norm of scipy's rotation vector."""
    sin2 = np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], axis=1)
    cos2 = np.trace(r, axis1=1, axis2=2) - 1.0
    return np.arctan2(np.linalg.norm(sin2, axis=1), cos2)


def _check_delta(delta, n: int) -> int:
    if int(delta) != delta or delta < 1:
        raise InvalidInputError(f"delta must be a positive integer number of frames; got {show_value(delta)}")
    if delta >= n:
        raise DegenerateTrajectoryError(f"delta={delta} frames leaves no pair among {n} poses")
    return int(delta)


def rpe_t_paper(gt, est, *, delta: int = 1, align: str = "sim3", normalized: bool = True,
                min_step: float = MIN_GT_STEP) -> float:
    """Relative translation error, paper eq. (2), as a mean.

    ``RPE-t = sqrt( mean_i | (||g_i - g_{i+d}||^2 - ||e_i - e_{i+d}||^2) / ||g_i - g_{i+d}||^2 | )``
    over the steps with ``||g_i - g_{i+d}|| > min_step``; ``e`` are the camera
    centres of the estimate after ``align`` (Sim(3) by default: only its scale
    matters). Dimensionless; 0 when every step has the right length, 1 for a
    constant estimate. This normalised form is the supplement's RPE*-t; the RPE-T
    of the paper's Table 1 (and of :mod:`orbit_dataset.evaluation.scoring`) is the
    undivided ``normalized=False`` (see docs/metrics.md, "Choices the paper leaves open").

    Args:
        gt, est: (N, 4, 4) poses or :class:`Trajectory`, N >= 2, in correspondence.
        delta: frame step d (the paper: 1).
        align: see :func:`fit_alignment`.
        normalized: False drops the division: ``sqrt(mean | ||dg||^2 - ||de||^2 |)``
            in metres (no step is left out).
        min_step: GT steps at most this long (m) are skipped when normalised.

    Raises:
        DegenerateTrajectoryError: N < 2, or no GT step longer than ``min_step``.
    """
    g, e = paired_poses(gt, est)
    d = _check_delta(delta, len(g))
    sim = fit_similarity(g[:, :3, 3], e[:, :3, 3], align)
    return _rpe_t_positions(g[:, :3, 3], sim.apply_points(e[:, :3, 3]), d, normalized, min_step)[0]


def rpe_r_paper(gt, est, *, delta: int = 1) -> float:
    """Relative rotation error, paper eq. (3), as a mean.

    ``RPE-r = sqrt( mean_i acos( clip((tr((G_i^T G_{i+d})^T (E_i^T E_{i+d})) - 1) / 2, -1, 1) ) )``
    with G, E the world_from_camera rotations; the angle is in radians, so the
    value is the square root of the mean per-step angle error in radians (a
    threshold of 0.4 is a mean angle of 0.16 rad = 9.2 deg). Any global rotation
    of the estimate cancels, so no alignment is needed.

    Args:
        gt, est: (N, 4, 4) poses or :class:`Trajectory`, N >= 2, in correspondence.
        delta: frame step d (the paper: 1).
    """
    g, e = paired_poses(gt, est)
    d = _check_delta(delta, len(g))
    return math.sqrt(float(np.mean(rotation_angle(_rotation_errors(g[:, :3, :3], e[:, :3, :3], d)))))


# --------------------------------------------------------------------------- #
# evo-compatible RPE
# --------------------------------------------------------------------------- #


def _pairs_by_index(n: int, delta: int, all_pairs: bool) -> np.ndarray:
    if all_pairs:
        i = np.arange(0, max(n - delta, 0))
        return np.stack([i, i + delta], axis=1)
    ids = np.arange(0, n, delta)
    return np.stack([ids[:-1], ids[1:]], axis=1)


def _pairs_by_path(pos: np.ndarray, delta: float, tol: float, all_pairs: bool) -> np.ndarray:
    steps = np.linalg.norm(pos[1:] - pos[:-1], axis=1)
    if all_pairs:
        dist = np.concatenate([[0.0], np.cumsum(steps)])
        pairs = []
        for i in range(len(dist) - 1):
            ahead = dist[i + 1:] - dist[i]
            k = int(np.argmin(np.abs(ahead - delta)))
            if abs(ahead[k] - delta) <= tol:
                pairs.append((i, k + i + 1))
        return np.array(pairs, dtype=np.int64).reshape(-1, 2)
    ids, path = [0], 0.0
    for i, step in enumerate(steps.tolist(), start=1):  # evo's sequential reset rule
        path += step
        if path >= delta:
            ids.append(i)
            path = 0.0
    ids = np.array(ids)
    return np.stack([ids[:-1], ids[1:]], axis=1)


def rpe_evo(gt, est, *, delta: float = 1, unit: str = "frames", pose_relation: str = "translation_part",
            all_pairs: bool = False, pairs_from_reference: bool = False, rel_delta_tol: float = 0.1,
            align: str = "none") -> ErrorStats:
    """Relative pose error exactly as evo's ``metrics.RPE`` (``evo_rpe``).

    For each pair (i, j): ``E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`` with Q the GT and P
    the (aligned) estimate; ``translation_part`` -> ||t(E)|| (m),
    ``rotation_angle_rad`` -> |log R(E)| (rad), ``rotation_angle_deg``,
    ``rotation_part`` -> ||R(E) - I||_F, ``full_transformation`` -> ||E - I||_F,
    ``point_distance`` -> | ||q_i - q_j|| - ||p_i - p_j|| | (m),
    ``point_distance_error_ratio`` -> that / ||q_i - q_j|| * 100 (%, zero GT
    distances skipped).

    Pairs (evo's ``id_pairs_from_delta``): ``unit='frames'``: (0, d), (d, 2d), ...
    or, with ``all_pairs``, (i, i + d) for every i; ``unit='meters'``: pairs
    ``delta`` metres of travelled path apart (tolerance ``delta * rel_delta_tol``
    with ``all_pairs``), found on the estimate unless ``pairs_from_reference``.

    Args:
        gt, est: (N, 4, 4) poses or :class:`Trajectory`, in correspondence.
        align: applied to ``est`` first: ``'none'`` (evo_rpe default), ``'se3'``
            (``-a``), ``'sim3'`` (``-a -s``), ``'scale'`` (``-s``).

    Returns:
        :class:`ErrorStats`; ``.rmse``, ``.mean``, ... equal evo's statistics.
    """
    g, e = paired_poses(gt, est)
    if pose_relation not in POSE_RELATIONS:
        raise InvalidInputError(f"pose_relation must be one of {POSE_RELATIONS}; got {pose_relation!r}")
    sim = fit_similarity(g[:, :3, 3], e[:, :3, 3], align)
    e = sim.apply_poses(e)
    if unit == "frames":
        if int(delta) != delta or delta < 1:
            raise InvalidInputError(f"delta must be a positive integer for unit='frames'; got {show_value(delta)}")
        pairs = _pairs_by_index(len(g), int(delta), all_pairs)
    elif unit in ("meters", "m"):
        if not delta > 0:
            raise InvalidInputError(f"delta must be positive metres; got {show_value(delta)}")
        pairs = _pairs_by_path((g if pairs_from_reference else e)[:, :3, 3], float(delta),
                               float(delta) * rel_delta_tol, all_pairs)
    else:
        raise InvalidInputError(f"unit must be 'frames' or 'meters'; got {unit!r}")
    if len(pairs) == 0:
        raise DegenerateTrajectoryError(
            f"delta = {delta} ({unit}) gives no pose pair among {len(g)} poses; use a smaller delta"
        )
    i, j = pairs[:, 0], pairs[:, 1]
    if pose_relation in ("point_distance", "point_distance_error_ratio"):
        dq = np.linalg.norm(g[i, :3, 3] - g[j, :3, 3], axis=1)
        dp = np.linalg.norm(e[i, :3, 3] - e[j, :3, 3], axis=1)
        err = np.abs(dq - dp)
        if pose_relation == "point_distance":
            return ErrorStats(err, "m", pairs, sim)
        nz = dq != 0
        return ErrorStats(err[nz] / dq[nz] * 100.0, "%", pairs[nz], sim)
    err_pose = _relative_error_poses(g, e, i, j)
    if pose_relation == "translation_part":
        return ErrorStats(np.linalg.norm(err_pose[:, :3, 3], axis=1), "m", pairs, sim)
    if pose_relation in ("rotation_angle_rad", "rotation_angle_deg"):
        ang = Rotation.from_matrix(err_pose[:, :3, :3]).magnitude()
        if pose_relation == "rotation_angle_deg":
            return ErrorStats(np.rad2deg(ang), "deg", pairs, sim)
        return ErrorStats(ang, "rad", pairs, sim)
    if pose_relation == "rotation_part":
        return ErrorStats(np.linalg.norm(err_pose[:, :3, :3] - np.eye(3), axis=(1, 2)), "", pairs, sim)
    return ErrorStats(np.linalg.norm(err_pose - np.eye(4), axis=(1, 2)), "", pairs, sim)


def _relative_error_poses(g: np.ndarray, e: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(K, 4, 4) ``E_k = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`` for pose stacks Q = g, P = e."""

    def rel(p):
        ri_t = np.swapaxes(p[i, :3, :3], 1, 2)
        r = ri_t @ p[j, :3, :3]
        t = (ri_t @ (p[j, :3, 3] - p[i, :3, 3])[:, :, None])[:, :, 0]
        return r, t

    rq, tq = rel(g)
    rp, tp = rel(e)
    rq_t = np.swapaxes(rq, 1, 2)
    out = np.zeros((len(i), 4, 4))
    out[:, :3, :3] = rq_t @ rp
    out[:, :3, 3] = (rq_t @ (tp - tq)[:, :, None])[:, :, 0]
    out[:, 3, 3] = 1.0
    return out


# --------------------------------------------------------------------------- #
# Everything at once (one alignment, shared products)
# --------------------------------------------------------------------------- #


@dataclass(frozen=True, eq=False)
class TrajectoryMetrics:
    """The paper's metrics and evo's delta-1 RPE for one trajectory pair.

    Attributes:
        ate: :func:`ate` (m). rpe_t: ``rpe_t_paper(..., normalized=False)`` (m), the
        RPE-T of the paper's Table 1. rpe_t_star: :func:`rpe_t_paper` (normalised,
        dimensionless), the supplement's RPE*-t.
        rpe_r: :func:`rpe_r_paper`. rpe_t_evo: ``rpe_evo(..., align='sim3').rmse``
        (m). rpe_r_evo: ``rpe_evo(..., pose_relation='rotation_angle_rad',
        align='sim3').rmse`` (rad; None unless ``evo_variants``).
        alignment: the Sim(3) applied to the estimate.
        n_rpe_t_steps: steps used by RPE*-t (longer than ``min_step``).
    """

    ate: float
    rpe_t: float
    rpe_r: float
    rpe_t_evo: float | None
    rpe_r_evo: float | None
    alignment: Similarity
    n_rpe_t_steps: int
    rpe_t_star: float


def trajectory_metrics(gt, est, *, min_step: float = MIN_GT_STEP, evo_variants: bool = True) -> TrajectoryMetrics:
    """ATE, RPE-t, RPE-r (paper, delta 1) and evo's delta-1 RPE rmse, sharing one
    Sim(3) alignment; the same numbers as the separate functions, faster.

    Args:
        gt, est: (N, 4, 4) world_from_camera poses or :class:`Trajectory`, N >= 2,
            in correspondence.
    """
    g, e = paired_poses(gt, est)
    g_pos, e_raw = g[:, :3, 3], e[:, :3, 3]
    sim = fit_similarity(g_pos, e_raw, "sim3")
    e_pos = sim.apply_points(e_raw)
    ate_v = math.sqrt(float(np.mean(np.sum((g_pos - e_pos) ** 2, axis=1))))
    rpe_t, _ = _rpe_t_positions(g_pos, e_pos, 1, False, min_step)
    rpe_t_star, n_steps = _rpe_t_positions(g_pos, e_pos, 1, True, min_step)
    rot_err = _rotation_errors(g[:, :3, :3], e[:, :3, :3], 1)
    rpe_r = math.sqrt(float(np.mean(rotation_angle(rot_err))))
    rpe_t_evo = rpe_r_evo = None
    if evo_variants:
        # t(E) = R(Q_rel)^T (t(P_rel) - t(Q_rel)); its norm is ||t(P_rel) - t(Q_rel)||, with
        # t(P_rel) = (R_a E_i)^T (s R_a (e_{i+1} - e_i)) = s E_i^T (e_{i+1} - e_i).
        tq = np.sum(g[:-1, :3, :3] * np.diff(g_pos, axis=0)[:, :, None], axis=1)
        tp = sim.scale * np.sum(e[:-1, :3, :3] * np.diff(e_raw, axis=0)[:, :, None], axis=1)
        rpe_t_evo = math.sqrt(float(np.mean(np.sum((tp - tq) ** 2, axis=1))))
        rpe_r_evo = math.sqrt(float(np.mean(_angle_atan2(rot_err) ** 2)))
    return TrajectoryMetrics(ate_v, rpe_t, rpe_r, rpe_t_evo, rpe_r_evo, sim, n_steps, rpe_t_star)


__all__ = [
    "ALIGNMENTS", "ErrorStats", "MIN_GT_STEP", "POSE_RELATIONS", "Similarity", "TrajectoryMetrics", "ape", "ate",
    "fit_alignment", "rpe_evo", "rpe_r_paper", "rpe_t_paper", "trajectory_metrics", "umeyama",
]
