"""Trajectory readers/writers, validation and timestamp association.

evo is the reference for the TUM / EuRoC readers and for association; the real
trajectories are read from ../shared/data/trajectories (never copied here).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from orbit_dataset.conventions import quaternion_wxyz_from_xyzw
from orbit_dataset.errors import (
    AssociationError,
    ConventionError,
    InvalidInputError,
    OrbitFileNotFoundError,
    TrajectoryFormatError,
)
from orbit_dataset.geometry.rotations import (
    invert_pose,
    make_pose,
    quaternion_translation_from_pose,
    random_rotations,
    rotation_from_quaternion,
)
from orbit_dataset.trajectories.association import associate, match_to_frames, matching_time_indices
from orbit_dataset.trajectories.container import Trajectory
from orbit_dataset.trajectories.files import (
    detect_format,
    find_predictions,
    read_trajectory,
    write_kitti,
    write_tum,
)
from orbit_dataset.trajectories.readers import (
    frame_index_from_name,
    read_colmap_images,
    read_euroc,
    read_kitti,
    read_numpy,
    read_tum,
)
from tests.support.paths import TRAJECTORIES

DATA = TRAJECTORIES
needs_data = pytest.mark.usefixtures("trajectories")  # fails with a clear message without ../shared


def random_trajectory(n: int = 20, seed: int = 0, t0: float = 0.0, dt: float = 0.1) -> Trajectory:
    rng = np.random.default_rng(seed)
    poses = make_pose(random_rotations(n, seed), rng.normal(size=(n, 3)))
    return Trajectory(t0 + dt * np.arange(n), poses, name=f"random{seed}")


def evo_modules():
    import evo  # noqa: F401 - the reference implementation (test extra)
    from evo.core import sync
    from evo.tools import file_interface

    return sync, file_interface


# --------------------------------------------------------------------------- #
# Trajectory validation
# --------------------------------------------------------------------------- #


def test_trajectory_is_validated_and_read_only():
    traj = random_trajectory(5)
    assert traj.poses.shape == (5, 4, 4) and traj.timestamps.dtype == np.float64
    with pytest.raises(ValueError):
        traj.poses[0, 0, 0] = 2.0
    np.testing.assert_array_equal(traj.positions, traj.poses[:, :3, 3])
    assert len(Trajectory(np.zeros(0), np.zeros((0, 4, 4)))) == 0


def test_trajectory_rejects_bad_input_with_index():
    traj = random_trajectory(6)
    poses = np.array(traj.poses)
    poses[3, 0, 3] = np.nan
    with pytest.raises(ConventionError, match="index 3"):
        Trajectory(traj.timestamps, poses)
    poses = np.array(traj.poses)
    poses[4, :3, :3] *= 1.5
    with pytest.raises(ConventionError, match="index 4"):
        Trajectory(traj.timestamps, poses)
    with pytest.raises(InvalidInputError, match="non-decreasing"):
        Trajectory(traj.timestamps[::-1], traj.poses)
    with pytest.raises(InvalidInputError, match="shape"):
        Trajectory(traj.timestamps[:-1], traj.poses)
    with pytest.raises(InvalidInputError):
        Trajectory(np.full(6, np.inf), traj.poses)


def test_duplicate_timestamps_are_allowed():
    traj = random_trajectory(4)
    Trajectory([0.0, 1.0, 1.0, 2.0], traj.poses)


# --------------------------------------------------------------------------- #
# Readers and writers
# --------------------------------------------------------------------------- #


@needs_data
def test_read_tum_matches_evo():
    _, fi = evo_modules()
    for name in ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt"):
        ours = read_tum(DATA / name)
        ref = fi.read_tum_trajectory_file(str(DATA / name))
        np.testing.assert_array_equal(ours.timestamps, ref.timestamps)
        np.testing.assert_allclose(ours.poses, np.array(ref.poses_se3), atol=1e-12)


@needs_data
def test_read_euroc_matches_evo_and_keeps_nanoseconds():
    _, fi = evo_modules()
    ours = read_euroc(DATA / "V102_groundtruth.csv")
    ref = fi.read_euroc_csv_trajectory(str(DATA / "V102_groundtruth.csv"))
    np.testing.assert_allclose(ours.timestamps, ref.timestamps, rtol=0, atol=1e-6)
    np.testing.assert_allclose(ours.poses, np.array(ref.poses_se3), atol=1e-12)
    # The first stamp, 1403715524907143168 ns, split exactly into seconds.
    assert ours.timestamps[0] == 1403715524 + 0.907143168


def test_read_euroc_quaternion_is_w_first(tmp_path):
    # 90 deg about +z: (w, x, y, z) = (cos 45, 0, 0, sin 45).
    c = np.sqrt(0.5)
    path = tmp_path / "data.csv"
    path.write_text(
        "#timestamp [ns], p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z []\n"
        f"1000000000, 1.0, 2.0, 3.0, {c}, 0.0, 0.0, {c}, 0.1, 0.2\n"
        f"1500000000, 1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0\n"
    )
    traj = read_euroc(path)
    np.testing.assert_array_equal(traj.timestamps, [1.0, 1.5])
    np.testing.assert_allclose(traj.rotations[0], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_array_equal(traj.positions[0], [1.0, 2.0, 3.0])


def test_tum_round_trip_and_nonfinite(tmp_path):
    traj = random_trajectory(12, seed=3, t0=1305031102.16)
    write_tum(tmp_path / "a.txt", traj)
    back = read_tum(tmp_path / "a.txt")
    np.testing.assert_array_equal(back.timestamps, traj.timestamps)
    np.testing.assert_allclose(back.poses, traj.poses, atol=1e-14)
    lines = (tmp_path / "a.txt").read_text().splitlines()
    lines[4] = "1305031102.5 nan 0 0 0 0 0 1"
    (tmp_path / "b.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(TrajectoryFormatError, match=r"b\.txt:5: NaN"):
        read_tum(tmp_path / "b.txt")
    assert len(read_tum(tmp_path / "b.txt", nonfinite="drop")) == 11


def test_tum_errors_name_the_line(tmp_path):
    path = tmp_path / "bad.txt"
    path.write_text("# header\n0 0 0 0 0 0 0 1\n1 0 0 0 0 0 1\n")
    with pytest.raises(TrajectoryFormatError, match=r"bad\.txt:3: expected 8 values"):
        read_tum(path)
    path.write_text("0 0 0 0 0 0 0 0\n")
    with pytest.raises(TrajectoryFormatError, match="zero-length quaternion"):
        read_tum(path)
    with pytest.raises(OrbitFileNotFoundError):
        read_tum(tmp_path / "missing.txt")
    path.write_text("# nothing yet\n")
    assert len(read_tum(path)) == 0


def test_kitti_round_trip_timestamps_and_orthonormality(tmp_path):
    traj = random_trajectory(7, seed=5)
    write_kitti(tmp_path / "k.txt", traj)
    back = read_kitti(tmp_path / "k.txt")
    np.testing.assert_allclose(back.poses, traj.poses, atol=1e-15)
    np.testing.assert_array_equal(back.timestamps, np.arange(7.0))
    np.testing.assert_allclose(read_kitti(tmp_path / "k.txt", fps=30).timestamps, np.arange(7) / 30)
    sim = np.array(traj.poses)
    sim[:, :3, :3] *= 2.0  # a Sim(3) export
    np.savetxt(tmp_path / "s.txt", sim[:, :3, :].reshape(-1, 12))
    with pytest.raises(ConventionError, match="orthonormalize=True"):
        read_kitti(tmp_path / "s.txt")
    fixed = read_kitti(tmp_path / "s.txt", orthonormalize=True)
    np.testing.assert_allclose(fixed.rotations, traj.rotations, atol=1e-12)


def write_images_txt(path: Path, world_from_camera: np.ndarray, names: list[str], points: bool = True) -> None:
    q, t = quaternion_translation_from_pose(invert_pose(world_from_camera))
    q = quaternion_wxyz_from_xyzw(q)
    lines = ["# Image list with two lines of data per image:",
             "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME",
             "#   POINTS2D[] as (X, Y, POINT3D_ID)"]
    for k, (qk, tk, name) in enumerate(zip(q, t, names)):
        lines.append(" ".join(map(repr, [k + 1, *qk.tolist(), *tk.tolist(), 1])) + f" {name}")
        lines.append("10.5 20.5 -1 30.0 40.0 7" if (points and k % 2) else "")
    path.write_text("\n".join(lines) + "\n")


def test_read_colmap_images_inverts_and_numbers_frames(tmp_path):
    traj = random_trajectory(5, seed=7)
    names = ["frame_000010.png", "frame_000003.png", "frame_000004.png", "frame_000007.png", "frame_000001.png"]
    model = tmp_path / "clip" / "sparse" / "0"
    model.mkdir(parents=True)
    write_images_txt(model / "images.txt", traj.poses, names)
    read = read_colmap_images(tmp_path / "clip")  # finds sparse/0/images.txt
    order = np.argsort([10, 3, 4, 7, 1])
    np.testing.assert_array_equal(read.timestamps, [1, 3, 4, 7, 10])
    np.testing.assert_allclose(read.poses, traj.poses[order], atol=1e-12)
    with_fps = read_colmap_images(model / "images.txt", fps=10.0)
    np.testing.assert_allclose(with_fps.timestamps, [0.1, 0.3, 0.4, 0.7, 1.0])
    custom = read_colmap_images(model / "images.txt", frame_from_name=lambda n: 2 * int(n[6:12]))
    np.testing.assert_array_equal(custom.timestamps, [2, 6, 8, 14, 20])


def test_colmap_name_errors(tmp_path):
    traj = random_trajectory(2)
    write_images_txt(tmp_path / "images.txt", traj.poses, ["a.png", "b.png"], points=False)
    with pytest.raises(TrajectoryFormatError, match="frame_from_name"):
        read_colmap_images(tmp_path / "images.txt")
    write_images_txt(tmp_path / "images.txt", traj.poses, ["x/f1.png", "y/f1.png"])
    with pytest.raises(TrajectoryFormatError, match="two images map to frame 1"):
        read_colmap_images(tmp_path / "images.txt")
    assert frame_index_from_name("run3/img_0042.jpg") == 42
    (tmp_path / "empty_model").mkdir()
    with pytest.raises(OrbitFileNotFoundError, match="model_converter"):
        read_colmap_images(tmp_path / "empty_model")


def test_numpy_formats(tmp_path):
    traj = random_trajectory(6, seed=9)
    np.save(tmp_path / "p.npy", traj.poses)
    np.testing.assert_allclose(read_numpy(tmp_path / "p.npy").poses, traj.poses)
    np.save(tmp_path / "q.npy", traj.poses[:, :3, :])
    np.testing.assert_allclose(read_numpy(tmp_path / "q.npy", fps=2).poses, traj.poses)
    np.savez(tmp_path / "z.npz", poses=traj.poses, timestamps=traj.timestamps + 5)
    np.testing.assert_allclose(read_numpy(tmp_path / "z.npz").timestamps, traj.timestamps + 5)
    np.savez(tmp_path / "w.npz", other=traj.poses)
    with pytest.raises(TrajectoryFormatError, match="'poses'"):
        read_numpy(tmp_path / "w.npz")
    np.save(tmp_path / "bad.npy", np.zeros((3, 4)))
    with pytest.raises(TrajectoryFormatError, match="shape"):
        read_numpy(tmp_path / "bad.npy")
    nan = np.array(traj.poses)
    nan[2] = np.nan
    np.save(tmp_path / "nan.npy", nan)
    with pytest.raises(TrajectoryFormatError, match="NaN"):
        read_numpy(tmp_path / "nan.npy")
    dropped = read_numpy(tmp_path / "nan.npy", nonfinite="drop")
    np.testing.assert_array_equal(dropped.timestamps, [0, 1, 3, 4, 5])


def test_detect_format_read_trajectory_and_find_predictions(tmp_path):
    traj = random_trajectory(4)
    write_tum(tmp_path / "clip_a.txt", traj)
    write_kitti(tmp_path / "clip_b.txt", traj)
    np.save(tmp_path / "clip_c.npy", traj.poses)
    (tmp_path / "clip_d").mkdir()
    write_images_txt(tmp_path / "clip_d" / "images.txt", traj.poses, [f"{i}.jpg" for i in range(4)])
    (tmp_path / "notes.md").write_text("ignored")
    (tmp_path / "empty_folder").mkdir()
    assert [detect_format(tmp_path / n) for n in ("clip_a.txt", "clip_b.txt", "clip_c.npy", "clip_d")] == [
        "tum", "kitti", "npy", "colmap"]
    found = find_predictions(tmp_path)
    assert sorted(found) == ["clip_a", "clip_b", "clip_c", "clip_d"]
    for clip, path in found.items():
        np.testing.assert_allclose(read_trajectory(path).poses, traj.poses, atol=1e-12, err_msg=clip)
    np.testing.assert_allclose(read_trajectory(found["clip_b"], fps=10.0).timestamps, np.arange(4) / 10.0)
    np.testing.assert_array_equal(read_trajectory(found["clip_a"], fps=10.0).timestamps, traj.timestamps)
    with pytest.raises(InvalidInputError, match="unknown trajectory format"):
        read_trajectory(found["clip_a"], "bag")
    np.save(tmp_path / "clip_a.npy", traj.poses)
    with pytest.raises(TrajectoryFormatError, match="two predictions"):
        find_predictions(tmp_path)


# --------------------------------------------------------------------------- #
# Association
# --------------------------------------------------------------------------- #


def test_matching_time_indices_equals_evo_with_ties_and_duplicates():
    sync, _ = evo_modules()
    rng = np.random.default_rng(1)
    for trial in range(20):
        s2 = np.sort(np.round(rng.uniform(0, 2, size=60), 2))  # duplicates and exact ties
        s1 = np.sort(np.round(rng.uniform(-0.1, 2.1, size=50), 3))
        max_diff = [0.0, 0.005, 0.01, 0.05][trial % 4]
        ours = matching_time_indices(s1, s2, max_diff)
        ref = sync.matching_time_indices(s1, s2, max_diff)
        assert ours[0].tolist() == ref[0] and ours[1].tolist() == ref[1]


@needs_data
@pytest.mark.parametrize("gt_name, est_name", [
    ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt"),
    ("fr2_desk_groundtruth.txt", "fr2_desk_ORB_kf_mono.txt"),
    ("V102_groundtruth.csv", "V102.txt"),
])
def test_associate_equals_evo(gt_name, est_name):
    sync, fi = evo_modules()
    gt_ours = read_trajectory(DATA / gt_name)
    est_ours = read_tum(DATA / est_name)
    read_ref = fi.read_euroc_csv_trajectory if gt_name.endswith(".csv") else fi.read_tum_trajectory_file
    ref_gt, ref_est = sync.associate_trajectories(read_ref(str(DATA / gt_name)),
                                                  fi.read_tum_trajectory_file(str(DATA / est_name)))
    a, b = associate(gt_ours, est_ours)
    assert len(a) == len(b) == ref_gt.num_poses
    np.testing.assert_allclose(b.timestamps, ref_est.timestamps, atol=1e-6)
    np.testing.assert_allclose(a.poses, np.array(ref_gt.poses_se3), atol=1e-12)
    np.testing.assert_allclose(b.poses, np.array(ref_est.poses_se3), atol=1e-12)


def test_associate_errors_on_no_overlap():
    with pytest.raises(AssociationError, match="max_diff"):
        associate(random_trajectory(5), random_trajectory(5, t0=100.0))


def test_match_to_frames_fill_rule():
    frames = np.arange(10) / 30.0
    est_full = random_trajectory(10, seed=2, dt=1 / 30.0)
    keep = np.array([3, 4, 7, 9])  # frames 0-2 before the first estimate; 5, 6, 8 dropped
    est = est_full.subset(keep).with_timestamps(frames[keep] + 0.004)
    fm = match_to_frames(est, frames, max_diff=0.01)
    assert fm.n_estimated == 4 and fm.n_filled == 6 and fm.n_backfilled == 3
    np.testing.assert_array_equal(fm.estimated, np.isin(np.arange(10), keep))
    np.testing.assert_array_equal(fm.source, [0, 0, 0, 0, 1, 1, 1, 2, 2, 3])
    np.testing.assert_array_equal(fm.trajectory.poses, est.poses[fm.source])
    np.testing.assert_array_equal(fm.trajectory.timestamps, frames)


def test_match_to_frames_uses_each_estimate_once():
    frames = np.array([0.0, 1.0, 2.0])
    est = random_trajectory(1, t0=0.6)
    fm = match_to_frames(est, frames, max_diff=0.5)  # 0.6 s is within 0.5 s of frame 1 only
    assert fm.n_estimated == 1 and fm.estimated.tolist() == [False, True, False]
    fm = match_to_frames(est, frames, max_diff=1.0)  # near frames 0 and 1: the nearer (1) takes it
    assert fm.n_estimated == 1 and fm.estimated.tolist() == [False, True, False] and fm.n_backfilled == 1


def test_match_to_frames_without_overlap_or_estimate():
    frames = np.arange(5) / 30.0
    with pytest.raises(AssociationError, match="no pose within"):
        match_to_frames(random_trajectory(3, t0=50.0), frames)
    with pytest.raises(AssociationError):
        match_to_frames(Trajectory(np.zeros(0), np.zeros((0, 4, 4))), frames)


def test_quaternion_reader_normalises(tmp_path):
    (tmp_path / "t.txt").write_text("0 1 2 3 0 0 0 2\n1 1 2 3 0 0 2 2\n")
    traj = read_tum(tmp_path / "t.txt")
    np.testing.assert_allclose(traj.rotations[1], rotation_from_quaternion([0, 0, 1, 1]), atol=1e-15)


# --------------------------------------------------------------------------- #
# Rotation blocks that are no rotation; numbers in messages
# --------------------------------------------------------------------------- #


def _write_kitti_rows(path: Path, poses: np.ndarray) -> Path:
    np.savetxt(path, poses[:, :3, :].reshape(-1, 12))
    return path


@pytest.mark.parametrize("orthonormalize", [False, True])
def test_reflected_rotation_blocks_are_refused_naming_file_and_pose(tmp_path, orthonormalize):
    traj = random_trajectory(6, seed=11)
    mirrored = np.array(traj.poses)
    mirrored[3, :3, :3] = mirrored[3, :3, :3] @ np.diag([1.0, -1.0, 1.0])  # one flipped camera axis
    kitti = _write_kitti_rows(tmp_path / "mirror.txt", mirrored)
    np.save(tmp_path / "mirror.npy", mirrored)
    for path, read in ((kitti, read_kitti), (tmp_path / "mirror.npy", read_numpy)):
        with pytest.raises(ConventionError) as info:
            read(path, orthonormalize=orthonormalize)
        msg = str(info.value)
        assert path.name in msg and "pose 3" in msg and "reflection" in msg and "flipped axis" in msg
        assert "orbit_dataset.conventions" in msg  # the fix
    with pytest.raises(ConventionError, match="index 3 .*reflection"):
        Trajectory(traj.timestamps, mirrored)


def test_only_uniformly_scaled_rotation_blocks_are_projected(tmp_path):
    traj = random_trajectory(6, seed=12)
    stretched = np.array(traj.poses)
    stretched[2, :3, :3] = np.diag([1.5, 1.0, 1.0]) @ stretched[2, :3, :3]  # not a rotation at any scale
    for orthonormalize in (False, True):
        with pytest.raises(ConventionError, match=r"pose 2 is not a rotation: its singular values are \(1\.5, 1, 1\)"):
            read_kitti(_write_kitti_rows(tmp_path / "stretch.txt", stretched), orthonormalize=orthonormalize)
    scaled = np.array(traj.poses)
    scaled[:, :3, :3] *= 1.5  # a Sim(3) export: uniform scale, accepted on purpose when asked
    with pytest.raises(ConventionError, match="orthonormalize=True"):
        read_kitti(_write_kitti_rows(tmp_path / "scaled.txt", scaled))
    np.testing.assert_allclose(read_kitti(tmp_path / "scaled.txt", orthonormalize=True).rotations, traj.rotations,
                               atol=1e-12)
    rng = np.random.default_rng(0)
    noisy = np.array(traj.poses)
    noisy[:, :3, :3] += rng.normal(scale=1e-4, size=(6, 3, 3))  # numerical noise: still projected
    np.save(tmp_path / "noisy.npy", noisy)
    np.testing.assert_allclose(read_numpy(tmp_path / "noisy.npy", orthonormalize=True).rotations, traj.rotations,
                               atol=1e-3)


def test_messages_show_plain_numbers_not_numpy_reprs(tmp_path):
    poses = random_trajectory(3).poses
    with pytest.raises(InvalidInputError) as info:
        Trajectory(np.array([1305031128.690449, 1305031128.790449, 1305031128.590449]), poses)
    msg = str(info.value)
    assert "(1305031128.590449) comes after 1305031128.790449" in msg and "np.float64" not in msg
    with pytest.raises(InvalidInputError) as info:
        matching_time_indices([0.0], [0.0], max_diff=np.float64(-0.5))
    assert "got -0.5" in str(info.value) and "np." not in str(info.value)
    write_kitti(tmp_path / "k.txt", random_trajectory(3))
    with pytest.raises(InvalidInputError) as info:
        read_kitti(tmp_path / "k.txt", fps=np.float64(-30.0))
    assert "got -30.0" in str(info.value) and "np." not in str(info.value)
