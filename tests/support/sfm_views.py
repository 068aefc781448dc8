"""Test helper: perspective views cut from the synthetic 360° world, with exact ground truth.

Equirect convention (orbit_dataset.conventions): pixel (u, v) has lon = 2 pi ((u + 0.5) / W - 0.5),
lat = pi (0.5 - (v + 0.5) / H) and rig ray d = (cos lat sin lon, -sin lat, cos lat cos lon).
A view with rig_from_view rotation R and intrinsics K (pixel centres at integers,
cx = (w - 1) / 2) sees, at pixel (x, y), the rig ray R @ (x - cx, y - cy, f).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from orbit_dataset.synthetic import trajectory
from orbit_dataset.synthetic.spec import SyntheticWorldSpec
from orbit_dataset.synthetic.world import render_frame

#: A small, plain street: 6 fps at walking speed gives ~0.23 m between frames.
SPEC = SyntheticWorldSpec(name="sfm-test", seed=7, width=1024, height=512, fps=6.0, n_frames=40)


def intrinsics(size: int, hfov_deg: float) -> np.ndarray:
    """Project-convention K of a square size x size view (cx = cy = (size - 1) / 2)."""
    f = (size / 2) / math.tan(math.radians(hfov_deg) / 2)
    c = (size - 1) / 2
    return np.array([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]])


def rig_from_view(yaw_deg: float) -> np.ndarray:
    """4x4 rig_from_view of a view turned by yaw (degrees, > 0 turns right), zero translation."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("YXZ", [yaw_deg, 0.0, 0.0], degrees=True).as_matrix()
    return T


def cut_view(equirect: np.ndarray, K: np.ndarray, R_rig_from_view: np.ndarray, size: int) -> np.ndarray:
    """(size, size, 3) perspective view of an (H, W, 3) equirect frame (bilinear, cv2.remap)."""
    H, W = equirect.shape[:2]
    ys, xs = np.mgrid[0:size, 0:size].astype(np.float64)
    rays = np.stack([(xs - K[0, 2]) / K[0, 0], (ys - K[1, 2]) / K[1, 1], np.ones_like(xs)], axis=-1)
    d = rays @ R_rig_from_view.T
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    lon = np.arctan2(d[..., 0], d[..., 2])
    lat = np.arcsin(np.clip(-d[..., 1], -1.0, 1.0))
    u = (lon / (2 * np.pi) + 0.5) * W - 0.5
    v = (0.5 - lat / np.pi) * H - 0.5
    return cv2.remap(equirect, u.astype(np.float32), v.astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_WRAP)


@functools.cache
def equirect(i: int) -> np.ndarray:
    return render_frame(SPEC, i)


def ground_truth() -> np.ndarray:
    """(N, 4, 4) exact world_from_rig of SPEC's frames."""
    return trajectory(SPEC)[1]


def frame_name(i: int) -> str:
    return f"frame_{i:04d}.png"


def write_views(folder: Path, frames, yaw_deg: float, K: np.ndarray, size: int) -> list[str]:
    """Write view ``yaw_deg`` of each frame index to folder/frame_NNNN.png; returns the names."""
    folder.mkdir(parents=True, exist_ok=True)
    names = []
    R = rig_from_view(yaw_deg)[:3, :3]
    for i in frames:
        img = cut_view(equirect(i), K, R, size)
        cv2.imwrite(str(folder / frame_name(i)), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        names.append(frame_name(i))
    return names


def umeyama_sim3(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(s, R, t) minimising sum |dst - (s R src + t)|^2 for (N, 3) point sets (Umeyama 1991)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / len(src)
    U, S, Vt = np.linalg.svd(cov)
    D = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        D[2, 2] = -1
    R = U @ D @ Vt
    var_s = (xs**2).sum() / len(src)
    s = float(np.trace(np.diag(S) @ D) / var_s)
    return s, R, mu_d - s * R @ mu_s


def rotation_angle_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))))


def pose_errors(est: dict, gt: dict) -> dict:
    """Accuracy of estimated vs ground-truth world_from_X 4x4 poses sharing keys (sorted order).

    Returns median relative rotation error between consecutive poses (deg), ATE RMSE after a
    Sim(3) alignment of the positions (metres and fraction of the GT extent; s, R, t map estimated
    positions to GT), and the median absolute rotation error (deg) after a rotation-only alignment
    ``R_rot`` (GT_R ~ R_rot @ est_R).
    """
    keys = sorted(set(est) & set(gt))
    E = np.stack([est[k] for k in keys])
    G = np.stack([gt[k] for k in keys])
    rel = [rotation_angle_deg((G[i, :3, :3].T @ G[i + 1, :3, :3]).T @ (E[i, :3, :3].T @ E[i + 1, :3, :3]))
           for i in range(len(keys) - 1)]
    s, R, t = umeyama_sim3(E[:, :3, 3], G[:, :3, 3])
    aligned = s * E[:, :3, 3] @ R.T + t
    ate = float(np.sqrt(np.mean(np.sum((aligned - G[:, :3, 3]) ** 2, axis=1))))
    extent = float(np.linalg.norm(G[:, :3, 3].max(0) - G[:, :3, 3].min(0)))
    # Rotation alignment from the rotations themselves (a near-straight path pins it down poorly).
    U, _, Vt = np.linalg.svd(sum(G[i, :3, :3] @ E[i, :3, :3].T for i in range(len(keys))))
    R_rot = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    absrot = [rotation_angle_deg(G[i, :3, :3].T @ R_rot @ E[i, :3, :3]) for i in range(len(keys))]
    return {"n": len(keys), "rre_deg": float(np.median(rel)), "ate_m": ate, "ate_frac": ate / extent,
            "abs_rot_deg": float(np.median(absrot)), "scale": s, "R": R, "t": t, "R_rot": R_rot}
