"""``orbit metrics``: parse -> library -> JSON, tested through its register()/func
and through ``orbit_dataset.cli.main`` with the subcommand list patched."""

from __future__ import annotations

import argparse
import copy
import json

import numpy as np
import pytest

import orbit_dataset.cli as cli
from orbit_dataset.cli import metrics as metrics_cmd
from orbit_dataset.evaluation.metrics import ate
from orbit_dataset.evaluation.scoring import evaluate_clip
from orbit_dataset.geometry.rotations import make_pose, rotation_from_ypr
from orbit_dataset.trajectories.container import Trajectory
from orbit_dataset.trajectories.files import write_kitti, write_tum
from orbit_dataset.trajectories.readers import read_tum
from tests.support.paths import TRAJECTORIES

DATA = TRAJECTORIES
needs_data = pytest.mark.usefixtures("trajectories")  # fails with a clear message without ../shared


def parse(argv):
    parser = argparse.ArgumentParser(prog="orbit")
    sub = parser.add_subparsers(dest="command")
    metrics_cmd.register(sub)
    return parser.parse_args(["metrics", *argv])


def run_json(argv, capsys) -> dict:
    args = parse(argv)
    assert args.func(args) == 0
    return json.loads(capsys.readouterr().out)


def helix(n=120, seed=0) -> Trajectory:
    rng = np.random.default_rng(seed)
    s = np.linspace(0, 3 * np.pi, n)
    pos = np.stack([np.cos(s), np.sin(s), 0.2 * s], axis=1) + rng.normal(scale=0.005, size=(n, 3))
    rot = rotation_from_ypr(np.degrees(s) * 0.3, 5 * np.sin(s), np.zeros(n))
    return Trajectory(np.arange(n) / 30.0, make_pose(rot, pos))


@needs_data
def test_euroc_pair_matches_evo(capsys):
    import evo  # noqa: F401 - the reference implementation (test extra)
    from evo.core import metrics, sync
    from evo.tools import file_interface as fi

    gt_path, est_path = DATA / "V102_groundtruth.csv", DATA / "V102.txt"
    report = run_json(["--format", "euroc", str(gt_path), str(est_path), "--cross-validate"], capsys)
    ref_gt, ref_est = sync.associate_trajectories(fi.read_euroc_csv_trajectory(str(gt_path)),
                                                  fi.read_tum_trajectory_file(str(est_path)))
    assert report["est"]["format"] == "tum" and report["n_matched"] == ref_gt.num_poses
    aligned = copy.deepcopy(ref_est)
    aligned.align(ref_gt, correct_scale=True)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref_gt, aligned))
    assert report["ate"] == pytest.approx(ape.get_statistic(metrics.StatisticsType.rmse), rel=1e-6)
    rpe = metrics.RPE(metrics.PoseRelation.rotation_angle_rad)
    rpe.process_data((ref_gt, aligned))
    assert report["evo"]["rpe"]["rotation_angle_rad"]["rmse"] == pytest.approx(
        rpe.get_statistic(metrics.StatisticsType.rmse), rel=1e-6)
    assert set(report["cross_validation"]["checks"]) == {"ate", "rpe_r", "rpe_t"}
    assert report["failure"]["failed"] is False


def test_tum_pair_and_options(tmp_path, capsys):
    gt = helix()
    est = Trajectory(gt.timestamps + 0.002, gt.poses.copy())
    write_tum(tmp_path / "gt.txt", gt)
    write_tum(tmp_path / "est.txt", est)
    report = run_json([str(tmp_path / "gt.txt"), str(tmp_path / "est.txt"), "--rpe-delta", "5", "--all-pairs",
                       "--align", "se3", "--ate-threshold", "0.1"], capsys)
    assert report["gt"]["format"] == report["est"]["format"] == "tum"
    assert report["ate"] == pytest.approx(0.0, abs=1e-9) and report["alignment"]["scale"] == pytest.approx(1.0)
    assert report["evo"]["rpe"]["delta"] == 5 and report["evo"]["rpe"]["all_pairs"] is True
    assert report["failure"]["failed"] is False and report["failure"]["reasons"] == []
    assert report["failure"]["thresholds"] == {"ate": 0.1, "rpe_r": 0.4}
    assert report["failure"]["computed_on"].startswith("the 120 associated pose pairs only (of 120 GT poses)")
    assert "cross_validation" not in report


def test_kitti_pair_by_row(tmp_path, capsys):
    gt = helix(60)
    est_poses = np.array(gt.poses)
    est_poses[:, :3, 3] = est_poses[:, :3, 3] * 2.0 + 1.0  # a scaled, shifted copy
    write_kitti(tmp_path / "gt.txt", gt)
    write_kitti(tmp_path / "est.txt", Trajectory(gt.timestamps, est_poses))
    report = run_json(["--format", "kitti", str(tmp_path / "gt.txt"), str(tmp_path / "est.txt")], capsys)
    assert report["association"] == "row index" and report["n_matched"] == 60
    assert report["ate"] == pytest.approx(ate(gt, Trajectory(gt.timestamps, est_poses)), abs=1e-12)
    assert report["alignment"]["scale"] == pytest.approx(0.5)


