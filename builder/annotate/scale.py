"""Stage 6 of :mod:`orbit_builder.annotate`: metric scale (paper Sec. 3.2, "Metric scale calibration").

Per-frame estimates S(f), then the paper's robustness rule: accept only when their standard
deviation is below their mean (sigma_S < mu_S); the clip scale is mu_S.

* ``--scale F``: the factor as given (``method = "factor"``, no per-frame check).
* ``--camera-height M`` (``"camera-height"``): for each keyframe, the median height of its rig
  centre above the ground-plane points that frame observes, h(f) (model units, along the plane
  normal of :mod:`.gravity`); S(f) = M / h(f).
* the depth hook :func:`scale_from_depth` (``"depth"``): any per-image metric depth callable (the
  paper uses Depth Pro, not available here) and the paper's equation
  S(f) = median_p D_{u(p)} / p_z over the points p visible in frame f (at most 100 per face, as the
  supplement does).
* neither: ``"none"``, the trajectory stays at SfM scale.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from orbit_dataset.conventions import COLMAP_PIXEL_OFFSET
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.sfm.specs import import_pycolmap, matrix_from_rigid

#: Points per face used by the depth hook (the supplement's "first 100 visible points").
MAX_POINTS_PER_FACE = 100


def visibility(model_dir: Path) -> tuple[dict, dict]:
    """(frame file name -> point3D ids it observes, point3D id -> (3,) xyz) of a saved model."""
    pycolmap = import_pycolmap()
    rec = pycolmap.Reconstruction(str(model_dir))
    seen = {}
    for image in rec.images.values():
        if not image.has_pose:
            continue
        ids = seen.setdefault(image.name.split("/", 1)[-1], set())
        ids.update(p.point3D_id for p in image.points2D if p.has_point3D())
    xyz = {pid: np.array(p.xyz) for pid, p in rec.points3D.items()}
    return seen, xyz


def accept(per_frame: dict, method: str) -> dict:
    """The paper's rule on per-frame scales: {"method", "value" (mu or None), "mu", "sigma", "accepted",
    "n_frames", "per_frame"}."""
    vals = np.array([v for v in per_frame.values() if np.isfinite(v) and v > 0], dtype=np.float64)
    if vals.size == 0:
        return {"method": method, "value": None, "mu": None, "sigma": None, "accepted": False, "n_frames": 0,
                "per_frame": per_frame, "rule": "sigma_S < mu_S"}
    mu, sigma = float(vals.mean()), float(vals.std())
    ok = sigma < mu
    return {"method": method, "value": mu if ok else None, "mu": mu, "sigma": sigma, "accepted": bool(ok),
            "n_frames": int(vals.size), "per_frame": per_frame, "rule": "sigma_S < mu_S"}


def scale_from_camera_height(height_m: float, model_dir: Path, model_from_rig: dict, plane_point, up) -> dict:
    """Per-keyframe S(f) = height_m / h(f) (see module docstring); ``model_from_rig``: frame name -> pose."""
    if not height_m > 0:
        raise InvalidInputError(f"--camera-height must be > 0 metres; got {height_m}")
    if plane_point is None:
        return {**accept({}, "camera-height"), "error": "no ground plane was found (gravity.method = 'rig-up')"}
    seen, xyz = visibility(model_dir)
    up = np.asarray(up, float)
    depth_scale = np.median([np.linalg.norm(p) for p in xyz.values()]) if xyz else 1.0
    tol = 0.02 * max(float(depth_scale), 1e-9)
    per_frame = {}
    for name, T in sorted(model_from_rig.items()):
        pts = np.array([xyz[i] for i in seen.get(name, ()) if i in xyz])
        if len(pts) == 0:
            continue
        ground = pts[np.abs((pts - plane_point) @ up) < tol]
        if len(ground) < 5:
            continue
        h = float(np.median((T[:3, 3] - ground) @ up))
        per_frame[name] = height_m / h if h > 0 else float("nan")
    return accept(per_frame, "camera-height")


def scale_from_depth(depth_fn: Callable[[np.ndarray, np.ndarray], np.ndarray], model_dir: Path, image_dir: Path,
                     frames=None, max_points: int = MAX_POINTS_PER_FACE) -> dict:
    """The paper's metric-scale equation with any metric depth model.

    Args:
        depth_fn: ``depth_fn(rgb (H, W, 3) uint8, K (3, 3) project convention) -> (H, W)`` metric depth
            (z, metres) of a face image, e.g. a wrapper around Depth Pro.
        model_dir: a saved rig model (``segments`` model folder); image_dir: its image root.
        frames: frame file names to use (default all; the supplement subsamples 10x).
        max_points: points per face image (the first ones observed).

    Returns:
        :func:`accept` of S(f) = median_p D_{u(p)} / p_z (p visible in frame f, p_z its depth in the face's
        camera), method ``"depth"``.
    """
    pycolmap = import_pycolmap()
    rec = pycolmap.Reconstruction(str(model_dir))
    ratios: dict = {}
    for image in sorted(rec.images.values(), key=lambda im: im.name):
        frame = image.name.split("/", 1)[-1]
        if not image.has_pose or (frames is not None and frame not in frames):
            continue
        obs = [p for p in image.points2D if p.has_point3D()][:max_points]
        if not obs:
            continue
        bgr = cv2.imread(str(Path(image_dir) / image.name))
        K = np.array(image.camera.calibration_matrix(), float)
        K[:2, 2] -= COLMAP_PIXEL_OFFSET
        D = np.asarray(depth_fn(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), K), float)
        cam_from_world = matrix_from_rigid(image.cam_from_world())
        for p in obs:
            X = cam_from_world[:3, :3] @ rec.points3D[p.point3D_id].xyz + cam_from_world[:3, 3]
            u, v = np.rint(np.asarray(p.xy) - COLMAP_PIXEL_OFFSET).astype(int)
            if X[2] > 0 and 0 <= v < D.shape[0] and 0 <= u < D.shape[1] and np.isfinite(D[v, u]) and D[v, u] > 0:
                ratios.setdefault(frame, []).append(D[v, u] / X[2])
    return accept({f: float(np.median(r)) for f, r in sorted(ratios.items())}, "depth")


def apply_scale(world_from_rig: np.ndarray, factor: float) -> np.ndarray:
    """(N, 4, 4) poses with centres multiplied by ``factor`` (about the world origin)."""
    out = np.array(world_from_rig, float)
    out[:, :3, 3] *= factor
    return out
