"""Metrics and evaluation: evo equivalence on real trajectories, the paper's
formulas on hand-made cases, invariances, failure rules, degenerate inputs and
aggregation.

Reference numbers come from evo's Python API at test time (never typed in).
"""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from orbit_dataset.errors import ConventionError, DegenerateTrajectoryError, InvalidInputError
from orbit_dataset.evaluation.alignment import Similarity, fit_alignment, umeyama
from orbit_dataset.evaluation.crossval import cross_validate, tau_threshold
from orbit_dataset.evaluation.metrics import (
    POSE_RELATIONS,
    ape,
    ate,
    rpe_evo,
    rpe_r_paper,
    rpe_t_paper,
    trajectory_metrics,
)
from orbit_dataset.evaluation.scoring import (
    CONSTANT_ESTIMATE,
    NO_ESTIMATE,
    NO_MATCH,
    TOO_FEW_ESTIMATED,
    ClipMetrics,
    FailureThresholds,
    by_group,
    clip_set_signature,
    evaluate_clip,
    failure,
    failure_sweep,
    rethreshold,
    summarize,
    summarize_methods,
)
from orbit_dataset.geometry.rotations import make_pose, random_rotations, rotation_from_ypr
from orbit_dataset.trajectories.association import associate
from orbit_dataset.trajectories.container import Trajectory
from orbit_dataset.trajectories.files import read_trajectory
from orbit_dataset.trajectories.readers import read_tum
from tests.support.paths import REPO, TRAJECTORIES, shared_file

DATA = TRAJECTORIES

PAIRS = [
    ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt"),
    ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-ORB_kf_mono.txt"),
    ("fr2_desk_groundtruth.txt", "fr2_desk_ORB_kf_mono.txt"),
    ("V102_groundtruth.csv", "V102.txt"),
]

RTOL = 1e-6


