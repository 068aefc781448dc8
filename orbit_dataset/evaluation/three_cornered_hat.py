"""How wrong is the ground truth itself? The three-cornered hat over relative rotations.

When an independent reconstruction disagrees with the ground truth, the disagreement mixes both
errors. With *two* independent reconstructions ``a`` and ``b`` of the same motion, the three
pairwise disagreements separate them (the "three-cornered hat" of clock metrology): with
independent, zero-mean errors of mean squares ``s_gt``, ``s_a`` and ``s_b``,

    E|gt - a|^2 = s_gt + s_a,   E|gt - b|^2 = s_gt + s_b,   E|a - b|^2 = s_a + s_b,

so ``s_gt = (E|gt - a|^2 + E|gt - b|^2 - E|a - b|^2) / 2``, and likewise for ``a`` and ``b``.

What is compared: the relative rotation ``rig_i_from_rig_j`` (``j = i + gap``) of each trajectory,
``R(i)^T R(j)`` where ``R`` is the rotation of ``world_from_rig`` (:mod:`orbit_dataset.conventions`).
A change of world frame or of scale leaves it unchanged, so nothing is aligned. The difference of two
of them is the geodesic angle of ``rel_1^T rel_2`` (degrees; its rotation vector's norm). Each
reconstruction of a camera fixed on the rig (``world_from_camera @ camera_from_rig``) gives
``world_from_rig``.

Caveats, recorded with the result rather than hidden: errors the three share (rolling shutter, a
stitching seam, the same pixels seen by all three) cancel and are not counted; a negative variance
estimate means the independence assumption or the sample does not hold (reported as it is, with
``sigma`` NaN).

Pure numpy / scipy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from orbit_dataset.errors import InvalidInputError

#: The three estimators, in the order of every tuple below.
NAMES = ("gt", "a", "b")
#: Percentile of the bootstrap taken as the upper bound: on simulated 150-frame clips the 99th
#: percentile covers the true error in about 90% of clips (the 95th only in about 80%: with ~15 blocks
#: the bootstrap is too narrow); tests/orbit_dataset/evaluation/test_three_cornered_hat.py.
UPPER_PERCENTILE = 99.0


@dataclass(frozen=True)
class HatEstimate:
    """The three-cornered hat at one frame ``gap`` over ``n_pairs`` pairs present in all three.

    ``rms_deg``: RMS disagreement of (gt, a), (gt, b), (a, b); ``median_deg``: their medians;
    ``variance_deg2``: each estimator's own mean-square error (gt, a, b), possibly negative;
    ``sigma_deg``: its square root (NaN where negative); ``sigma_upper_deg``: the
    :data:`UPPER_PERCENTILE` percentile of each ``sigma`` over a moving-block bootstrap of the pairs
    (blocks of ``gap`` pairs, since overlapping pairs share frames; 0 where even that variance is
    negative), an upper bound that holds about 9 times in 10."""

    gap: int
    n_pairs: int
    rms_deg: tuple[float, float, float]
    median_deg: tuple[float, float, float]
    variance_deg2: tuple[float, float, float]
    sigma_deg: tuple[float, float, float]
    sigma_upper_deg: tuple[float, float, float]

    def to_dict(self) -> dict:
        pairs = ("gt_vs_a", "gt_vs_b", "a_vs_b")
        return {"gap": self.gap, "n_pairs": self.n_pairs,
                "rms_deg": dict(zip(pairs, self.rms_deg)), "median_deg": dict(zip(pairs, self.median_deg)),
                "variance_deg2": dict(zip(NAMES, self.variance_deg2)), "sigma_deg": dict(zip(NAMES, self.sigma_deg)),
                "sigma_upper_deg": dict(zip(NAMES, self.sigma_upper_deg))}


def _rotations(r, name: str) -> np.ndarray:
    a = np.asarray(r, dtype=np.float64)
    if a.ndim != 3 or a.shape[1:] not in ((3, 3), (4, 4)):
        raise InvalidInputError(f"{name} must be (N, 3, 3) rotations or (N, 4, 4) world_from_rig poses; got {a.shape}")
    return a[:, :3, :3]


def relative_differences(r1, r2, gap: int, present=None) -> np.ndarray:
    """Angles (degrees) between ``r1``'s and ``r2``'s relative rotations ``R(i)^T R(i + gap)`` for the
    first frames ``i`` in ``present`` (default: every pair of both)."""
    r1, r2 = _rotations(r1, "r1"), _rotations(r2, "r2")
    i = np.arange(len(r1) - gap) if present is None else np.asarray(present)
    rel1 = np.einsum("nji,njk->nik", r1[i], r1[i + gap])
    rel2 = np.einsum("nji,njk->nik", r2[i], r2[i + gap])
    return np.degrees(Rotation.from_matrix(np.einsum("nji,njk->nik", rel1, rel2)).magnitude())


def _variances(sq: np.ndarray) -> np.ndarray:
    """(3, ...) mean squares of (gt-a, gt-b, a-b) -> (3, ...) variances of (gt, a, b)."""
    return np.stack([(sq[0] + sq[1] - sq[2]) / 2, (sq[0] + sq[2] - sq[1]) / 2, (sq[1] + sq[2] - sq[0]) / 2])


def three_cornered_hat(gt, a, b, gap: int, *, bootstrap: int = 2000, seed: int = 0) -> HatEstimate:
    """Each trajectory's own error in relative rotation at ``gap``, from the three pairwise disagreements.

    Args:
        gt, a, b: (N, 3, 3) rotations or (N, 4, 4) poses, ``world_from_rig`` of the same N frames
            (each in its own world frame and scale); rows of frames a reconstruction did not
            register are NaN.
        gap: frames between the two frames of a pair, >= 1.
        bootstrap, seed: resamples (and their seed) of the moving-block bootstrap of the upper bounds.

    Returns:
        A :class:`HatEstimate` over the pairs whose two frames all three have.
    """
    rots = [_rotations(x, n) for x, n in zip((gt, a, b), NAMES)]
    if len({len(r) for r in rots}) != 1:
        raise InvalidInputError(f"gt, a and b must cover the same frames; got {[len(r) for r in rots]} frames")
    if isinstance(gap, bool) or not isinstance(gap, (int, np.integer)) or gap < 1:
        raise InvalidInputError(f"gap must be a whole number of frames >= 1; got {gap!r}")
    n = len(rots[0])
    ok = np.logical_and.reduce([np.isfinite(r).all(axis=(1, 2)) for r in rots])
    i = np.arange(max(0, n - gap))
    i = i[ok[i] & ok[i + gap]]
    if len(i) < 2:
        raise InvalidInputError(f"only {len(i)} pair(s) at gap {gap} are in all three trajectories; the hat "
                                "needs at least 2 (a longer range, or a smaller gap)")
    d = [relative_differences(rots[0], rots[1], gap, i), relative_differences(rots[0], rots[2], gap, i),
         relative_differences(rots[1], rots[2], gap, i)]
    sq = np.stack(d) ** 2
    ms = sq.mean(axis=1)
    var = _variances(ms)
    # moving-block bootstrap: blocks of `gap` consecutive pairs, drawn with replacement
    m = len(i)
    block = min(int(gap), m)
    rng = np.random.default_rng(seed)
    starts = rng.integers(0, m - block + 1, size=(int(bootstrap), -(-m // block)))
    idx = (starts[..., None] + np.arange(block)).reshape(int(bootstrap), -1)[:, :m]
    boot = _variances(sq[:, idx].mean(axis=2))  # (3, bootstrap)
    upper = np.sqrt(np.clip(np.percentile(boot, UPPER_PERCENTILE, axis=1), 0, None))
    return HatEstimate(int(gap), m, tuple(float(math.sqrt(x)) for x in ms), tuple(float(np.median(x)) for x in d),
                       tuple(float(v) for v in var), tuple(math.sqrt(v) if v >= 0 else math.nan for v in var),
                       tuple(float(u) for u in upper))
