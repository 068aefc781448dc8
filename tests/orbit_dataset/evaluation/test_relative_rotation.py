"""The relative-rotation check (issue 23 item 5) on synthetic rotations with known answers.

Reference values come from scipy's Rotation algebra (composition and inverse, not the module's
matrix products) or from constructions whose answer is exact: a copy gives 0, a world-frame drift
of w deg/frame gives w * gap, one perturbed frame gives its angle on its pairs only.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.evaluation.relative_rotation import (
    CONTROL_PASSED,
    FAIL,
    ISSUE_THRESHOLDS,
    PASS,
    UNINFORMATIVE,
    RelativeRotationThresholds,
    check_relative_rotations,
    independent_evidence,
    relative_rotation_errors,
)
from orbit_dataset.geometry.rotations import make_pose, random_rotations


def smooth_path(n: int, seed: int = 0) -> np.ndarray:
    """(n, 4, 4) world_from_camera of a camera that turns a few degrees per frame along a wandering axis,
    with translations (which the check must ignore)."""
    rng = np.random.default_rng(seed)
    steps = Rotation.from_rotvec(np.radians(3.0) * rng.normal(size=(n, 3)) / np.sqrt(3))
    r = [Rotation.from_matrix(random_rotations(1, seed)[0])]
    for k in range(1, n):
        r.append(r[-1] * steps[k])
    return make_pose(np.stack([x.as_matrix() for x in r]), np.cumsum(rng.normal(size=(n, 3)), axis=0))


def scipy_errors(gt: np.ndarray, est: np.ndarray, gap: int, shift: int = 0) -> np.ndarray:
    """The same quantity from scipy's Rotation algebra: angle of rel_gt^-1 * rel_est, degrees."""
    g, e = Rotation.from_matrix(gt[:, :3, :3]), Rotation.from_matrix(est[:, :3, :3])
    i = np.arange(len(gt) - gap - shift)
    rel_g = g[i + shift].inv() * g[i + shift + gap]
    rel_e = e[i].inv() * e[i + gap]
    return np.degrees((rel_g.inv() * rel_e).magnitude())


def test_random_rotations_match_scipy_algebra_with_and_without_shift():
    gt = make_pose(random_rotations(40, seed=1))
    est = make_pose(random_rotations(40, seed=2))
    for gap, shift in ((1, 0), (10, 0), (30, 0), (10, 10), (3, 7)):
        i, err = relative_rotation_errors(gt, est, gap, shift=shift)
        np.testing.assert_array_equal(i, np.arange(40 - gap - shift))
        np.testing.assert_allclose(err, scipy_errors(gt, est, gap, shift), atol=1e-9)
    assert err.min() > 1.0  # unrelated random rotations are far apart: the comparison is not vacuous


def test_an_exact_copy_gives_zero_and_passes():
    gt = make_pose(random_rotations(50, seed=3))
    _, err = relative_rotation_errors(gt, gt.copy(), 10)
    assert np.max(err) < 1e-9
    chk = check_relative_rotations(gt, gt.copy())
    assert chk.passed and chk.reasons == () and chk.coverage == 1.0
    assert [g.gap for g in chk.gaps] == [10, 30] and chk.median(10) < 1e-9 and chk.median(30) < 1e-9
    assert [g.n_pairs for g in chk.gaps] == [40, 20]


def test_world_frame_and_scale_changes_give_zero():
    gt = smooth_path(60, seed=4)
    world2_from_world = make_pose(random_rotations(1, seed=5)[0], np.array([3.0, -2.0, 7.0]))
    est = world2_from_world @ gt
    est[:, :3, 3] *= 0.37  # another scale
    for gap in (1, 10, 30):
        assert np.max(relative_rotation_errors(gt, est, gap)[1]) < 1e-9
    assert independent_evidence(gt, est).status == PASS


def test_cam_from_world_given_by_mistake_is_not_invariant():
    # the relative rotations are of world_from_camera; inverses (COLMAP's cam_from_world) under another
    # world frame are caught, not silently accepted
    gt = smooth_path(60, seed=6)
    other = make_pose(random_rotations(1, seed=7)[0])
    est_inverse = np.linalg.inv(other @ gt)
    assert not check_relative_rotations(gt, est_inverse).passed


@pytest.mark.parametrize("w_deg", [0.001, 0.01, 0.2])
def test_a_world_frame_drift_gives_its_rate_times_the_gap(w_deg):
    # est(i) = Rz(w i) gt(i): R_gt(i)^T R_gt(j) vs R_est(i)^T R_est(j) differ by a conjugate of Rz(w (j - i))
    gt = smooth_path(70, seed=8)
    drift = make_pose(Rotation.from_euler("z", w_deg * np.arange(70)[:, None], degrees=True).as_matrix())
    est = drift @ gt
    for gap in (1, 10, 30):
        _, err = relative_rotation_errors(gt, est, gap)
        np.testing.assert_allclose(err, w_deg * gap, rtol=1e-6, atol=1e-10)
    chk = check_relative_rotations(gt, est)
    # 0.2 deg/frame: 2 deg at gap 10; 0.01: 0.3 deg at gap 30 (over the 0.25 bound) but 0.1 at 10
    expect = {0.001: (), 0.01: ("median_deg>=0.25@gap_30",),
              0.2: ("median_deg>=0.25@gap_10", "median_deg>=0.25@gap_30")}[w_deg]
    assert chk.reasons == expect and chk.passed == (not expect)


