"""Windowed mapping (orbit_dataset.sfm.windows): window ranges, chaining by shared poses, and a
windowed rig reconstruction of the synthetic world against its exact ground truth."""

from __future__ import annotations

import numpy as np
import pytest

import tests.support.sfm_views as sv
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.geometry.rotations import make_pose, random_rotations
from orbit_dataset.sfm import CameraSpec, RigSpec, SfmOptions, reconstruct
from orbit_dataset.sfm.windows import WindowSpec, chain_windows


def test_window_ranges_cover_every_frame_with_the_overlap():
    spec = WindowSpec(size=10, overlap=4, min_common=3)
    assert spec.ranges(7) == [(0, 7)]
    r = spec.ranges(33)
    assert r[0] == (0, 10) and r[-1][1] == 33
    covered = sorted({i for lo, hi in r for i in range(lo, hi)})
    assert covered == list(range(33))
    for (a0, a1), (b0, b1) in zip(r, r[1:]):
        assert a1 - b0 >= spec.overlap  # consecutive windows share at least the overlap
    assert all(hi - lo >= spec.size for lo, hi in r)


@pytest.mark.parametrize("kwargs", [dict(size=4), dict(overlap=2, min_common=3), dict(overlap=64),
                                    dict(min_common=2), dict(max_centre_residual=0), dict(size=True)])
def test_bad_window_specs_are_refused(kwargs):
    with pytest.raises(InvalidInputError):
        WindowSpec(**kwargs)


def _path(n, seed=0):
    rng = np.random.default_rng(seed)
    centres = np.cumsum(rng.normal([0, 0, 1.0], 0.2, size=(n, 3)), axis=0)
    return make_pose(random_rotations(n, seed=seed), centres)


def _in_other_frame(poses, s, R, t):
    out = poses.copy()
    out[:, :3, :3] = R @ poses[:, :3, :3]
    out[:, :3, 3] = s * poses[:, :3, 3] @ R.T + t
    return out


def test_windows_in_their_own_frames_chain_back_into_one_trajectory():
    spec = WindowSpec(size=10, overlap=4, min_common=3)
    gt = _path(30)
    windows = []
    for k, (lo, hi) in enumerate(spec.ranges(30)):
        R = random_rotations(1, seed=50 + k)[0]
        w = _in_other_frame(gt[lo:hi], 0.5 + k, R, np.array([k, -k, 2.0 * k]))
        windows.append({i: w[i - lo] for i in range(lo, hi)})
    chains, records = chain_windows(windows, spec)
    assert len(chains) == 1 and [r["joined"] for r in records] == ["first"] + ["chained"] * (len(windows) - 1)
    # the chain is the GT in the first window's frame: one similarity maps it back exactly
    first = windows[0]
    from orbit_dataset.geometry.similarity import similarity_from_poses
    keys = sorted(chains[0])
    sim = similarity_from_poses(gt[keys], np.stack([chains[0][i] for i in keys]))
    assert keys == list(range(30)) and sim.centre_residual.max() < 1e-9 and sim.rotation_residual_deg.max() < 1e-6
    assert all(np.allclose(chains[0][i], first[i]) for i in first)  # shared frames keep the earlier pose


def test_a_window_that_disagrees_or_barely_overlaps_starts_a_new_chain():
    spec = WindowSpec(size=10, overlap=4, min_common=3)
    gt = _path(16, seed=1)
    a = {i: gt[i] for i in range(0, 10)}
    bad = gt[6:16].copy()
    bad[:2, :3, :3] = random_rotations(1, seed=9)[0] @ bad[:2, :3, :3]  # two shared frames turned: they disagree
    chains, records = chain_windows([a, {i: bad[i - 6] for i in range(6, 16)}], spec)
    assert len(chains) == 2 and records[1]["joined"] == "new chain" and records[1]["cause"] == "overlap disagrees"
    chains, records = chain_windows([a, {i: gt[i] for i in range(8, 16)}, {}], spec)  # 2 shared frames
    assert records[1]["cause"] == "too few common frames" and records[2]["joined"] == "no model"


RIG_YAWS = {"front": 0.0, "right": 90.0, "back": 180.0, "left": 270.0}


@pytest.mark.slow
def test_a_windowed_rig_reconstruction_matches_the_exact_ground_truth(tmp_path):
    size, fov = 224, 100.0
    frames = list(range(0, 30))
    K = sv.intrinsics(size, fov)
    for name, yaw in RIG_YAWS.items():
        sv.write_views(tmp_path / "images" / name, frames, yaw, K, size)
    rig = RigSpec([(n, sv.rig_from_view(y)) for n, y in RIG_YAWS.items()])
    spec = WindowSpec(size=12, overlap=5, min_common=4)
    res = reconstruct(tmp_path / "images", CameraSpec(size, size, K, fixed=True), rig=rig, work_dir=tmp_path / "w",
                      options=SfmOptions(max_num_features=1024, sequential_overlap=3, quadratic_overlap=False,
                                         num_threads=-1), frames=[sv.frame_name(i) for i in frames], windows=spec)
    records = res.options["windows"]["windows"]
    assert [r["joined"] for r in records if "window" in r] == ["first"] + ["chained"] * (len(spec.ranges(30)) - 1)
    model = res.best
    G = sv.ground_truth()
    err = sv.pose_errors(model.world_from_rig, {sv.frame_name(i): G[i] for i in frames})
    assert err["n"] >= 28 and err["rre_deg"] < 0.1 and err["ate_frac"] < 0.01 and err["abs_rot_deg"] < 0.3, err
    assert model.num_points3D > 1000 and model.mean_reprojection_error < 1.5
