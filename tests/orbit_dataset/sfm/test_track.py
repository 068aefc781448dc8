"""orbit_dataset.sfm.track_frames against the exact ground truth of the synthetic 360° world.

A single-camera model over every 4th frame; the frames between are tracked into it (KLT from the
model's observations) and compared with the exact poses, and with SIFT registration of the same
frames (register_frames), which the tracker replaces where it can.
"""

from __future__ import annotations

import cv2
import numpy as np
import pycolmap
import pytest

import tests.support.sfm_views as sv
from orbit_dataset.conventions import COLMAP_PIXEL_OFFSET
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.sfm import CameraSpec, SfmOptions, reconstruct, register_frames, track_frames
from orbit_dataset.sfm.track import _observations, on_mask, spread_points

SIZE = 256
K90 = sv.intrinsics(SIZE, 90.0)
FRAMES = list(range(0, 40, 2))
KEYFRAMES = [sv.frame_name(i) for i in FRAMES[0::2]]
HELD_OUT = [sv.frame_name(i) for i in FRAMES[1::2]]


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    d = tmp_path_factory.mktemp("track") / "images"
    sv.write_views(d, FRAMES, 0.0, K90, SIZE)
    res = reconstruct(d, CameraSpec(SIZE, SIZE, K90, fixed=True), work_dir=d.parent / "work", options=SfmOptions(),
                      frames=KEYFRAMES)
    return res


def _errors(res, poses: dict):
    gt = {sv.frame_name(i): sv.ground_truth()[i] @ sv.rig_from_view(0.0) for i in FRAMES}
    align = sv.pose_errors(res.best.world_from_camera, gt)  # Sim(3) of the model onto the exact poses
    pos, rot = [], []
    for name, T in poses.items():
        p = align["scale"] * align["R"] @ T[:3, 3] + align["t"]
        pos.append(float(np.linalg.norm(p - gt[name][:3, 3])))
        rot.append(sv.rotation_angle_deg(gt[name][:3, :3].T @ align["R_rot"] @ T[:3, :3]))
    extent = np.ptp(np.stack([gt[n][:3, 3] for n in gt]), axis=0).max()
    return np.array(pos), np.array(rot), extent


def test_tracked_frames_match_ground_truth_like_sift_registration(model):
    out = track_frames(model.best.path, model.image_dir, HELD_OUT)
    assert list(out) == HELD_OUT
    for rf in out.values():
        assert rf.pose is not None and 30 <= rf.num_inliers <= rf.num_correspondences
    pos, rot, extent = _errors(model, {n: rf.pose for n, rf in out.items()})
    assert pos.max() < 0.01 * extent  # < 1% of the ~9 m path
    assert rot.max() < 0.3
    # The same frames by SIFT registration: the tracker is not worse than 2x (+ 1 cm / 0.02°) on any measure.
    sift = register_frames(model.best.path, model.database_path, model.image_dir, HELD_OUT)
    spos, srot, _ = _errors(model, {n: rf.pose for n, rf in sift.items()})
    assert np.median(pos) < 2 * np.median(spos) + 0.01
    assert np.median(rot) < 2 * np.median(srot) + 0.02
    # The model was not modified.
    assert pycolmap.Reconstruction(str(model.best.path)).num_reg_images() == len(KEYFRAMES)


def test_tracked_points_are_in_opencv_pixels(model):
    """The observations handed to the flow are COLMAP keypoints - 0.5: a keyframe tracked into
    itself stays put, and its points land where the model's camera projects them (OpenCV px)."""
    rec = pycolmap.Reconstruction(str(model.best.path))
    image = rec.find_image_with_name(KEYFRAMES[3])
    xy, ids = _observations(image, 10_000)
    assert len(ids) == image.num_points3D
    cam = rec.cameras[image.camera_id]
    world = np.stack([rec.points3D[int(i)].xyz for i in ids])
    proj = cam.img_from_cam(image.cam_from_world() * world) - COLMAP_PIXEL_OFFSET  # COLMAP px -> OpenCV px
    assert np.median(np.linalg.norm(proj - xy, axis=1)) < 0.3
    # half a pixel off either way (no shift, or shifted twice) is clearly worse
    assert np.median(np.linalg.norm(proj - (xy + 0.5), axis=1)) > 0.5
    assert np.median(np.linalg.norm(proj - (xy - 0.5), axis=1)) > 0.5
    grey = cv2.imread(str(model.image_dir / KEYFRAMES[3]), cv2.IMREAD_GRAYSCALE)
    moved, status, _ = cv2.calcOpticalFlowPyrLK(grey, grey, xy, None)
    assert status.all() and np.abs(moved - xy).max() < 1e-3