def test_one_perturbed_frame_errs_by_its_angle_on_its_own_pairs_only():
    gt = smooth_path(50, seed=9)
    est = gt.copy()
    k, theta = 20, 1.5
    est[k, :3, :3] = est[k, :3, :3] @ Rotation.from_rotvec(np.radians(theta) * np.array([0.6, 0.0, 0.8])).as_matrix()
    i, err = relative_rotation_errors(gt, est, 10)
    bad = np.flatnonzero(err > 1e-9)
    assert i[bad].tolist() == [k - 10, k]
    np.testing.assert_allclose(err[bad], theta, rtol=1e-9)
    assert check_relative_rotations(gt, est).median(10) < 1e-9  # the median ignores one bad frame


def test_frames_not_estimated_drop_their_pairs_and_lower_the_coverage():
    gt = smooth_path(50, seed=10)
    est = gt.copy()
    est[[3, 17, 18]] = np.nan
    i, _ = relative_rotation_errors(gt, est, 10)
    assert set(i.tolist()).isdisjoint({3, 7, 8, 17, 18})
    assert len(i) == 40 - 5
    chk = check_relative_rotations(gt, est)
    assert chk.n_given == 50 and chk.n_estimated == 47 and chk.coverage == pytest.approx(0.94) and chk.passed


def test_coverage_counts_the_given_frames_only():
    gt = smooth_path(61, seed=11)
    given = np.zeros(61, bool)
    given[::5] = True  # stride 5: 13 frames given
    est = np.full_like(gt, np.nan)
    reg = np.flatnonzero(given)[:10]  # 10 of the 13 registered
    est[reg] = gt[reg]
    chk = check_relative_rotations(gt, est, given=given)
    assert (chk.n_given, chk.n_estimated) == (13, 10)
    assert chk.reasons == ("coverage<0.8",) and not chk.passed
    est[np.flatnonzero(given)] = gt[given]
    assert check_relative_rotations(gt, est, given=given).passed
    # gap 10 at stride 5: frames 0-10, 5-15, ...; gap 30: 0-30, ...
    assert [g.n_pairs for g in check_relative_rotations(gt, est, given=given).gaps] == [11, 7]
    with pytest.raises(InvalidInputError, match="not given"):
        check_relative_rotations(gt, gt, given=given)


def test_the_shifted_control_fails_on_a_turning_camera_and_the_evidence_passes():
    gt = smooth_path(80, seed=12)
    ev = independent_evidence(gt, gt.copy())
    assert ev.status == PASS and ev.reasons == ()
    assert ev.control.shift == ISSUE_THRESHOLDS.control_shift == 10
    np.testing.assert_allclose(ev.control.median(10), np.median(scipy_errors(gt, gt, 10, shift=10)), atol=1e-9)
    assert ev.control.median(10) > 1.0 and not ev.control.passed


def test_a_constant_speed_turn_is_uninformative():
    # constant rig and a constant-speed orbit: every relative rotation at a gap is the same, so the
    # GT shifted by 10 frames passes too, and the check cannot tell a right GT from a wrong one
    n = 80
    yaw = Rotation.from_euler("y", 1.7 * np.arange(n)[:, None], degrees=True)
    tilt = Rotation.from_euler("x", -12.0, degrees=True)
    gt = make_pose((yaw * tilt).as_matrix())
    ev = independent_evidence(gt, gt.copy())
    assert ev.check.passed and ev.control.passed
    assert ev.status == UNINFORMATIVE and ev.reasons == (CONTROL_PASSED,)


def test_a_wrong_ground_truth_fails_with_its_reasons():
    est = smooth_path(60, seed=13)
    constant = make_pose(np.repeat(est[:1, :3, :3], 60, axis=0))  # a GT that never turns
    ev = independent_evidence(constant, est)
    assert ev.status == FAIL and ev.reasons == ("median_deg>=0.25@gap_10", "median_deg>=0.25@gap_30")
    assert ev.to_dict()["check"]["gaps"][0]["gap"] == 10


def test_too_short_a_clip_has_no_pairs_at_the_long_gap():
    gt = smooth_path(25, seed=14)
    chk = check_relative_rotations(gt, gt.copy())
    assert chk.reasons == ("no_pairs_at_gap_30",) and chk.median(30) is None
    with pytest.raises(InvalidInputError, match="gap 5"):
        chk.median(5)


def test_bad_inputs_are_refused_with_the_fix():
    gt = smooth_path(40, seed=15)
    with pytest.raises(InvalidInputError, match=r"\(N, 3, 3\)"):
        relative_rotation_errors(gt[:, :3, :], gt, 10)
    with pytest.raises(InvalidInputError, match="NaN rows"):
        relative_rotation_errors(gt, gt[:30], 10)
    with pytest.raises(InvalidInputError, match="gap"):
        relative_rotation_errors(gt, gt, 0)
    with pytest.raises(InvalidInputError, match="shift"):
        relative_rotation_errors(gt, gt, 10, shift=-1)
    nan = gt.copy()
    nan[4] = np.nan
    with pytest.raises(InvalidInputError, match=r"frames \[4\]"):
        relative_rotation_errors(gt, nan, 10, estimated=np.ones(40, bool))
    with pytest.raises(InvalidInputError, match="no frame was given"):
        check_relative_rotations(gt, np.full_like(gt, np.nan), given=np.zeros(40, bool))
    for bad in ({"max_median_deg": -1}, {"min_coverage": float("nan")}, {"gaps": ()}, {"gaps": (10, 0)},
                {"control_shift": 0}, {"gaps": (True,)}):
        with pytest.raises(InvalidInputError):
            RelativeRotationThresholds(**bad)
