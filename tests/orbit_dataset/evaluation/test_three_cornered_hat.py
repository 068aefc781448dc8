"""The three-cornered hat recovers each trajectory's own relative-rotation error, checked against the
true trajectory the test made (which the hat never sees)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.evaluation.three_cornered_hat import relative_differences, three_cornered_hat


def _truth(rng, n):
    """A hand-held-like world_from_rig: random angular velocity, integrated (N, 3, 3)."""
    w = np.cumsum(rng.normal(0, 0.004, (n, 3)), axis=0) + rng.normal(0, 0.01, 3)
    r = [Rotation.random(random_state=rng)]
    for k in range(1, n):
        r.append(r[-1] * Rotation.from_rotvec(w[k]))
    return np.stack([x.as_matrix() for x in r])


def _noisy(rng, truth, sigma_deg, world=None):
    """``world @ truth @ exp(noise)``: per-frame independent noise (per axis ``sigma_deg``), any world frame."""
    noise = Rotation.from_rotvec(np.radians(rng.normal(0, sigma_deg, (len(truth), 3)))).as_matrix()
    world = np.eye(3) if world is None else world
    return np.einsum("ij,njk,nkl->nil", world, truth, noise)


@pytest.mark.parametrize("sigmas", [(0.1, 0.4, 0.8), (0.5, 0.2, 0.3), (0.0, 0.3, 0.3)])
def test_each_error_is_recovered_against_the_true_trajectory(sigmas):
    rng = np.random.default_rng(sum(int(10 * s) for s in sigmas))
    truth = _truth(rng, 4000)
    gt, a, b = (_noisy(rng, truth, s, Rotation.random(random_state=rng).as_matrix()) for s in sigmas)
    for gap in (10, 30):
        hat = three_cornered_hat(gt, a, b, gap)
        # what each really is: its RMS disagreement with the truth the hat was not given
        actual = [float(np.sqrt(np.mean(relative_differences(truth, x, gap) ** 2))) for x in (gt, a, b)]
        total = sum(x ** 2 for x in actual)  # the sampling error of a mean square scales with it
        for got, want in zip(hat.variance_deg2, actual):
            assert abs(got - want ** 2) <= 0.02 * total, (gap, hat.variance_deg2, actual)
        assert hat.n_pairs == 4000 - gap
        # the bootstrap's upper bounds lie above each estimate and above the truth
        for upper, sigma, want in zip(hat.sigma_upper_deg, hat.sigma_deg, actual):
            assert upper >= want * 0.97 - 1e-9 and (np.isnan(sigma) or upper >= sigma)


def test_the_upper_bound_covers_the_truth_on_short_clips():
    """Over 60 short clips (150 frames, like a real check) the upper bound of the ground truth's error
    lies above its true error in about 9 of 10 (at least 52 of 60)."""
    rng = np.random.default_rng(11)
    covered = 0
    for _ in range(60):
        truth = _truth(rng, 150)
        gt, a, b = (_noisy(rng, truth, s) for s in (0.1, 0.4, 0.6))
        hat = three_cornered_hat(gt, a, b, 10, bootstrap=500)
        covered += hat.sigma_upper_deg[0] >= float(np.sqrt(np.mean(relative_differences(truth, gt, 10) ** 2)))
    assert covered >= 52, covered


def test_frames_a_reconstruction_lacks_are_left_out():
    rng = np.random.default_rng(3)
    truth = _truth(rng, 300)
    gt, a, b = (_noisy(rng, truth, s) for s in (0.1, 0.2, 0.3))
    a[50:60] = np.nan
    hat = three_cornered_hat(gt, a, b, 10)
    assert hat.n_pairs == 290 - 20  # pairs touching frames 50-59 at either end are gone
    assert np.isfinite(hat.rms_deg).all()


def test_errors_the_two_reconstructions_share_are_counted_against_the_ground_truth():
    """The documented caveat, shown: a and b identical (a shared error) makes their disagreement 0, so
    the hat gives the ground truth all of the gt-a disagreement."""
    rng = np.random.default_rng(4)
    truth = _truth(rng, 1000)
    gt, a = _noisy(rng, truth, 0.05), _noisy(rng, truth, 0.5)
    hat = three_cornered_hat(gt, a, a.copy(), 10)
    assert hat.rms_deg[2] == pytest.approx(0.0, abs=1e-6)
    assert hat.variance_deg2[0] == pytest.approx(hat.rms_deg[0] ** 2)


def test_bad_input_is_refused_naming_it():
    rng = np.random.default_rng(5)
    truth = _truth(rng, 40)
    with pytest.raises(InvalidInputError, match="same frames"):
        three_cornered_hat(truth, truth[:30], truth, 5)
    with pytest.raises(InvalidInputError, match="gap must be"):
        three_cornered_hat(truth, truth, truth, 0)
    with pytest.raises(InvalidInputError, match="needs at least 2"):
        three_cornered_hat(truth, truth, truth, 39)
    with pytest.raises(InvalidInputError, match=r"\(N, 3, 3\)"):
        three_cornered_hat(truth[:, :2], truth, truth, 5)