def test_grid_keeps_points_spread_over_the_image():
    # 3000 points on a 512 px face, 256 occupied 32 px cells, 200 kept: every 128 px block keeps its share
    xy = np.random.default_rng(1).uniform(0, 512, (3000, 2))
    keep = spread_points(xy, 200)
    assert len(keep) == 200 and np.all(np.diff(keep) > 0)
    blocks, _, _ = np.histogram2d(xy[keep, 0], xy[keep, 1], bins=4, range=[[0, 512], [0, 512]])
    assert blocks.min() >= 5, blocks  # 12.5 on average; raster order would leave the bottom rows empty
    assert len({tuple(c) for c in np.floor(xy[keep] / 32).astype(int)}) == 200  # one per cell
    # fewer cells than the budget: every cell keeps a point before any keeps a second
    few = np.concatenate([np.random.default_rng(2).uniform(0, 64, (500, 2)), [[300.0, 300.0]]])
    keep = spread_points(few, 10)
    assert len(keep) == 10 and len(few) - 1 in keep  # the lone point's cell is served in the first turn
    assert np.array_equal(spread_points(xy[:50], 200), np.arange(50))


def test_mask_lookup_is_row_y_column_x():
    keep = np.ones((40, 60), bool)
    keep[5:10, 40:50] = False  # a block off the diagonal: a swapped index would miss it
    pts = np.array([[45.0, 7.0], [7.0, 45.0 - 10], [44.6, 9.4], [39.4, 7.0], [0.0, 0.0], [59.0, 39.0]])
    np.testing.assert_array_equal(on_mask(keep, pts), [False, True, False, True, True, True])


def test_tracks_ending_on_masked_pixels_are_dropped(model, tmp_path):
    """A mask black on the right half: the frames are still posed, from about half the tracks (half the
    field of view pins the pose less: 3% of the path instead of 1%); a mask of the wrong size is refused."""
    mask = np.full((SIZE, SIZE), 255, np.uint8)
    mask[:, SIZE // 2:] = 0
    cv2.imwrite(str(tmp_path / "mask.png"), mask)
    free = track_frames(model.best.path, model.image_dir, HELD_OUT[:4])
    masked = track_frames(model.best.path, model.image_dir, HELD_OUT[:4], masks={"camera": tmp_path / "mask.png"})
    for n in HELD_OUT[:4]:
        assert masked[n].pose is not None
        assert 0.2 * free[n].num_correspondences < masked[n].num_correspondences < 0.8 * free[n].num_correspondences
    pos, rot, extent = _errors(model, {n: rf.pose for n, rf in masked.items()})
    assert pos.max() < 0.03 * extent and rot.max() < 0.5, (pos, rot)
    cv2.imwrite(str(tmp_path / "small.png"), mask[:64, :64])
    with pytest.raises(InvalidInputError, match="64x64"):
        track_frames(model.best.path, model.image_dir, HELD_OUT[:1], masks={"camera": tmp_path / "small.png"})


def test_untrackable_frame_is_left_unposed(model, tmp_path):
    # A frame with no texture: no track survives the forward-backward check -> no pose (the caller
    # falls back to SIFT registration or interpolation), never a made-up one.
    blank = model.image_dir / "blank.png"
    cv2.imwrite(str(blank), np.full((SIZE, SIZE), 128, np.uint8))
    try:
        out = track_frames(model.best.path, model.image_dir, ["blank.png"])
        assert out["blank.png"].pose is None and out["blank.png"].num_inliers == 0
    finally:
        blank.unlink()


def test_invalid_inputs_are_typed(model, tmp_path):
    with pytest.raises(FileNotFoundError):
        track_frames(tmp_path / "missing", model.image_dir, HELD_OUT[:1])
    with pytest.raises(InvalidInputError):
        track_frames(model.best.path, model.image_dir, HELD_OUT[:1], num_neighbors=0)
    with pytest.raises(InvalidInputError):
        track_frames(model.best.path, model.image_dir, HELD_OUT[:1], max_fb_error_px=0)
    with pytest.raises(FileNotFoundError):
        track_frames(model.best.path, model.image_dir, ["no_such_frame.png"])
