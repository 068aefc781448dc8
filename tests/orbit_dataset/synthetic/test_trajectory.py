"""Camera paths of the synthetic world: valid, smooth, metric, deterministic, tag-dependent."""

from __future__ import annotations

import numpy as np
import pytest

from orbit_dataset.geometry.rotations import check_pose, invert_pose, rotation_angle
from orbit_dataset.synthetic import trajectory
from orbit_dataset.synthetic.spec import SyntheticWorldSpec
from orbit_dataset.synthetic.trajectory import camera_path


def _speeds(spec):
    t, poses = trajectory(spec)
    step = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    return t, poses, step * spec.fps


def test_shapes_timestamps_and_valid_poses():
    spec = SyntheticWorldSpec(seed=4, n_frames=90, fps=30)
    t, poses = trajectory(spec)
    assert t.shape == (90,) and poses.shape == (90, 4, 4)
    np.testing.assert_array_equal(t, np.arange(90) / 30.0)
    check_pose(poses)
    # Camera ~1.6 m above the ground (y down: y ~ -1.6) and facing roughly along +z.
    assert np.all(np.abs(poses[:, 1, 3] + 1.6) < 0.1)
    forward = poses[:, :3, 2]
    assert np.all(forward[:, 2] > 0.8)


def test_walking_vs_speed_tag():
    _, _, walk = _speeds(SyntheticWorldSpec(seed=1, n_frames=120))
    _, _, fast = _speeds(SyntheticWorldSpec(seed=1, n_frames=120, tags=("speed",)))
    assert 1.0 < walk.mean() < 2.0
    assert 8.0 <= fast.mean() <= 15.0
    _, _, custom = _speeds(SyntheticWorldSpec(seed=1, n_frames=120, speed_mps=5.0))
    assert custom.mean() == pytest.approx(5.0, rel=0.2)  # +-15% speed variation, curves


def test_motion_is_smooth_with_gentle_rotation():
    spec = SyntheticWorldSpec(seed=2, n_frames=300)
    _, poses = trajectory(spec)
    rel = invert_pose(poses[:-1]) @ poses[1:]
    ang = np.degrees(rotation_angle(rel[:, :3, :3]))
    assert ang.max() < 1.5  # < 45 deg/s at 30 fps
    assert ang.mean() > 0.01  # but it does rotate (handheld wobble)
    # Second differences of position are small: no jumps.
    acc = np.linalg.norm(np.diff(poses[:, :3, 3], n=2, axis=0), axis=1) * spec.fps**2
    assert acc.max() < 10.0  # footstep bob of a few cm at ~2 Hz


def test_exact_and_continuous_in_time():
    spec = SyntheticWorldSpec(seed=9, n_frames=30, fps=30)
    path = camera_path(spec)
    t, poses = trajectory(spec)
    np.testing.assert_array_equal(path.poses(t), poses)
    mid = path.poses(np.array([10.5 / 30]))[0]
    assert np.linalg.norm(mid[:3, 3] - (poses[10, :3, 3] + poses[11, :3, 3]) / 2) < 1e-3


def test_deterministic_and_seed_dependent():
    a = trajectory(SyntheticWorldSpec(seed=11, n_frames=50))[1]
    b = trajectory(SyntheticWorldSpec(seed=11, n_frames=50))[1]
    c = trajectory(SyntheticWorldSpec(seed=12, n_frames=50))[1]
    assert a.tobytes() == b.tobytes()
    assert not np.allclose(a, c)


def test_ego_vehicle_is_higher_and_steadier():
    _, walk = trajectory(SyntheticWorldSpec(seed=3, n_frames=150))
    _, car = trajectory(SyntheticWorldSpec(seed=3, n_frames=150, tags=("ego",)))
    assert car[:, 1, 3].mean() < walk[:, 1, 3].mean() - 0.2
    roll = lambda p: np.degrees(np.arcsin(np.clip(p[:, 1, 0], -1, 1)))  # noqa: E731
    assert np.ptp(roll(car)) < np.ptp(roll(walk))
