"""The similarity between two frames in which the same poses were estimated (pure numpy).

Two reconstructions that share frames (e.g. overlapping windows of a long video) estimate the
same ``world_from_rig`` poses in two world frames that differ by a similarity ``a_from_b``:
``world_a_from_rig = S(a_from_b) @ world_b_from_rig`` with the rotation acting on orientations and
``x -> s R x + t`` on centres. Unlike Umeyama on the centres alone, the rotation is taken from the
orientations, so it is well defined for a straight, collinear path, the usual case for a short
stretch of video.

Conventions (:mod:`orbit_dataset.conventions`): poses ``world_from_rig`` (N, 4, 4), ``x_world = R @ x + t``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.geometry.rotations import check_pose, nearest_rotation


def similarity_matrix(rotation, translation, scale: float) -> np.ndarray:
    """(4, 4) ``[s R | t; 0 1]``, acting on points ``x -> s R x + t``."""
    m = np.eye(4)
    m[:3, :3] = scale * np.asarray(rotation, dtype=np.float64)
    m[:3, 3] = translation
    return m


def similarity_apply_poses(rotation, translation, scale: float, poses) -> np.ndarray:
    """(N, 4, 4) ``world_b_from_x`` -> ``world_a_from_x`` under ``a_from_b`` = (rotation, translation,
    scale): rotation ``R @ R_i``, centre ``s R c_i + t``. The scale acts on the centres only (as in evo),
    so the result stays rigid."""
    p = np.asarray(poses, dtype=np.float64)
    R = np.asarray(rotation, dtype=np.float64)
    out = np.tile(np.eye(4), (len(p), 1, 1))
    out[:, :3, :3] = R @ p[:, :3, :3]
    out[:, :3, 3] = scale * (p[:, :3, 3] @ R.T) + translation
    return out


@dataclass(frozen=True, eq=False)
class PoseSimilarity:
    """``a_from_b``: ``x_a = scale * rotation @ x_b + translation``, fitted to paired poses.

    Attributes:
        rotation: (3, 3); translation: (3,); scale: > 0.
        rotation_residual_deg: (N,) angle between each pose's orientation in ``a`` and its mapped one.
        centre_residual: (N,) distance (in ``a``'s units) between each centre in ``a`` and its mapped one.
        spread: RMS distance of ``a``'s centres to their mean (the scale's lever arm).
    """

    rotation: np.ndarray
    translation: np.ndarray
    scale: float
    rotation_residual_deg: np.ndarray
    centre_residual: np.ndarray
    spread: float

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) ``[s R | t; 0 1]`` acting on points."""
        return similarity_matrix(self.rotation, self.translation, self.scale)

    def apply_poses(self, poses: np.ndarray) -> np.ndarray:
        """(N, 4, 4) ``world_b_from_rig`` -> ``world_a_from_rig`` (rotation ``R @ R_i``, centre ``s R c_i + t``;
        the result stays rigid)."""
        return similarity_apply_poses(self.rotation, self.translation, self.scale, poses)


def similarity_from_poses(poses_a, poses_b) -> PoseSimilarity:
    """The similarity ``a_from_b`` that maps the (N, 4, 4) ``poses_b`` onto ``poses_a`` (pose i with pose i).

    Rotation: the chordal L2 mean of ``R_a,i R_b,i^T`` (projected onto SO(3)); then scale and
    translation in closed form by least squares on the centres given that rotation
    (``s = sum <c_a', R c_b'> / sum |c_b'|^2`` over centred centres). Needs N >= 2 poses whose
    centres in ``b`` are not all the same point (else the scale is unobservable).

    Raises:
        ConventionError: a pose is not rigid. InvalidInputError: shapes differ, fewer than 2 poses, or
            the centres of ``b`` do not move (naming the spread).
    """
    a, b = check_pose(poses_a, "poses_a"), check_pose(poses_b, "poses_b")
    if a.ndim != 3 or a.shape != b.shape or len(a) < 2:
        raise InvalidInputError(f"similarity_from_poses needs two equal-length lists of >= 2 poses; "
                                f"got {len(a)} and {len(b)}")
    R = nearest_rotation(np.einsum("nij,nkj->ik", a[:, :3, :3], b[:, :3, :3]))
    ca, cb = a[:, :3, 3], b[:, :3, 3]
    ma, mb = ca.mean(axis=0), cb.mean(axis=0)
    da, db = ca - ma, (cb - mb) @ R.T
    denom = float(np.sum(db * db))
    scale_b = float(np.sqrt(np.mean(np.sum((cb - mb) ** 2, axis=1))))
    if denom <= (1e-12 * max(1.0, float(np.abs(cb).max()))) ** 2:
        raise InvalidInputError(f"similarity_from_poses: the {len(b)} centres in b do not move (RMS spread "
                                f"{scale_b:.3g}): the scale between the two frames is unobservable")
    s = float(np.sum(da * db)) / denom
    if not s > 0:
        raise InvalidInputError(f"similarity_from_poses: the centres run in opposite directions (scale {s:.3g}); "
                                "the poses are not the same trajectory")
    t = ma - s * (mb @ R.T)
    mapped = s * cb @ R.T + t
    # scipy's magnitude is exact near the identity (acos of the trace is not)
    rot_res = Rotation.from_matrix(nearest_rotation(np.einsum("ij,njk,nlk->nil", R, b[:, :3, :3], a[:, :3, :3])))
    return PoseSimilarity(rotation=R, translation=t, scale=s, rotation_residual_deg=np.degrees(rot_res.magnitude()),
                          centre_residual=np.linalg.norm(mapped - ca, axis=1),
                          spread=float(np.sqrt(np.mean(np.sum(da * da, axis=1)))))
