"""The static synthetic scene carries enough real texture for standard SfM front ends.

Two frames 5 apart of a default world are cut into 90-degree perspective views
by the projection core; SIFT matches give an essential matrix with many inliers
whose rotation agrees with the ground-truth relative rotation.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from orbit_dataset.geometry.camera import intrinsics_from_hfov, view_rotation, world_from_camera
from orbit_dataset.geometry.rotations import invert_pose, rotation_angle
from orbit_dataset.render.perspective import render_perspective
from orbit_dataset.synthetic import trajectory
from orbit_dataset.synthetic.spec import SyntheticWorldSpec
from orbit_dataset.synthetic.world import get_world

SPEC = SyntheticWorldSpec(name="track", seed=0, width=1024, height=512, n_frames=40)
SIZE = 384


@pytest.fixture(scope="module")
def frames():
    world = get_world(SPEC)
    return world.render(20), world.render(25)


def _relative_rotation(pa, pb, K):
    E, mask = cv2.findEssentialMat(pa, pb, K, cv2.RANSAC, 0.999, 1.0)
    _, R, _, mask = cv2.recoverPose(E, pa, pb, K, mask=mask)
    return R, int(np.count_nonzero(mask))


@pytest.mark.parametrize("yaw", [0.0, 90.0, 180.0, 270.0])
def test_sift_essential_matrix_recovers_the_true_rotation(frames, yaw):
    K = intrinsics_from_hfov(SIZE, SIZE, 90.0)
    rig_from_view = view_rotation(yaw, 0.0, 0.0)
    views = [cv2.cvtColor(render_perspective(f, rig_from_view, K, SIZE, SIZE), cv2.COLOR_RGB2GRAY) for f in frames]
    sift = cv2.SIFT_create()
    (ka, da), (kb, db) = (sift.detectAndCompute(v, None) for v in views)
    pairs = cv2.BFMatcher(cv2.NORM_L2).knnMatch(da, db, k=2)
    good = [m for m, n in pairs if m.distance < 0.8 * n.distance]
    pa = np.float64([ka[m.queryIdx].pt for m in good])
    pb = np.float64([kb[m.trainIdx].pt for m in good])
    R, inliers = _relative_rotation(pa, pb, K)
    _, poses = trajectory(SPEC)
    wc = world_from_camera(poses[[20, 25]], rig_from_view)
    cam_b_from_cam_a = (invert_pose(wc[1]) @ wc[0])[:3, :3]  # x_b = R x_a + t, as recoverPose returns
    err_deg = np.degrees(rotation_angle(R.T @ cam_b_from_cam_a))
    assert inliers >= 100, f"yaw {yaw}: only {inliers} essential-matrix inliers"
    assert err_deg < 1.0, f"yaw {yaw}: rotation error {err_deg:.2f} deg"
    assert np.degrees(rotation_angle(cam_b_from_cam_a)) > 0.05  # the camera did rotate


def test_orb_also_finds_plenty_of_features(frames):
    orb = cv2.ORB_create(4000)
    gray = cv2.cvtColor(frames[0], cv2.COLOR_RGB2GRAY)
    assert len(orb.detect(gray, None)) > 2000
