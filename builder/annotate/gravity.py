"""Stage 5 of :mod:`orbit_builder.annotate`: make ``-y`` of the world up (project conventions).

Found from the reconstruction's **dominant ground plane**: a rough up is the mean of the rig's up
axes (``R_i @ (0, -1, 0)``: the 360° camera is assumed roughly upright); among the scene points
below every camera, RANSAC finds the plane with the most inliers whose normal is within
:data:`MAX_TILT_DEG` of that rough up; its least-squares normal, pointing to the cameras, is up.
How far it is trusted: the inlier count, the plane's RMS residual and the spread (deg) of the
normal over bootstrap resamples of its inliers. With no such plane (fewer than
:data:`MIN_INLIERS` inliers) the rough up is used and the report says ``method = "rig-up"``
(trusted only as far as the camera was held level). Vanishing directions are not used.

The aligned world: up = -y, origin at the first frame's rig centre, the first frame's forward
(rig +z) projected on the ground is +z. Poses stay ``world_from_rig``; the transform returned is
``aligned_from_model`` (4, 4, rigid).
"""

from __future__ import annotations

import numpy as np

MAX_TILT_DEG = 25.0
MIN_INLIERS = 40
RANSAC_ITERS = 400
BOOTSTRAP = 50


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def _fit_normal(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c = p.mean(0)
    return np.linalg.svd(p - c, full_matrices=False)[2][2], c


def ground_plane(points: np.ndarray, world_from_rig: np.ndarray, *, seed: int = 0) -> dict:
    """The dominant ground plane of ``points`` (P, 3) under the cameras ``world_from_rig`` (N, 4, 4).

    Returns {"method", "up" (3,), "rough_up" (3,), "point" (3,) on the plane (or None), "inliers",
    "candidates", "rms" (model units), "bootstrap_deg", "tilt_from_rough_deg"}.
    """
    rough = -world_from_rig[:, :3, 1].mean(0)
    rough /= np.linalg.norm(rough)
    centres = world_from_rig[:, :3, 3]
    out = {"method": "rig-up", "up": rough, "rough_up": rough, "point": None, "inliers": 0, "candidates": 0,
           "rms": None, "bootstrap_deg": None, "tilt_from_rough_deg": 0.0}
    if len(points) < MIN_INLIERS:
        return out
    depth = float(np.median(np.linalg.norm(points - centres.mean(0), axis=1)))
    below = points[points @ rough < (centres @ rough).min() - 0.05 * depth]
    out["candidates"] = int(len(below))
    if len(below) < MIN_INLIERS:
        return out
    rng = np.random.default_rng(seed)
    tol, best, cos_max = 0.01 * depth, None, np.cos(np.radians(MAX_TILT_DEG))
    for _ in range(RANSAC_ITERS):
        a, b, c = below[rng.choice(len(below), 3, replace=False)]
        n = np.cross(b - a, c - a)
        if np.linalg.norm(n) < 1e-12:
            continue
        n /= np.linalg.norm(n)
        if abs(n @ rough) < cos_max:
            continue
        inl = np.abs((below - a) @ n) < tol
        if best is None or inl.sum() > best.sum():
            best = inl
    if best is None or best.sum() < MIN_INLIERS:
        return out
    for _ in range(3):  # refit, re-select
        n, c = _fit_normal(below[best])
        best = np.abs((below - c) @ n) < tol
    n, c = _fit_normal(below[best])
    if n @ (centres.mean(0) - c) < 0:
        n = -n
    inl = below[best]
    boot = []
    for _ in range(BOOTSTRAP):
        nb, _c = _fit_normal(inl[rng.integers(0, len(inl), len(inl))])
        boot.append(min(_angle(nb, n), _angle(-nb, n)))
    out.update(method="ground-plane", up=n, point=c, inliers=int(best.sum()),
               rms=float(np.sqrt(np.mean(((inl - c) @ n) ** 2))), bootstrap_deg=float(np.std(boot) + np.mean(boot)),
               tilt_from_rough_deg=_angle(n, rough))
    return out


def aligned_from_model(up: np.ndarray, first_world_from_rig: np.ndarray) -> np.ndarray:
    """(4, 4) rigid transform: up -> -y, first rig centre -> origin, its forward on the ground -> +z."""
    y = -np.asarray(up, float) / np.linalg.norm(up)  # new +y (down) in model coordinates
    fwd = first_world_from_rig[:3, 2] - (first_world_from_rig[:3, 2] @ y) * y
    if np.linalg.norm(fwd) < 1e-6:  # looking straight down: use its x axis
        fwd = np.cross(first_world_from_rig[:3, 0], y)
    z = fwd / np.linalg.norm(fwd)
    x = np.cross(y, z)
    R = np.stack([x, y, z])  # rows: new axes in model coordinates
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = -R @ first_world_from_rig[:3, 3]
    return T