def smooth_trajectory(n: int = 200, seed: int = 0, dt: float = 1 / 30) -> Trajectory:
    """A moving, turning camera: a noisy helix with smoothly varying yaw/pitch/roll."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0, 4 * np.pi, n)
    pos = np.stack([np.cos(s), np.sin(s), 0.1 * s], axis=1) * 2.0 + rng.normal(scale=0.01, size=(n, 3))
    ypr = np.stack([np.degrees(s) * 0.5, 10 * np.sin(s), 5 * np.cos(2 * s)], axis=1)
    return Trajectory(dt * np.arange(n), make_pose(rotation_from_ypr(*ypr.T), pos))


def perturbed(traj: Trajectory, seed: int = 1, pos_noise: float = 0.02, rot_noise_deg: float = 0.5) -> Trajectory:
    rng = np.random.default_rng(seed)
    noise = rotation_from_ypr(*rng.normal(scale=rot_noise_deg, size=(3, len(traj))))
    return Trajectory(traj.timestamps, make_pose(traj.rotations @ noise,
                                                 traj.positions + rng.normal(scale=pos_noise, size=(len(traj), 3))))


def similarity_transformed(traj: Trajectory, seed: int = 5, scale: float = 3.7) -> Trajectory:
    """Apply a known similarity to a trajectory: rotation R_s C_i, centre s R_s c_i + t."""
    r = random_rotations(1, seed)[0]
    t = np.array([10.0, -4.0, 2.5])
    return Trajectory(traj.timestamps, make_pose(r @ traj.rotations, scale * traj.positions @ r.T + t))


# --------------------------------------------------------------------------- #
# evo on real trajectories
# --------------------------------------------------------------------------- #


@pytest.fixture(scope="module")
def evo():
    import evo  # noqa: F401 - the reference implementation (test extra)
    from evo.core import metrics, sync
    from evo.core.units import Unit
    from evo.tools import file_interface

    return metrics, sync, Unit, file_interface


@pytest.fixture(scope="module")
def real_pairs(evo):
    shared_file("trajectories")
    _, sync, _, fi = evo
    out = {}
    for gt_name, est_name in PAIRS:
        read_ref = fi.read_euroc_csv_trajectory if gt_name.endswith(".csv") else fi.read_tum_trajectory_file
        ref_gt, ref_est = sync.associate_trajectories(read_ref(str(DATA / gt_name)),
                                                      fi.read_tum_trajectory_file(str(DATA / est_name)))
        gt, est = associate(read_trajectory(DATA / gt_name), read_tum(DATA / est_name))
        out[est_name] = (gt, est, ref_gt, ref_est)
    return out


def evo_aligned(ref_gt, ref_est, align: str):
    est = copy.deepcopy(ref_est)
    if align != "none":
        est.align(ref_gt, correct_scale=align in ("sim3", "scale"), correct_only_scale=align == "scale")
    return est


@pytest.mark.parametrize("est_name", [p[1] for p in PAIRS])
def test_ate_equals_evo_ape_sim3_rmse(real_pairs, evo, est_name):
    metrics, *_ = evo
    gt, est, ref_gt, ref_est = real_pairs[est_name]
    ape_metric = metrics.APE(metrics.PoseRelation.translation_part)
    ape_metric.process_data((ref_gt, evo_aligned(ref_gt, ref_est, "sim3")))
    reference = ape_metric.get_all_statistics()
    assert ate(gt, est) == pytest.approx(reference["rmse"], rel=RTOL)
    ours = ape(gt, est).stats()
    for key, value in reference.items():
        assert ours[key] == pytest.approx(value, rel=RTOL), key
    assert trajectory_metrics(gt, est).ate == pytest.approx(reference["rmse"], rel=RTOL)


ALL_RPE_CASES = [(1, "frames", False), (1, "frames", True), (3, "frames", False), (3, "frames", True),
                 (0.05, "meters", False), (0.05, "meters", True)]
SHORT_RPE_CASES = [(1, "frames", False), (3, "frames", True), (0.05, "meters", False)]


@pytest.mark.parametrize("est_name, relations, cases, aligns", [
    # Keyframe trajectories (32 and 118 poses): every relation, pair rule and alignment.
    pytest.param("freiburg1_xyz-ORB_kf_mono.txt", POSE_RELATIONS, ALL_RPE_CASES, ("none", "sim3", "se3"), id="fr1-orb"),
    pytest.param("fr2_desk_ORB_kf_mono.txt", POSE_RELATIONS, ALL_RPE_CASES, ("none", "sim3", "se3"), id="fr2-orb"),
    # ~800-pose trajectories: the relations behind RPE-t / RPE-r (evo is slow on them).
    pytest.param("freiburg1_xyz-rgbdslam.txt", ("translation_part", "rotation_angle_rad"), SHORT_RPE_CASES,
                 ("none", "sim3"), id="fr1-rgbdslam"),
    pytest.param("V102.txt", ("translation_part", "rotation_angle_deg"), SHORT_RPE_CASES, ("none", "sim3"), id="V102"),
])
def test_rpe_evo_equals_evo_rpe(real_pairs, evo, est_name, relations, cases, aligns):
    metrics, _, unit, _ = evo
    gt, est, ref_gt, ref_est = real_pairs[est_name]
    for align in aligns:
        ref_est_aligned = evo_aligned(ref_gt, ref_est, align)
        for relation in relations:
            for delta, delta_unit, all_pairs in cases:
                rpe = metrics.RPE(metrics.PoseRelation[relation], delta,
                                  unit.frames if delta_unit == "frames" else unit.meters, 0.1, all_pairs)
                rpe.process_data((ref_gt, ref_est_aligned))
                reference = rpe.get_all_statistics()
                ours = rpe_evo(gt, est, delta=delta, unit=delta_unit, pose_relation=relation,
                               all_pairs=all_pairs, align=align)
                assert len(ours.errors) == len(rpe.error)
                for key, value in reference.items():
                    assert ours.stats()[key] == pytest.approx(value, rel=RTOL, abs=1e-12), (
                        relation, delta, delta_unit, all_pairs, align, key)


@pytest.mark.parametrize("est_name", [p[1] for p in PAIRS])
def test_table1_rpe_t_is_eq2_undivided_on_evos_alignment(real_pairs, est_name):
    """Table 1's RPE-T from evo's own Sim(3)-aligned positions and numpy: sqrt(mean | |dg|^2 - |de|^2 |)."""
    gt, est, ref_gt, ref_est = real_pairs[est_name]
    g = ref_gt.positions_xyz
    e = evo_aligned(ref_gt, ref_est, "sim3").positions_xyz
    dg, de = (np.sum(np.diff(p, axis=0) ** 2, axis=1) for p in (g, e))
    assert trajectory_metrics(gt, est).rpe_t == pytest.approx(math.sqrt(np.mean(np.abs(dg - de))), rel=1e-6)


@pytest.mark.parametrize("est_name", [p[1] for p in PAIRS])
def test_trajectory_metrics_match_the_separate_functions(real_pairs, est_name):
    gt, est, *_ = real_pairs[est_name]
    m = trajectory_metrics(gt, est)
    assert m.rpe_t == pytest.approx(rpe_t_paper(gt, est, normalized=False), rel=1e-12)  # Table 1's, metres
    assert m.rpe_t_star == pytest.approx(rpe_t_paper(gt, est), rel=1e-12)  # the supplement's RPE*-t
    assert m.rpe_r == pytest.approx(rpe_r_paper(gt, est), rel=1e-12)
    assert m.rpe_t_evo == pytest.approx(rpe_evo(gt, est, align="sim3").rmse, rel=1e-9)
    assert m.rpe_r_evo == pytest.approx(
        rpe_evo(gt, est, align="sim3", pose_relation="rotation_angle_rad").rmse, rel=1e-9)


# --------------------------------------------------------------------------- #
# Umeyama and invariance
# --------------------------------------------------------------------------- #


def test_umeyama_recovers_a_known_similarity():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(50, 3))
    for seed, scale in [(1, 0.3), (2, 1.0), (3, 42.0)]:
        r = random_rotations(1, seed)[0]
        t = rng.normal(size=3) * 10
        sim = umeyama(src, scale * src @ r.T + t)
        np.testing.assert_allclose(sim.rotation, r, atol=1e-12)
        np.testing.assert_allclose(sim.translation, t, atol=1e-10)
        assert sim.scale == pytest.approx(scale, rel=1e-12)
        np.testing.assert_allclose(sim.apply_points(src), scale * src @ r.T + t, atol=1e-10)
        rigid = umeyama(src, src @ r.T + t, with_scale=False)
        assert rigid.scale == 1.0
        np.testing.assert_allclose(rigid.rotation, r, atol=1e-12)


def test_umeyama_returns_a_proper_rotation_for_mirrored_points():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(30, 3))
    sim = umeyama(src, src * np.array([1.0, 1.0, -1.0]))
    assert np.linalg.det(sim.rotation) == pytest.approx(1.0)


def test_metrics_are_invariant_to_a_similarity_of_the_estimate():
    gt = smooth_trajectory()
    est = perturbed(gt)
    moved = similarity_transformed(est)
    assert ate(gt, moved) == pytest.approx(ate(gt, est), rel=1e-9)
    assert rpe_t_paper(gt, moved) == pytest.approx(rpe_t_paper(gt, est), rel=1e-9)
    assert rpe_r_paper(gt, moved) == pytest.approx(rpe_r_paper(gt, est), rel=1e-9)
    for relation in ("translation_part", "rotation_angle_rad"):
        assert rpe_evo(gt, moved, pose_relation=relation, align="sim3").rmse == pytest.approx(
            rpe_evo(gt, est, pose_relation=relation, align="sim3").rmse, rel=1e-9)
    a, b = trajectory_metrics(gt, est), trajectory_metrics(gt, moved)
    for key in ("ate", "rpe_t", "rpe_r", "rpe_t_evo", "rpe_r_evo"):
        assert getattr(b, key) == pytest.approx(getattr(a, key), rel=1e-9), key
    assert ate(gt, similarity_transformed(gt, scale=0.01)) == pytest.approx(0.0, abs=1e-9)


def test_alignment_modes():
    gt = smooth_trajectory()
    scaled = similarity_transformed(gt, scale=2.0)
    assert fit_alignment(gt, scaled, "sim3").scale == pytest.approx(0.5)
    assert fit_alignment(gt, scaled, "se3").scale == 1.0
    assert fit_alignment(gt, scaled, "none").scale == 1.0
    only_scale = fit_alignment(gt, scaled, "scale")
    np.testing.assert_array_equal(only_scale.rotation, np.eye(3))
    assert ate(gt, scaled, align="se3") > 1.0
    with pytest.raises(InvalidInputError, match="align"):
        ate(gt, scaled, align="sim2")


# --------------------------------------------------------------------------- #
# The paper's formulas on hand-made cases
# --------------------------------------------------------------------------- #


def line_trajectory(steps, rotations=None) -> Trajectory:
    pos = np.zeros((len(steps) + 1, 3))
    pos[1:, 0] = np.cumsum(steps)
    rot = np.broadcast_to(np.eye(3), (len(pos), 3, 3)) if rotations is None else rotations
    return Trajectory(np.arange(len(pos), dtype=float), make_pose(rot, pos))


def test_rpe_t_paper_on_known_steps():
    gt = line_trajectory([2.0, 2.0, 2.0, 2.0])
    est = line_trajectory([2.0, 4.0, 2.0, 4.0])
    # |dg^2 - de^2| / dg^2 = 0, 3, 0, 3 -> sqrt(mean) = sqrt(1.5); unnormalised: 0, 12, 0, 12 -> sqrt(6)
    assert rpe_t_paper(gt, est, align="none") == pytest.approx(math.sqrt(1.5))
    assert rpe_t_paper(gt, est, align="none", normalized=False) == pytest.approx(math.sqrt(6.0))
    assert rpe_t_paper(gt, gt) == pytest.approx(0.0, abs=1e-12)


def test_rpe_t_skips_zero_length_gt_steps():
    gt = line_trajectory([1.0, 0.0, 1.0, 1.0])  # the camera stands still for one step
    est = line_trajectory([1.0, 0.5, 1.0, 1.0])
    value = rpe_t_paper(gt, est, align="none")
    assert math.isfinite(value) and value == pytest.approx(0.0)
    still = line_trajectory([0.0, 0.0, 0.0])
    with pytest.raises(DegenerateTrajectoryError):
        rpe_t_paper(still, est.subset(np.arange(4)), align="none")


def test_rpe_r_paper_on_a_known_rotation_error():
    theta = 0.01
    n = 20
    gt = line_trajectory(np.ones(n - 1))
    est = line_trajectory(np.ones(n - 1), rotation_from_ypr(np.zeros(n), np.zeros(n), np.degrees(theta) * np.arange(n)))
    # every relative-relative rotation is Rz(theta): RPE-r = sqrt(theta)
    assert rpe_r_paper(gt, est) == pytest.approx(math.sqrt(theta), rel=1e-7)
    assert rpe_evo(gt, est, pose_relation="rotation_angle_rad").mean == pytest.approx(theta, rel=1e-9)
    assert rpe_r_paper(gt, gt) == pytest.approx(0.0, abs=1e-6)  # clamped acos: no NaN at 0


# --------------------------------------------------------------------------- #
# Degenerate inputs
# --------------------------------------------------------------------------- #


def test_constant_estimate_has_a_defined_ate_and_fails():
    gt = smooth_trajectory()
    const = Trajectory(gt.timestamps, np.broadcast_to(gt.poses[0], gt.poses.shape))
    sim = fit_alignment(gt, const)
    assert sim.scale == 0.0 and sim.degenerate == CONSTANT_ESTIMATE
    spread = math.sqrt(np.mean(np.sum((gt.positions - gt.positions.mean(axis=0)) ** 2, axis=1)))
    assert ate(gt, const) == pytest.approx(spread, rel=1e-12)
    assert rpe_t_paper(gt, const) == pytest.approx(1.0)
    result = evaluate_clip(gt, const, clip_id="c", method="m")
    assert result.failed and CONSTANT_ESTIMATE in result.reasons and result.degenerate == CONSTANT_ESTIMATE
    assert all(math.isfinite(v) for v in (result.ate, result.rpe_t, result.rpe_r, result.rpe_t_evo, result.rpe_r_evo))


def test_collinear_estimate_is_aligned():
    gt = line_trajectory(np.linspace(0.5, 1.5, 30))
    est = similarity_transformed(gt, scale=0.2)
    assert ate(gt, est) == pytest.approx(0.0, abs=1e-9)
    bent = smooth_trajectory(31)
    value = ate(bent, est)
    assert math.isfinite(value) and value > 0


def test_one_and_two_poses():
    gt = smooth_trajectory(2)
    est = perturbed(gt, pos_noise=0.5)
    assert ate(gt, est) == pytest.approx(0.0, abs=1e-9)  # a similarity fits two points exactly
    assert math.isfinite(rpe_r_paper(gt, est)) and math.isfinite(rpe_t_paper(gt, est))
    with pytest.raises(DegenerateTrajectoryError, match="at least 2"):
        ate(gt.subset([0]), est.subset([0]))
    with pytest.raises(DegenerateTrajectoryError):
        evaluate_clip(gt.subset([0]), est)


def test_static_ground_truth_raises():
    still = Trajectory(np.arange(5.0), np.broadcast_to(np.eye(4), (5, 4, 4)))
    with pytest.raises(DegenerateTrajectoryError, match="ground-truth"):
        ate(still, smooth_trajectory(5))


def test_nan_and_non_orthonormal_arrays_raise_typed_errors():
    gt = smooth_trajectory(10)
    bad = np.array(gt.poses)
    bad[4, 1, 3] = np.nan
    with pytest.raises(ConventionError, match="NaN"):
        ate(gt.poses, bad)
    bad = np.array(gt.poses)
    bad[2, :3, :3] *= 1.01
    with pytest.raises(ConventionError, match="not a rotation"):
        rpe_r_paper(gt.poses, bad)
    with pytest.raises(InvalidInputError, match="correspondence"):
        ate(gt, smooth_trajectory(11))
    with pytest.raises(InvalidInputError):
        umeyama(np.zeros((3, 3)), np.full((3, 3), np.inf))


# --------------------------------------------------------------------------- #
# Clip evaluation and failure rules
# --------------------------------------------------------------------------- #


def test_evaluate_clip_fills_dropped_frames():
    gt = smooth_trajectory(100)
    est = perturbed(gt, pos_noise=0.001, rot_noise_deg=0.01)
    keep = np.setdiff1d(np.arange(100), [0, 1, 50, 51, 52])
    result = evaluate_clip(gt, est.subset(keep), clip_id="c1", method="m")
    assert (result.n_frames, result.n_estimated, result.n_filled, result.n_backfilled) == (100, 95, 5, 2)
    assert result.has_estimate
    source = np.concatenate([[2, 2], np.arange(2, 50), [49, 49, 49], np.arange(53, 100)])
    filled = Trajectory(gt.timestamps, est.poses[source])
    assert result.ate == pytest.approx(ate(gt, filled), rel=1e-12)
    assert result.rpe_r == pytest.approx(rpe_r_paper(gt, filled), rel=1e-12)
    assert result.failed == (result.ate > 0.4 or result.rpe_r > 0.4)
    d = json.loads(json.dumps(result.to_dict()))
    assert d["clip_id"] == "c1" and d["n_filled"] == 5 and isinstance(d["reasons"], list)


def test_evaluate_clip_without_estimate():
    gt = smooth_trajectory(50)
    for est in (None, Trajectory(np.zeros(0), np.zeros((0, 4, 4)))):
        r = evaluate_clip(gt, est, clip_id="c", method="m")
        assert not r.has_estimate and r.failed and r.reasons == (NO_ESTIMATE,) and r.ate is None
    far = smooth_trajectory(50).with_timestamps(np.arange(50) + 1000.0)
    r = evaluate_clip(gt, far)
    assert not r.has_estimate and r.reasons == (NO_MATCH,)


def test_failure_rules():
    assert failure(None, None) == (True, (NO_ESTIMATE,))
    assert failure(0.1, 0.1) == (False, ())
    assert failure(0.5, 0.1) == (True, ("ate>0.4",))
    assert failure(0.1, 0.5) == (True, ("rpe_r>0.4",))
    assert failure(0.4, 0.4) == (False, ())  # strictly greater fails
    both = FailureThresholds(rule="all")
    assert failure(0.5, 0.1, thresholds=both)[0] is False
    assert failure(0.5, 0.5, thresholds=both) == (True, ("ate>0.4", "rpe_r>0.4"))
    assert failure(9.0, 0.1, thresholds=FailureThresholds(ate=None)) == (False, ())
    assert failure(0.1, 0.1, 2.0, thresholds=FailureThresholds(rpe_t=1.0)) == (True, ("rpe_t>1",))
    assert failure(0.1, 0.1, degenerate=CONSTANT_ESTIMATE) == (True, (CONSTANT_ESTIMATE,))
    with pytest.raises(InvalidInputError):
        FailureThresholds(ate=-1.0)
    with pytest.raises(InvalidInputError):
        FailureThresholds(rule="most")


def test_evaluate_clip_keeps_why_no_timestamp_matched():
    gt = smooth_trajectory(50)
    unix = perturbed(gt).with_timestamps(gt.timestamps + 1305031128.690449)  # Unix time, not clip time
    r = evaluate_clip(gt, unix, clip_id="c", method="m")
    assert not r.has_estimate and r.reasons == (NO_MATCH,)
    assert "no pose within" in r.match_error and "1305031128.690449" in r.match_error
    assert json.loads(json.dumps(r.to_dict()))["match_error"] == r.match_error
    assert evaluate_clip(gt, perturbed(gt)).match_error is None


def test_min_estimated_frames_fails_sparse_estimates_only_when_asked():
    paper10 = FailureThresholds(min_estimated=10)
    assert failure(0.1, 0.1, n_estimated=5, thresholds=paper10) == (True, (f"{TOO_FEW_ESTIMATED}10",))
    assert failure(0.1, 0.1, n_estimated=10, thresholds=paper10) == (False, ())
    assert failure(0.1, 0.1, n_estimated=5) == (False, ())  # off by default
    all10 = FailureThresholds(rule="all", min_estimated=10)  # fails whatever the rule
    assert failure(0.5, 0.1, n_estimated=5, thresholds=all10) == (True, ("n_estimated<10", "ate>0.4"))
    gt = smooth_trajectory(240)
    est = perturbed(gt, pos_noise=0.001, rot_noise_deg=0.01).subset(np.arange(5))  # 5 of 240 frames tracked
    default = evaluate_clip(gt, est, clip_id="c", method="m")
    assert default.n_estimated == 5 and default.n_filled == 235
    strict = evaluate_clip(gt, est, clip_id="c", method="m", thresholds=paper10)
    assert strict.failed and "n_estimated<10" in strict.reasons and strict.ate == default.ate
    assert rethreshold([default], paper10)[0].reasons == strict.reasons
    for bad in (0, -3, 2.5, True, "10"):
        with pytest.raises(InvalidInputError, match="min_estimated"):
            FailureThresholds(min_estimated=bad)


def clip(method, clip_id, ate_v, rpe_r=0.1, rpe_t=0.2, thresholds=FailureThresholds()):
    if ate_v is None:
        return ClipMetrics(clip_id=clip_id, method=method, has_estimate=False, n_frames=10)
    failed, reasons = failure(ate_v, rpe_r, rpe_t, thresholds=thresholds)
    return ClipMetrics(clip_id=clip_id, method=method, has_estimate=True, ate=ate_v, rpe_r=rpe_r, rpe_t=rpe_t,
                       n_frames=10, n_estimated=10, failed=failed, reasons=reasons)


def test_summarize_table1_row():
    results = [clip("A", "c1", 0.1, 0.2, 0.3), clip("A", "c2", 0.3, 0.6, 0.1), clip("A", "c3", 1.1, 0.1, 0.2),
               clip("A", "c4", None)]
    row = summarize(results)
    ates = np.array([0.1, 0.3, 1.1])
    assert row.method == "A" and (row.n_clips, row.n_with_estimate, row.n_failed) == (4, 3, 3)
    assert row.failure_rate == pytest.approx(75.0)
    assert row.ate_median == pytest.approx(0.3) and row.ate_mean == pytest.approx(ates.mean())
    assert row.ate_std == pytest.approx(ates.std())
    assert row.rpe_r_mean == pytest.approx(0.3) and row.rpe_t_mean == pytest.approx(0.2)
    empty = summarize([clip("B", "c1", None)])
    assert empty.ate_median is None and empty.rpe_r_std is None and empty.failure_rate == 100.0
    assert [r.method for r in summarize_methods(results + [clip("B", "c1", 0.2)])] == ["A", "B"]
    with pytest.raises(InvalidInputError, match="twice"):
        summarize(results + [clip("A", "c1", 0.2)])
    relaxed = rethreshold(results, FailureThresholds(ate=2.0, rpe_r=1.0))
    assert summarize(relaxed).n_failed == 1


def test_by_group_easiest_and_hardest():
    results = [clip("A", "c1", 0.1, 0.5), clip("A", "c2", 0.9, 0.1), clip("A", "c3", 0.5, 0.3),
               clip("B", "c1", 0.2, 0.2), clip("B", "c2", None), clip("B", "c3", 0.4, 0.4)]
    groups = {"c1": ["speed", "crowd"], "c2": "fluid", "c3": ("crowd",)}
    table = by_group(results, groups)
    assert table.methods == ["A", "B"] and table.groups == ["crowd", "fluid", "speed"]
    assert table.cells["A"]["crowd"].ate_median == pytest.approx(0.3)
    assert table.cells["A"]["crowd"].rpe_r_mean == pytest.approx(0.4)
    assert table.easiest["A"] == {"ate_median": "speed", "rpe_r_mean": "fluid"}
    assert table.hardest["A"] == {"ate_median": "fluid", "rpe_r_mean": "speed"}
    assert table.cells["B"]["fluid"].ate_median is None and table.cells["B"]["fluid"].failure_rate == 100.0
    assert table.easiest["B"]["ate_median"] == "speed"
    assert by_group(results, {"c1": "orbit"}).n_ungrouped == 4
    assert "cells" in table.to_dict()
    with pytest.raises(InvalidInputError):
        by_group(results, groups, metrics=("speed",))


def test_failure_sweep():
    results = [clip("A", "c1", 0.1), clip("A", "c2", 0.5), clip("A", "c3", None), clip("B", "c1", 2.0)]
    sweep = failure_sweep(results, [0.0, 0.2, 1.0, 3.0])
    np.testing.assert_allclose(sweep.rates["A"], [100, 200 / 3, 100 / 3, 100 / 3])
    np.testing.assert_allclose(sweep.rates["B"], [100, 100, 100, 0])
    default = failure_sweep(results)
    assert np.all(np.diff(default.rates["A"]) <= 0)
    assert sweep.to_dict()["thresholds"] == [0.0, 0.2, 1.0, 3.0]


def test_clip_set_signature():
    assert clip_set_signature(["b", "a", "a"]) == clip_set_signature(["a", "b"])
    assert clip_set_signature(["a", "b"]) != clip_set_signature(["a", "c"])
    assert len(clip_set_signature([])) == 64


# --------------------------------------------------------------------------- #
# GT cross-validation
# --------------------------------------------------------------------------- #


def test_tau_threshold():
    gt = line_trajectory(np.full(10, 0.5))
    assert tau_threshold(gt) == pytest.approx(1.5)
    assert tau_threshold(gt, squared=True) == pytest.approx(2.25)


def test_cross_validate():
    gt = smooth_trajectory(300)
    good = similarity_transformed(perturbed(gt, pos_noise=0.002, rot_noise_deg=0.05), scale=0.3)
    cv = cross_validate(gt, good)
    assert cv.passed and all(cv.checks.values())
    assert cv.thresholds["ate"] == pytest.approx(2 * cv.tau)
    bad = perturbed(gt, seed=3, pos_noise=1.0, rot_noise_deg=20)
    cv = cross_validate(gt, bad)
    assert not cv.passed and not cv.checks["ate"] and not cv.checks["rpe_r"]
    const = Trajectory(gt.timestamps, np.broadcast_to(gt.poses[0], gt.poses.shape))
    assert not cross_validate(gt, const).passed


def test_similarity_matrix():
    r = random_rotations(1, 3)[0]
    sim = Similarity(r, np.array([1.0, 2.0, 3.0]), 2.0)
    p = np.array([[0.5, -1.0, 2.0]])
    np.testing.assert_allclose((sim.matrix @ np.append(p[0], 1.0))[:3], sim.apply_points(p)[0])


def test_library_never_imports_evo():
    code = ("import sys, orbit_dataset.evaluation.metrics, orbit_dataset.evaluation.scoring, orbit_dataset.trajectories, "
            "orbit_dataset.cli.metrics; bad = [m for m in sys.modules if m.split('.')[0] == 'evo']; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_docstrings_point_to_documentation_that_exists():
    import re

    import orbit_dataset.evaluation.metrics as metrics_mod
    import orbit_dataset.evaluation.scoring as evaluation_mod

    root = REPO
    for mod in (metrics_mod, evaluation_mod):
        for ref in re.findall(r"docs/[\w./-]+", mod.__doc__ or ""):
            assert (root / ref).exists(), f"{mod.__name__} points to {ref}, which does not exist"
    assert "docs/metrics.md, section *Metrics*" in metrics_mod.__doc__
    doc = (root / "docs" / "metrics.md").read_text(encoding="utf-8")
    assert "\n## Metrics\n" in doc and "### Choices the paper leaves open" in doc