def test_errors_go_through_main(tmp_path, capsys, monkeypatch):
    gt = helix()
    write_tum(tmp_path / "gt.txt", gt)
    write_tum(tmp_path / "late.txt", Trajectory(gt.timestamps + 100.0, gt.poses))
    assert cli.main(["metrics", str(tmp_path / "gt.txt"), str(tmp_path / "gt.txt")]) == 0
    assert json.loads(capsys.readouterr().out)["ate"] == pytest.approx(0.0, abs=1e-9)
    assert cli.main(["metrics", str(tmp_path / "gt.txt"), str(tmp_path / "late.txt")]) == 1
    assert "max_diff" in capsys.readouterr().err
    assert cli.main(["metrics", str(tmp_path / "gt.txt"), str(tmp_path / "missing.txt")]) == 1
    assert "does not exist" in capsys.readouterr().err
    write_kitti(tmp_path / "k.txt", gt.subset(np.arange(10)))
    assert cli.main(["metrics", "--format", "kitti", "--est-format", "tum", str(tmp_path / "k.txt"),
                     str(tmp_path / "gt.txt")]) == 1
    assert "matched by row" in capsys.readouterr().err


def test_fill_gives_the_verdict_of_orbit_eval(tmp_path, capsys):
    gt = helix()
    keep = np.r_[0:10, 59:len(gt)]  # frames 10-58 dropped
    est = Trajectory(gt.timestamps[keep], gt.poses[keep])
    write_tum(tmp_path / "gt.txt", gt)
    write_tum(tmp_path / "est.txt", est)
    plain = run_json([str(tmp_path / "gt.txt"), str(tmp_path / "est.txt")], capsys)
    assert plain["n_matched"] == len(keep) and plain["fill"] is None and plain["failure"]["failed"] is False
    assert "--fill" in plain["failure"]["computed_on"] and "left out" in plain["failure"]["computed_on"]
    filled = run_json([str(tmp_path / "gt.txt"), str(tmp_path / "est.txt"), "--fill"], capsys)
    # what orbit eval computes for this clip
    direct = evaluate_clip(read_tum(tmp_path / "gt.txt"), read_tum(tmp_path / "est.txt"), max_diff=0.01)
    assert filled["ate"] == pytest.approx(direct.ate, rel=1e-12) and filled["ate"] > 0.4 > plain["ate"]
    assert filled["rpe_r"] == pytest.approx(direct.rpe_r, rel=1e-12)
    assert filled["failure"]["failed"] is direct.failed is True
    assert filled["failure"]["reasons"] == list(direct.reasons)
    assert filled["fill"] == {"n_frames": 120, "n_estimated": 71, "n_filled": 49, "n_backfilled": 0}
    assert filled["failure"]["computed_on"].startswith("all 120 GT poses, 71 estimated and 49 filled")


def test_nonfinite_and_orthonormalize_flags_and_their_advice(tmp_path, capsys):
    gt = helix(60)
    write_tum(tmp_path / "gt.txt", gt)
    lines = (tmp_path / "gt.txt").read_text().splitlines()
    lines[5] = lines[5].split()[0] + " nan nan nan 0 0 0 1"
    (tmp_path / "nan.txt").write_text("\n".join(lines) + "\n")
    assert cli.main(["metrics", str(tmp_path / "gt.txt"), str(tmp_path / "nan.txt")]) == 1
    err = capsys.readouterr().err
    assert "NaN or inf" in err and "orbit metrics --nonfinite drop" in err
    report = run_json([str(tmp_path / "gt.txt"), str(tmp_path / "nan.txt"), "--nonfinite", "drop"], capsys)
    assert report["est"]["n_poses"] == 59 and report["n_matched"] == 59
    filled = run_json([str(tmp_path / "gt.txt"), str(tmp_path / "nan.txt"), "--nonfinite", "drop", "--fill"], capsys)
    assert filled["fill"]["n_filled"] == 1
    # KITTI: a Sim(3) export needs --orthonormalize (as orbit eval projects it); dropped rows keep their index
    write_kitti(tmp_path / "gt.kitti", gt)
    scaled = np.array(gt.poses)
    scaled[:, :3, :3] *= 1.5
    scaled[7, 0, 3] = np.nan
    np.savetxt(tmp_path / "est.kitti", scaled[:, :3, :].reshape(-1, 12))
    argv = ["--format", "kitti", str(tmp_path / "gt.kitti"), str(tmp_path / "est.kitti")]
    assert cli.main(["metrics", *argv, "--nonfinite", "drop"]) == 1
    err = capsys.readouterr().err
    assert "orbit metrics --orthonormalize" in err
    report = run_json([*argv, "--nonfinite", "drop", "--orthonormalize"], capsys)
    assert report["association"] == "row index" and report["n_matched"] == 59
    assert report["ate"] == pytest.approx(0.0, abs=1e-9)
    mirrored = np.array(gt.poses)
    mirrored[3, :3, :3] = mirrored[3, :3, :3] @ np.diag([1.0, -1.0, 1.0])
    np.savetxt(tmp_path / "mirror.kitti", mirrored[:, :3, :].reshape(-1, 12))
    assert cli.main(["metrics", "--format", "kitti", str(tmp_path / "gt.kitti"), str(tmp_path / "mirror.kitti"),
                     "--orthonormalize"]) == 1
    assert "pose 3" in capsys.readouterr().err


def test_thresholds_accept_none_like_orbit_eval(tmp_path, capsys):
    gt = helix()
    write_tum(tmp_path / "gt.txt", gt)
    far = Trajectory(gt.timestamps, np.array(gt.poses))
    write_tum(tmp_path / "est.txt", far)
    report = run_json([str(tmp_path / "gt.txt"), str(tmp_path / "est.txt"), "--ate-threshold", "none",
                       "--rpe-r-threshold", "none"], capsys)
    assert report["failure"]["thresholds"] == {"ate": None, "rpe_r": None}
    with pytest.raises(SystemExit):
        parse(["a", "b", "--rpe-r-threshold", "-1"])
