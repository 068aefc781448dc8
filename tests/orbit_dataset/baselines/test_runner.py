"""`orbit baseline` end to end on two built clips, then `orbit eval`: COLMAP's poses against the exact
synthetic GT, fixed vs estimated intrinsics read back from COLMAP's own model, a recorded failure on
a noisy night clip, resume / --force / variant folders, per-clip timeouts, stride-aware scoring, and an
external `cmd:` program (a fake one written here) read back through TUM, KITTI and nerfstudio."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pycolmap
import pytest

from orbit_dataset.baselines.colmap import SfmBaseline
from orbit_dataset.cli import main
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.evaluation.report import evaluate_predictions
from orbit_dataset.trajectories import read_tum, write_tum
from orbit_dataset.trajectories.container import Trajectory
from tests.support.baseline_release import N_DARK, N_PLAIN, baseline_dataset

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def data():
    return baseline_dataset()


@pytest.fixture(scope="module")
def runs(data, tmp_path_factory):
    """`orbit baseline colmap` with fixed and with estimated intrinsics over both clips."""
    # --timeout 600: ~20 s of CPU per variant, but a 120 s limit was hit once at load average 19 on 2 cores
    rel, root = data
    pred = tmp_path_factory.mktemp("pred")
    for extra in (["--known-intrinsics"], []):
        assert main(["baseline", "colmap", str(root), "--out", str(pred), "--timeout", "600", "--no-progress",
                     *extra]) == 0
    return rel, root, pred


def _rot_deg(R):
    return np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))


def test_colmap_poses_match_the_synthetic_gt(runs, tmp_path):
    rel, root, pred = runs
    gt = rel.clip("plain").world_from_camera()
    est = read_tum(pred / "colmap-known-k" / "plain.txt")
    idx = np.round(est.timestamps * rel.clip("plain").fps).astype(int)
    assert len(idx) == N_PLAIN  # every frame registered (24/24 measured in both variants)
    errs = []
    for a, b in zip(range(len(idx) - 1), range(1, len(idx))):
        rel_gt = gt[idx[a], :3, :3].T @ gt[idx[b], :3, :3]
        rel_est = est.rotations[a].T @ est.rotations[b]
        errs.append(_rot_deg(rel_gt.T @ rel_est))
    assert np.median(errs) < 0.2
    assert main(["eval", str(pred / "colmap-known-k"), "--release", str(root / ".orbit/releases/basetest"),
                 "--data", str(root), "--out", str(tmp_path / "rep")]) == 0
    res = {r["clip_id"]: r for r in json.loads((tmp_path / "rep/report.json").read_text())["results"]}
    pos = gt[:, :3, 3]
    extent = np.linalg.norm(pos.max(0) - pos.min(0))
    assert extent > 0.5 and res["plain"]["ate"] < 0.1 * extent
    assert res["dark"]["reasons"] == ["no_prediction"]


def test_known_intrinsics_really_fix_K(runs):
    rel, root, pred = runs
    K = rel.clip("plain").K
    fixed = pycolmap.Reconstruction(str(pred / "colmap-known-k/.work/plain/sfm/models/00")).cameras
    est = pycolmap.Reconstruction(str(pred / "colmap/.work/plain/sfm/models/00")).cameras
    (cf,), (ce,) = fixed.values(), est.values()
    assert cf.model.name == "PINHOLE" and ce.model.name == "SIMPLE_RADIAL"
    assert cf.params[0] == pytest.approx(K[0, 0], abs=1e-9) and cf.params[2] == pytest.approx(K[0, 2] + 0.5)
    # estimated: refined from COLMAP's 1.2 * max(W, H) = 614 px guess to near the true 215 px, never equal
    assert ce.params[0] != K[0, 0] and ce.params[0] == pytest.approx(K[0, 0], rel=0.02)
    assert ce.params[3] != 0.0  # the radial term was estimated too
    run = json.loads((pred / "colmap/run.json").read_text())
    opts = run["settings"]["options"]
    assert opts["sfm"]["matcher"] == "exhaustive" and opts["sfm"]["ba_function_tolerance"] == 1e-6
    assert run["clips"]["plain"]["info"]["mapper_options"]["ba_global_function_tolerance"] == 1e-6
    assert run["pycolmap_version"] == pycolmap.__version__ and run["clips"]["plain"]["wall_s"] > 0
    # the listed deviations from pycolmap's defaults, with their reasons, at the top of run.json
    assert run["deviations"] == opts["deviations"] == SfmBaseline("colmap").options()["deviations"]
    assert {d["path"] for d in run["deviations"]} >= {"random_seed", "extract_colors", "num_threads"}
    assert all(d["reason"] and d["source"] == "deviation" for d in run["deviations"])
    assert opts["sfm"]["max_num_features"] == 8192 and opts["sfm"]["quadratic_overlap"] is True  # pycolmap's
    assert run["clips"]["plain"]["n_models"] >= 1 and run["clips"]["plain"]["mean_reprojection_error"] < 2


def test_failed_mapping_is_recorded_not_raised(runs):
    _, _, pred = runs
    for name in ("colmap", "colmap-known-k"):
        rec = json.loads((pred / name / "run.json").read_text())["clips"]["dark"]
        assert rec["status"] == "failed" and rec["reason"] == "no_model" and f"none of the {N_DARK}" in rec["error"]
        assert not (pred / name / "dark.txt").exists()


def test_resume_skips_force_redoes_and_variants_stay_apart(runs, capsys):
    _, root, pred = runs
    plain = pred / "colmap-known-k" / "plain.txt"
    before = plain.stat().st_mtime_ns
    assert main(["baseline", "colmap", str(root), "--out", str(pred), "--known-intrinsics", "--no-progress"]) == 0
    assert "0 clip(s) run, 2 skipped" in capsys.readouterr().out and plain.stat().st_mtime_ns == before
    assert main(["baseline", "colmap", str(root), "--out", str(pred), "--known-intrinsics", "--no-progress",
                 "--clips", "plain", "--force"]) == 0
    assert "1 clip(s) run, 0 skipped" in capsys.readouterr().out and plain.stat().st_mtime_ns != before
    assert sorted(p.name for p in pred.iterdir()) == ["colmap", "colmap-known-k"]
    # same folder, other settings: refused
    assert main(["baseline", "colmap", str(root), "--out", str(pred), "--name", "colmap", "--matcher",
                 "sequential", "--no-progress"]) == 1
    assert "other settings" in capsys.readouterr().err


def _stat(pid: int):
    """(state, ppid, session) of a process from /proc, or None when it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return fields[0], int(fields[1]), int(fields[3])


