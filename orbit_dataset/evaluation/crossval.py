"""Ground-truth cross-validation (paper Sec. 3.3 and supplement, for release authors): an
independent estimate of a clip, Sim(3)-aligned to the ground truth, must stay within the
per-clip threshold tau(g) and the RPE limits; used by ``orbit metrics --cross-validate`` and
``orbit annotate``'s per-face check."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orbit_dataset.errors import DegenerateTrajectoryError
from orbit_dataset.evaluation.metrics import MIN_GT_STEP, trajectory_metrics
from orbit_dataset.trajectories.container import Trajectory


@dataclass(frozen=True)
class CrossValidation:
    """Result of :func:`cross_validate`.

    Attributes:
        passed: all three checks hold.
        ate: Sim(3)-aligned ATE (m).
        tau: per-clip threshold tau(g) (m, or m^2 with ``squared_tau``).
        rpe_r: paper RPE-r; rpe_t: normalised RPE*-t.
        checks: ``{'ate': ate < ate_factor * tau, 'rpe_r': ..., 'rpe_t': ...}``.
        thresholds: the limits used, same keys.
    """

    passed: bool
    ate: float
    tau: float
    rpe_r: float
    rpe_t: float
    checks: dict
    thresholds: dict


def tau_threshold(gt, *, offset: int = 3, squared: bool = False) -> float:
    """The supplement's per-clip threshold ``tau(g) = median_i ||g_i - g_{i+3}||``.

    The supplement prints the squared norm; since tau is compared with an ATE in
    metres, the default is the plain distance (metres). ``squared=True`` gives
    the literal m^2 value.

    Args:
        gt: (N, 4, 4) poses or :class:`Trajectory`, N > offset.
    """
    g = (gt.poses if isinstance(gt, Trajectory) else Trajectory(np.arange(len(gt)), gt).poses)[:, :3, 3]
    if len(g) <= offset:
        raise DegenerateTrajectoryError(f"tau needs more than {offset} poses; got {len(g)}")
    d2 = np.sum((g[offset:] - g[:-offset]) ** 2, axis=1)
    return float(np.median(d2 if squared else np.sqrt(d2)))


def cross_validate(gt, est, *, ate_factor: float = 2.0, rpe_r_max: float = 0.2, rpe_t_max: float = 1.0,
                   tau_offset: int = 3, squared_tau: bool = False, min_step: float = MIN_GT_STEP) -> CrossValidation:
    """The supplement's GT cross-validation test.

    A rig trajectory ``gt`` is verified by a perspective-crop trajectory ``est``
    (e.g. ORB-SLAM2 on a cube face, already in correspondence) when all of

    * ``ATE(g, e) < ate_factor * tau(g)`` (Sim(3)-aligned ATE, :func:`tau_threshold`),
    * ``RPE-r(g, e) < rpe_r_max`` (:func:`~orbit_dataset.evaluation.metrics.rpe_r_paper`),
    * ``RPE*-t(g, e) < rpe_t_max`` (:func:`~orbit_dataset.evaluation.metrics.rpe_t_paper`,
      normalised: eq. 2 already divides by the GT step)

    hold. A constant estimate never passes.

    Args:
        gt, est: (N, 4, 4) poses or :class:`Trajectory` in correspondence, N > tau_offset.
    """
    m = trajectory_metrics(gt, est, min_step=min_step, evo_variants=False)
    tau = tau_threshold(gt, offset=tau_offset, squared=squared_tau)
    limits = {"ate": ate_factor * tau, "rpe_r": rpe_r_max, "rpe_t": rpe_t_max}
    checks = {"ate": m.ate < limits["ate"] and m.alignment.degenerate is None,
              "rpe_r": m.rpe_r < rpe_r_max, "rpe_t": m.rpe_t_star < rpe_t_max}
    return CrossValidation(all(checks.values()), m.ate, tau, m.rpe_r, m.rpe_t_star, checks, limits)
