"""``orbit metrics``: parse -> library -> JSON, tested through its register()/func
and through ``orbit_dataset.cli.main`` with the subcommand list patched."""

from __future__ import annotations

import argparse
import copy
import json
from pathlib import Path

import numpy as np
import pytest

import orbit_dataset.cli as cli
from orbit_dataset.cli import metrics as metrics_cmd
from orbit_dataset.metrics import ate
from orbit_dataset.rotations import make_pose, rotation_from_ypr
from orbit_dataset.trajectory_io import Trajectory, write_kitti, write_tum

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "trajectories"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason=f"real trajectories not found at {DATA}")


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
    pytest.importorskip("evo", reason="evo (test extra) is the reference implementation")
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
    assert report["failure"] == {"failed": False, "reasons": [], "thresholds": {"ate": 0.1, "rpe_r": 0.4}}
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