def _session_of_child(driver_pid: int) -> list[int]:
    """The live processes of the session a child of ``driver_pid`` leads (a clip worker after os.setsid)."""
    procs = {int(d): _stat(int(d)) for d in os.listdir("/proc") if d.isdigit()}
    procs = {pid: st for pid, st in procs.items() if st is not None and st[0] != "Z"}
    leaders = [pid for pid, st in procs.items() if st[1] == driver_pid and st[2] == pid]
    return [pid for pid, st in procs.items() if leaders and st[2] == leaders[0]]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_a_signalled_run_takes_its_clip_worker_and_the_methods_program_with_it(data, sig, tmp_path):
    """The driver alone is signalled; the clip worker leads its own session (so Ctrl-C does not reach it) and
    its method's program (`sh -c "sleep 60; ..."`) runs in it. Without die_with_parent (SIGKILL) or the CLI's
    SIGTERM handling they run on, orphaned."""
    _, root = data
    driver = subprocess.Popen([sys.executable, "-m", "orbit_dataset", "baseline", "cmd:sleep 60; echo never > {out}",
                               str(root), "--out", str(tmp_path), "--name", "slow", "--clips", "plain", "--timeout",
                               "300", "--no-progress"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    group: list[int] = []
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and driver.poll() is None:
            group = _session_of_child(driver.pid)
            if any(Path(f"/proc/{pid}/cmdline").read_bytes().startswith(b"sleep\x0060") for pid in group
                   if Path(f"/proc/{pid}").exists()):
                break
            time.sleep(0.05)
        else:
            pytest.fail(f"the method's program was never seen running: {driver.communicate()[1].decode()[-2000:]}")
        assert len(group) >= 3  # the worker, the shell, sleep
        driver.send_signal(sig)
        assert driver.wait(30) == (143 if sig == signal.SIGTERM else -signal.SIGKILL)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(_stat(p) and _stat(p)[0] != "Z" for p in group):
            time.sleep(0.05)
        left = [p for p in group if _stat(p) and _stat(p)[0] != "Z"]
        assert not left, f"still running after the driver got {sig.name}: {left}"
    finally:
        for pid in group:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        if driver.poll() is None:
            driver.kill()


def test_timeout_kills_the_clip_and_records_it(data, tmp_path):
    _, root = data
    t = time.monotonic()
    assert main(["baseline", "cmd:sleep 60; echo never > {out}", str(root), "--out", str(tmp_path), "--name",
                 "slow", "--clips", "plain", "--timeout", "3", "--no-progress"]) == 0
    assert time.monotonic() - t < 30
    rec = json.loads((tmp_path / "slow/run.json").read_text())["clips"]["plain"]
    assert rec["status"] == "failed" and rec["reason"] == "timeout"


FAKE = textwrap.dedent('''
    """A fake pose method: writes the GT poses it was handed (test only) in the asked format."""
    import json, os, sys
    import numpy as np
    fmt, gt_file = sys.argv[1], sys.argv[2]
    gt = np.load(gt_file)[os.environ["ORBIT_CLIP"]]
    rows = [l.split() for l in open(os.environ["ORBIT_TIMESTAMPS"])]
    K = np.loadtxt(os.environ["ORBIT_K"])
    cams = open(os.environ["ORBIT_CAMERAS"]).read().split("\\n")[1].split()
    intr = json.load(open(os.environ["ORBIT_INTRINSICS"]))
    assert float(cams[6]) == K[0, 2] + 0.5 == intr["colmap_cx"] and os.path.isdir(os.environ["ORBIT_FRAMES"])
    keep = list(range(len(rows)))[:-1]          # the method "drops" the last given frame
    idx = [int(rows[k][0][:6]) for k in keep]
    out = os.environ["ORBIT_OUT"]
    S = np.diag([2.0, 2.0, 2.0, 1.0]); S[:3, 3] = [5, -1, 3]  # another world frame and scale
    P = np.array([S @ gt[i] for i in idx])
    P[:, :3, :3] = gt[idx, :3, :3]
    if fmt == "kitti":
        np.savetxt(out, P[:, :3, :].reshape(-1, 12))
    elif fmt == "nerfstudio":
        gl = P @ np.diag([1.0, -1.0, -1.0, 1.0])
        json.dump({"frames": [{"file_path": "images/" + rows[k][0], "transform_matrix": m.tolist()}
                              for k, m in zip(keep, gl)]}, open(out, "w"))
''')


@pytest.mark.parametrize("fmt,output", [("kitti", "poses.txt"), ("nerfstudio", "transforms.json")])
def test_external_command_round_trip_with_stride(data, tmp_path, fmt, output):
    rel, root = data
    gt_file = tmp_path / "gt.npz"
    np.savez(gt_file, **{c.id: c.world_from_camera() for c in rel.clips})
    (tmp_path / "fake.py").write_text(FAKE)
    cmd = f"cmd:{sys.executable} {tmp_path / 'fake.py'} {fmt} {gt_file}"
    assert main(["baseline", cmd, str(root), "--out", str(tmp_path / "pred"), "--name", "fake", "--stride", "3",
                 "--output", output, "--no-progress"]) == 0
    run = json.loads((tmp_path / "pred/fake/run.json").read_text())
    assert run["stride"] == 3 and run["clips"]["plain"]["n_given"] == len(range(0, N_PLAIN, 3))
    rep = evaluate_predictions(root / ".orbit/releases/basetest", {"fake": tmp_path / "pred/fake"}, data_dir=root)
    res = {r.clip_id: r for r in rep.results}
    # scored on the 8 given frames 0, 3, ..., 21; the dropped one (21) is filled, not a stride gap
    n_given = len(range(0, N_PLAIN, 3))
    assert (res["plain"].n_frames, res["plain"].n_estimated, res["plain"].n_filled) == (n_given, n_given - 1, 1)
    assert res["plain"].scale == pytest.approx(0.5, rel=0.2)  # the filled last frame pulls the fit a little
    assert rep.methods[0].stride == 3


def test_stride_scoring_against_unstrided(data, tmp_path):
    rel, root = data
    clip = rel.clip("plain")
    ts, poses = np.asarray(clip.timestamps), clip.world_from_camera()
    for name, stride in (("strided", 3), ("plain-run", 1)):
        d = tmp_path / name
        d.mkdir()
        keep = np.arange(0, len(ts), 3)
        write_tum(d / "plain.txt", Trajectory(ts[keep], poses[keep]))
        (d / "run.json").write_text(json.dumps({"stride": stride}))
    rep = evaluate_predictions(root / ".orbit/releases/basetest", {"s": tmp_path / "strided",
                                                                    "u": tmp_path / "plain-run"}, data_dir=root)
    s, u = ({r.method: r for r in rep.results if r.clip_id == "plain"}[m] for m in "su")
    n = len(keep)
    assert (s.n_frames, s.n_estimated, s.n_filled) == (n, n, 0) and s.ate < 1e-9
    assert (u.n_frames, u.n_estimated, u.n_filled) == (N_PLAIN, n, N_PLAIN - n) and u.ate > 1e-4  # gaps filled by copying
    (tmp_path / "strided/run.json").write_text(json.dumps({"stride": 0}))
    with pytest.raises(InvalidInputError, match="stride"):
        evaluate_predictions(root / ".orbit/releases/basetest", {"s": tmp_path / "strided"}, data_dir=root)


def test_cli_refuses_unknown_method(data, capsys):
    _, root = data
    assert main(["baseline", "orbslam", str(root), "--out", os.devnull]) == 1
    assert "unknown METHOD" in capsys.readouterr().err


def test_a_nan_in_a_methods_info_is_written_as_null_not_a_crash():
    """A method's info with NaN (a Python, numpy or array NaN, e.g. a model's per-image error) is written
    to result.json as strict JSON with null, and read back as the method reported everything else."""
    from orbit_dataset.baselines.runner import result_json

    out = {"failure": None, "n_registered": np.int64(5), "frames_s": 1.5,
           "info": {"err": float("nan"), "per_image": np.array([0.5, np.nan, np.inf]), "f32": np.float32("nan"),
                    "ok": np.float32(0.25), "nested": [{"x": -np.inf}]}}
    back = json.loads(result_json(out))
    assert back == {"failure": None, "n_registered": 5, "frames_s": 1.5,
                    "info": {"err": None, "per_image": [0.5, None, None], "f32": None, "ok": 0.25,
                             "nested": [{"x": None}]}}
    with pytest.raises(ValueError):  # the old encoding: the child died before writing its result
        json.dumps(out, default=lambda v: v.tolist() if isinstance(v, np.ndarray) else v.item(), allow_nan=False)
