"""similarity_from_poses: known similarities recovered from random poses, collinear paths included."""

from __future__ import annotations

import numpy as np
import pytest

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.geometry.rotations import make_pose, random_rotations
from orbit_dataset.geometry.similarity import similarity_from_poses


def _apply(s, R, t, poses):
    out = poses.copy()
    out[:, :3, :3] = R @ poses[:, :3, :3]
    out[:, :3, 3] = s * poses[:, :3, 3] @ R.T + t
    return out


@pytest.mark.parametrize("seed", range(5))
def test_a_known_similarity_is_recovered_from_random_poses(seed):
    rng = np.random.default_rng(seed)
    b = make_pose(random_rotations(12, seed=seed), rng.normal(size=(12, 3)) * 3)
    R = random_rotations(1, seed=100 + seed)[0]
    s, t = float(rng.uniform(0.1, 10)), rng.normal(size=3) * 5
    a = _apply(s, R, t, b)
    sim = similarity_from_poses(a, b)
    assert np.allclose(sim.rotation, R, atol=1e-9) and np.isclose(sim.scale, s, rtol=1e-9)
    assert np.allclose(sim.translation, t, atol=1e-8)
    assert np.allclose(sim.apply_poses(b), a, atol=1e-8)
    assert sim.rotation_residual_deg.max() < 1e-6 and sim.centre_residual.max() < 1e-8


def test_a_straight_path_with_fixed_orientation_still_gives_the_rotation():
    # collinear centres: Umeyama on centres could not fix the roll about the path; orientations do
    n = 8
    b = make_pose(np.tile(np.eye(3), (n, 1, 1)), np.outer(np.arange(n), [0.0, 0.0, 1.0]))
    R = random_rotations(1, seed=7)[0]
    a = _apply(2.5, R, np.array([1.0, -2.0, 3.0]), b)
    sim = similarity_from_poses(a, b)
    assert np.allclose(sim.rotation, R, atol=1e-9) and np.isclose(sim.scale, 2.5)


def test_noisy_poses_give_residuals_of_the_noise_size():
    rng = np.random.default_rng(3)
    b = make_pose(random_rotations(30, seed=3), rng.normal(size=(30, 3)))
    a = _apply(1.0, np.eye(3), np.zeros(3), b)
    a[:, :3, 3] += rng.normal(scale=0.01, size=(30, 3))
    sim = similarity_from_poses(a, b)
    assert 0.003 < np.median(sim.centre_residual) < 0.03 and abs(sim.scale - 1) < 0.02


def test_a_static_source_is_refused():
    b = make_pose(random_rotations(4, seed=1), np.zeros((4, 3)))
    with pytest.raises(InvalidInputError, match="do not move"):
        similarity_from_poses(b, b)
    with pytest.raises(InvalidInputError, match=">= 2 poses"):
        similarity_from_poses(b[:1], b[:1])
