"""Aligning an estimated trajectory to the ground truth: Umeyama's least-squares
similarity (Sim(3), SE(3) or scale only) over the camera centres. Pure
numpy; used by :mod:`orbit_dataset.evaluation.metrics` (which re-exports every public name
here).

Conventions (:mod:`orbit_dataset.conventions`): poses are ``world_from_camera``
(N, 4, 4), metres; ``gt`` and ``est`` are in correspondence (pose i of one goes
with pose i of the other).

Degenerate inputs: a constant estimate (all centres equal) has no Umeyama
solution; the least-squares limit is scale 0 (every aligned centre at the GT
centroid), which is what is returned, with ``degenerate = 'constant_estimate'``.
A collinear estimate is aligned normally (its residual is well defined). A GT
that never moves raises :class:`~orbit_dataset.errors.DegenerateTrajectoryError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orbit_dataset.errors import DegenerateTrajectoryError, InvalidInputError
from orbit_dataset.geometry.rotations import check_pose
from orbit_dataset.geometry.similarity import similarity_apply_poses, similarity_matrix
from orbit_dataset.trajectories.container import Trajectory

#: Alignment modes: 'sim3' = evo ``-a -s``, 'se3' = ``-a``, 'scale' = ``-s``, 'none'.
ALIGNMENTS = ("sim3", "se3", "scale", "none")

# Spread (RMS distance to the centroid, relative to the coordinates' magnitude)
# below which a point set counts as a single point.
_CONSTANT_RTOL = 1e-12


@dataclass(frozen=True, eq=False)
class Similarity:
    """A similarity ``x -> scale * rotation @ x + translation`` (dst_from_src).

    Attributes:
        rotation: (3, 3) proper rotation.
        translation: (3,) metres.
        scale: >= 0 (0 only for the constant-estimate limit).
        degenerate: None, or ``'constant_estimate'`` when the source points were
            all equal and the alignment is the least-squares limit.
    """

    rotation: np.ndarray
    translation: np.ndarray
    scale: float = 1.0
    degenerate: str | None = None

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) ``[s R | t; 0 1]``."""
        return similarity_matrix(self.rotation, self.translation, self.scale)

    def apply_points(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) points -> (..., 3) ``s R p + t``."""
        return self.scale * (np.asarray(points, dtype=np.float64) @ self.rotation.T) + self.translation

    def apply_poses(self, poses: np.ndarray) -> np.ndarray:
        """(N, 4, 4) world_from_camera -> aligned poses: rotation ``R @ R_i``, centre
        ``s R c_i + t`` (scale acts on translations only, as in evo, so the result
        stays rigid)."""
        return similarity_apply_poses(self.rotation, self.translation, self.scale, poses)


def _spread(points: np.ndarray, mean: np.ndarray) -> float:
    return float(np.mean(np.sum((points - mean) ** 2, axis=1)))


def _is_constant(points: np.ndarray, var: float) -> bool:
    magnitude = max(1.0, float(np.abs(points).max(initial=0.0)))
    return math.sqrt(var) <= _CONSTANT_RTOL * magnitude


def umeyama(src: np.ndarray, dst: np.ndarray, with_scale: bool = True) -> Similarity:
    """Least-squares similarity mapping ``src`` onto ``dst`` (Umeyama 1991).

    Minimises ``sum_i ||dst_i - (s R src_i + t)||^2`` with R a proper rotation
    (the reflection fix of eq. 43). Same formulas as evo's
    ``geometry.umeyama_alignment`` (population covariance, scale =
    trace(D S) / var(src)), but points are rows here and collinear inputs are
    accepted (the residual is unique even though R is not).

    Args:
        src: (N, 3) points to move (estimate camera centres).
        dst: (N, 3) target points (GT camera centres).
        with_scale: estimate s (Sim(3)); else s = 1 (SE(3)).

    Returns:
        :class:`Similarity` dst_from_src. If all ``src`` points coincide the
        problem has no unique solution; the returned similarity is the
        least-squares limit (scale 0 for Sim(3), identity rotation for SE(3)),
        mapping every source point to the centroid of ``dst``, flagged
        ``degenerate='constant_estimate'``.

    Raises:
        InvalidInputError: shapes differ, N < 1, or non-finite values.
        DegenerateTrajectoryError: all ``dst`` points coincide (a GT that does
            not move defines no alignment) while ``src`` does not.
    """
    x = np.asarray(src, dtype=np.float64)
    y = np.asarray(dst, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or x.shape != y.shape or len(x) == 0:
        raise InvalidInputError(f"umeyama needs two (N, 3) arrays with N >= 1; got {x.shape} and {y.shape}")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise InvalidInputError("umeyama: points contain NaN or inf")
    mx, my = x.mean(axis=0), y.mean(axis=0)
    var_x = _spread(x, mx)
    if _is_constant(x, var_x):
        scale = 0.0 if with_scale else 1.0
        return Similarity(np.eye(3), my - scale * mx, scale, "constant_estimate")
    if _is_constant(y, _spread(y, my)):
        raise DegenerateTrajectoryError(
            "the target (ground-truth) camera centres all coincide, so no alignment is defined; "
            "ATE and RPE-t need a ground truth that moves"
        )
    cov = (y - my).T @ (x - mx) / len(x)
    u, d, vt = np.linalg.svd(cov)
    s = np.ones(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0.0:
        s[2] = -1.0
    r = (u * s) @ vt
    scale = float(np.dot(d, s) / var_x) if with_scale else 1.0
    return Similarity(r, my - scale * (r @ mx), scale)


def _as_poses(x, name: str) -> np.ndarray:
    if isinstance(x, Trajectory):
        return x.poses
    return check_pose(np.asarray(x, dtype=np.float64), name=name)


def paired_poses(gt, est, min_poses: int = 2) -> tuple[np.ndarray, np.ndarray]:
    g, e = _as_poses(gt, "gt"), _as_poses(est, "est")
    if g.ndim != 3 or e.shape != g.shape:
        raise InvalidInputError(
            f"gt and est must be (N, 4, 4) stacks in correspondence; got {g.shape} and {e.shape} "
            "(associate them first: trajectory_io.associate or match_to_frames)"
        )
    if len(g) < min_poses:
        raise DegenerateTrajectoryError(
            f"need at least {min_poses} poses in correspondence; got {len(g)} "
            "(one pose carries no trajectory shape and no relative motion)"
        )
    return g, e


def fit_alignment(gt, est, align: str = "sim3") -> Similarity:
    """The similarity that aligns ``est`` to ``gt`` (Umeyama over all camera centres).

    Args:
        gt, est: (N, 4, 4) poses or :class:`Trajectory`, in correspondence.
        align: ``'sim3'`` (evo ``-a -s``), ``'se3'`` (``-a``), ``'scale'``
            (``-s``: Umeyama's scale only, rotation I and translation 0) or
            ``'none'`` (identity).
    """
    g, e = paired_poses(gt, est, 1)
    return fit_similarity(g[:, :3, 3], e[:, :3, 3], align)


def fit_similarity(g_pos: np.ndarray, e_pos: np.ndarray, align: str) -> Similarity:
    if align == "none":
        return Similarity(np.eye(3), np.zeros(3), 1.0)
    if align not in ALIGNMENTS:
        raise InvalidInputError(f"align must be one of {ALIGNMENTS}; got {align!r}")
    sim = umeyama(e_pos, g_pos, with_scale=align in ("sim3", "scale"))
    if align == "scale":
        return Similarity(np.eye(3), np.zeros(3), sim.scale, sim.degenerate)
    return sim
