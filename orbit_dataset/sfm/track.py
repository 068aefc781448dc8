"""Pose extra frames against a COLMAP model by tracking its observed points (KLT), without changing it.

The cheap way to give every non-keyframe of a video a pose: the model's keyframes already hold
keypoints with 3D points; Lucas-Kanade optical flow (``cv2.calcOpticalFlowPyrLK``, pyramidal)
carries those keypoints into the new image, a forward-backward check drops every track that does not
come back to where it started, and the 2D-3D pairs of all rig cameras are pooled into one
generalized absolute pose (:func:`orbit_dataset.sfm.register.pose_from_correspondences`). No new
SIFT features, no descriptor matching, no database writes: for frames near a keyframe (a few video
frames apart) it replaces :func:`~orbit_dataset.sfm.register.register_frames` at a fraction of its
cost; frames it cannot pose are left for that function (``RegisteredFrame.pose`` None).

Conventions as :mod:`orbit_dataset.sfm.colmap`: poses ``world_from_camera`` / ``world_from_rig`` 4x4 in
the model's world frame and scale. Pixels: COLMAP keypoints have pixel centres at +0.5, OpenCV's flow
at integers (:mod:`orbit_dataset.conventions`); the shift is applied both ways here.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from orbit_dataset.conventions import COLMAP_PIXEL_OFFSET
from orbit_dataset.errors import InvalidInputError, OrbitFileNotFoundError
from orbit_dataset.sfm.layout import camera_layout
from orbit_dataset.sfm.register import (
    ModelCameras,
    PoseSolver,
    model_camera_ids,
    nearest_names,
    pose_from_correspondences,
)
from orbit_dataset.sfm.specs import Progress, RigSpec, _report, import_pycolmap

#: Lucas-Kanade window (px), pyramid levels and stopping rule.
LK_WINDOW = 21
LK_LEVELS = 3
LK_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01)
#: Side (px) of the grid cells the tracked points are spread over.
GRID_CELL_PX = 32


def track_frames(model_dir: str | os.PathLike, image_dir: str | os.PathLike, frame_names: Sequence[str], *,
                 rig: RigSpec | None = None, num_neighbors: int = 2, max_fb_error_px: float = 0.5,
                 max_points: int = 200, max_error_px: float = 2.0, min_num_inliers: int = 30, seed: int = 0,
                 masks: dict | None = None, progress: Progress | None = None) -> dict:
    """Give poses to extra frames by tracking the model's observed points into them (module docstring).

    Args:
        model_dir: a COLMAP model folder (e.g. ``SfmModel.path``); it is not modified.
        image_dir: the image root of the model (``SfmResult.image_dir``: ``<folder>/<frame>`` with a rig).
        frame_names: file names of the frames to pose (with a rig: present in every camera folder).
        rig: the :class:`RigSpec` the model was built with (None for a single camera).
        num_neighbors: model images of the same camera, nearest in name order, tracked from.
        max_fb_error_px: forward-backward flow error above which a track is dropped (px).
        max_points: observed points tracked per model image, spread over a grid of
            :data:`GRID_CELL_PX` cells (:func:`spread_points`; the pose solver's cost grows with the
            pairs, and a few hundred per camera pin a pose as well as thousands).
        max_error_px: RANSAC reprojection threshold of the pose (px).
        min_num_inliers: fewer inliers leave the frame unposed.
        seed: RANSAC seed.
        masks: camera key (rig folder, or ``"camera"``) -> feature mask image (as ``CameraSpec.mask``):
            a track that ends on a black (0) pixel is dropped, like a feature there would be.
        progress: ``progress("register", done, total)``.

    Returns:
        frame name -> :class:`~orbit_dataset.sfm.register.RegisteredFrame` (``pose`` None when not
        posed; ``num_correspondences`` = tracks that passed the forward-backward check).
    """
    pycolmap = import_pycolmap()
    model_dir, image_dir = Path(model_dir), Path(image_dir)
    if not model_dir.is_dir():
        raise OrbitFileNotFoundError(f"COLMAP model folder {model_dir} does not exist")
    if not isinstance(num_neighbors, int) or num_neighbors < 1:
        raise InvalidInputError(f"num_neighbors must be a positive integer; got {num_neighbors!r}")
    if not max_fb_error_px > 0:
        raise InvalidInputError(f"max_fb_error_px must be > 0; got {max_fb_error_px!r}")
    frame_names = list(frame_names)
    rec = pycolmap.Reconstruction(str(model_dir))
    camera_ids = model_camera_ids(rec, rig, model_dir)
    layout = camera_layout(image_dir, None, rig, frame_names)
    by_name = {rec.images[i].name: rec.images[i] for i in rec.reg_image_ids()}
    model_names = {c.prefix: sorted(n for n in by_name if n.startswith(c.prefix)) for c in layout}
    observed: dict = {}  # model image name -> ((M, 2) float32 OpenCV px, (M,) point ids)
    images = _ImageCache(image_dir, size=4 * len(layout) * (num_neighbors + 1))
    keep = {}
    for key, prefix in ((c.key, c.prefix) for c in layout):
        if masks and masks.get(key) is not None:
            if not Path(masks[key]).is_file():
                raise OrbitFileNotFoundError(f"mask {masks[key]} of camera {key!r} does not exist")
            m = cv2.imread(str(masks[key]), cv2.IMREAD_GRAYSCALE)
            if m is None:
                raise InvalidInputError(f"mask {masks[key]} of camera {key!r} is not a readable image")
            keep[prefix] = m > 0
    win = (LK_WINDOW, LK_WINDOW)
    model = ModelCameras(rec, layout, camera_ids, rig)
    solver = PoseSolver(seed, max_error_px, min_num_inliers)
    out = {}
    for k, frame in enumerate(frame_names):
        _report(progress, "register", k, len(frame_names))
        p2d, p3d, cam_idx = [], [], []
        for c, prefix in enumerate(cam.prefix for cam in layout):
            target = images.get(prefix + frame)
            seen = set()
            for nb in nearest_names(model_names[prefix], prefix + frame, num_neighbors):
                if nb not in observed:
                    observed[nb] = _observations(by_name[nb], max_points)
                xy, ids = observed[nb]
                if len(ids) == 0:
                    continue
                src = images.get(nb)
                fwd, st1, _ = cv2.calcOpticalFlowPyrLK(src, target, xy, None, winSize=win, maxLevel=LK_LEVELS,
                                                       criteria=LK_CRITERIA)
                back, st2, _ = cv2.calcOpticalFlowPyrLK(target, src, fwd, None, winSize=win, maxLevel=LK_LEVELS,
                                                        criteria=LK_CRITERIA)
                h, w = target.shape
                ok = (st1[:, 0] == 1) & (st2[:, 0] == 1) & (np.linalg.norm(back - xy, axis=1) < max_fb_error_px)
                ok &= (fwd[:, 0] >= 0) & (fwd[:, 1] >= 0) & (fwd[:, 0] <= w - 1) & (fwd[:, 1] <= h - 1)
                if prefix in keep:
                    if keep[prefix].shape != target.shape:
                        raise InvalidInputError(f"the mask of camera {prefix.rstrip('/') or 'camera'!r} is "
                                                f"{keep[prefix].shape[1]}x{keep[prefix].shape[0]}; its images "
                                                f"are {w}x{h}")
                    ok &= on_mask(keep[prefix], np.where(ok[:, None], fwd, 0))
                for j in np.flatnonzero(ok):
                    pid = int(ids[j])
                    if pid in seen:  # the same point tracked from a farther neighbour: keep the nearest's
                        continue
                    seen.add(pid)
                    p2d.append(fwd[j].astype(np.float64) + COLMAP_PIXEL_OFFSET)
                    p3d.append(rec.points3D[pid].xyz)
                    cam_idx.append(c)
        out[frame] = pose_from_correspondences(model, frame, p2d, p3d, cam_idx, solver)
    _report(progress, "register", len(frame_names), len(frame_names))
    return out


def _observations(image, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """(M, 2) float32 keypoints (OpenCV pixel centres) of ``image``'s observed 3D points, (M,) their ids;
    at most ``max_points``, chosen by :func:`spread_points`."""
    xy, ids = [], []
    for p in image.points2D:
        if p.has_point3D():
            xy.append(p.xy)
            ids.append(p.point3D_id)
    if not ids:
        return np.zeros((0, 2), np.float32), np.zeros(0, np.int64)
    xy = np.asarray(xy, np.float64) - COLMAP_PIXEL_OFFSET
    ids = np.asarray(ids, np.int64)
    keep = spread_points(xy, max_points)
    return xy[keep].astype(np.float32), ids[keep]


def spread_points(xy: np.ndarray, max_points: int, cell_px: float = GRID_CELL_PX, seed: int = 0) -> np.ndarray:
    """Sorted indices of at most ``max_points`` of the (N, 2) points ``xy`` (px), spread over the image.

    One point per occupied ``cell_px`` grid cell in turn (a cell's points in their given order): every
    cell's first point, then every cell's second, ... Within a turn the cells come in a seeded random
    order, so when the occupied cells outnumber ``max_points`` the kept cells are an even sample of
    the whole image, not its first rows.
    """
    n = len(xy)
    if n <= max_points:
        return np.arange(n)
    cell = np.floor(np.maximum(xy, 0.0) / cell_px).astype(np.int64)
    _, cell_id = np.unique(cell, axis=0, return_inverse=True)
    cell_id = cell_id.reshape(-1)
    order = np.argsort(cell_id, kind="stable")
    first = np.searchsorted(cell_id[order], cell_id[order], side="left")
    rank = np.empty(n, np.int64)
    rank[order] = np.arange(n) - first  # position of each point within its cell
    shuffled = np.random.default_rng(seed).permutation(cell_id.max() + 1)[cell_id]
    keep = np.lexsort((shuffled, rank))[:max_points]  # rank 0 of every cell (random cell order), then rank 1, ...
    return np.sort(keep)


def on_mask(keep: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(N,) bool: True where the (N, 2) points ``xy`` (OpenCV px, inside the image) fall on a non-zero
    pixel of the (H, W) boolean mask ``keep`` (nearest pixel; row = y, column = x)."""
    px = np.rint(xy).astype(np.int64)
    return keep[px[:, 1], px[:, 0]]


class _ImageCache:
    """Grey images by relative name, the last ``size`` kept (neighbouring frames reuse them)."""

    def __init__(self, root: Path, size: int):
        self.root, self.size, self.items = root, size, OrderedDict()

    def get(self, name: str) -> np.ndarray:
        if name in self.items:
            self.items.move_to_end(name)
            return self.items[name]
        img = cv2.imread(str(self.root / name), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise OrbitFileNotFoundError(f"image {self.root / name} is missing or unreadable")
        self.items[name] = img
        if len(self.items) > self.size:
            self.items.popitem(last=False)
        return img
