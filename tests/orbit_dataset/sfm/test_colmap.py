"""orbit_dataset.sfm against the exact ground truth of the synthetic 360° world.

Perspective views are cut from equirect frames (sfm_synthetic_views), so every pose and rig
extrinsic is known exactly; the checks compare SfM's output with that ground truth, never with
itself ("it mapped").
"""

from __future__ import annotations

import time

import cv2
import numpy as np
import pycolmap
import pytest

import tests.support.sfm_views as sv
from orbit_dataset.errors import InvalidInputError, OrbitError
from orbit_dataset.sfm import (
    CameraSpec,
    RigSpec,
    SfmError,
    SfmOptions,
    mean_reprojection_error,
    reconstruct,
    register_frames,
)

SIZE = 256
K90 = sv.intrinsics(SIZE, 90.0)
#: Single-camera sequence: every 2nd frame of the 6 fps world (~0.47 m apart), even ones are keyframes.
SINGLE_FRAMES = list(range(0, 40, 2))
KEYFRAMES = [sv.frame_name(i) for i in SINGLE_FRAMES[0::2]]
HELD_OUT = [sv.frame_name(i) for i in SINGLE_FRAMES[1::2]]
#: Rig sequence: 4 faces at yaw 0/90/180/270 with a 100° FOV, every 3rd frame.
RIG_FOV = 100.0
RIG_SIZE = 224
RIG_YAWS = {"front": 0.0, "right": 90.0, "back": 180.0, "left": 270.0}
RIG_FRAMES = list(range(0, 27, 3))
RIG_OPTIONS = SfmOptions(max_num_features=1024, sequential_overlap=3, num_threads=-1)
TIMINGS: dict = {}


def _gt_cam(names, yaw=0.0):
    G = sv.ground_truth()
    return {sv.frame_name(i): G[i] @ sv.rig_from_view(yaw) for i in range(len(G)) if sv.frame_name(i) in names}


@pytest.fixture(scope="module")
def single_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("single") / "images"
    sv.write_views(d, SINGLE_FRAMES, 0.0, K90, SIZE)
    return d


@pytest.fixture(scope="module")
def fixed_run(single_dir, tmp_path_factory):
    stages = []
    t = time.perf_counter()
    res = reconstruct(single_dir, CameraSpec(SIZE, SIZE, K90, fixed=True), work_dir=tmp_path_factory.mktemp("w1"),
                      options=SfmOptions(), frames=KEYFRAMES, progress=lambda *a: stages.append(a))
    TIMINGS["single_fixed"] = (time.perf_counter() - t, res.timings)
    return res, stages


def test_single_camera_known_K_matches_ground_truth(fixed_run):
    res, stages = fixed_run
    model = res.best
    assert model.image_names == KEYFRAMES
    err = sv.pose_errors(model.world_from_camera, _gt_cam(KEYFRAMES))
    TIMINGS["single_fixed_err"] = err
    assert err["n"] == len(KEYFRAMES)
    assert err["rre_deg"] < 0.1
    assert err["ate_frac"] < 0.02
    assert err["abs_rot_deg"] < 0.3
    # The intrinsics read back from the written model are exactly the given ones (COLMAP centre +0.5).
    rec = pycolmap.Reconstruction(str(model.path))
    (camera,) = rec.cameras.values()
    assert camera.model.name == "PINHOLE"
    with pycolmap.Database.open(str(res.database_path)) as db:  # the prior is a database field
        assert db.read_camera(camera.camera_id).has_prior_focal_length
    np.testing.assert_allclose(camera.params, [K90[0, 0], K90[1, 1], K90[0, 2] + 0.5, K90[1, 2] + 0.5], rtol=0,
                               atol=1e-9)
    np.testing.assert_allclose(model.intrinsics["camera"]["K"], K90, atol=1e-9)
    # Progress went through the callback, stage by stage, and ended complete.
    assert [s for s, *_ in stages if s not in ("map",)][:2] == ["extract", "extract"]
    assert stages[-1][0] == "write" and stages[-1][1] == stages[-1][2]
    assert ("map", len(KEYFRAMES), len(KEYFRAMES)) in stages
    assert (model.path / "images.bin").is_file() and res.database_path.is_file()
    assert res.options["options"]["pycolmap_version"] == pycolmap.__version__
    assert res.options["mapper_options"]["ba_refine_focal_length"] is False


def test_estimated_intrinsics_are_refined(single_dir, tmp_path):
    # Exhaustive matching, as the paper's COLMAP estimates intrinsics. (Sequential matching with
    # pycolmap's quadratic overlap initialises this 10-frame walk, at seed 0 only of seeds 0-4, from a
    # pair with a wrong focal and keeps a 2-image model: estimated intrinsics are seed-sensitive.)
    res = reconstruct(single_dir, CameraSpec(SIZE, SIZE, None, model="SIMPLE_RADIAL"), work_dir=tmp_path,
                      options=SfmOptions(matcher="exhaustive"), frames=KEYFRAMES)
    model = res.best
    rec = pycolmap.Reconstruction(str(model.path))
    (camera,) = rec.cameras.values()
    assert camera.model.name == "SIMPLE_RADIAL"
    with pycolmap.Database.open(str(res.database_path)) as db:
        assert not db.read_camera(camera.camera_id).has_prior_focal_length
    f = camera.params[0]
    # Estimated: not COLMAP's initial guess (1.2 * 256 = 307 px) and not bit-equal to the truth,
    # but within 3% of the true 128 px.
    assert f != pytest.approx(1.2 * SIZE, rel=0.05)
    assert f != K90[0, 0]
    assert f == pytest.approx(K90[0, 0], rel=0.03)
    err = sv.pose_errors(model.world_from_camera, _gt_cam(KEYFRAMES))
    assert err["rre_deg"] < 0.2 and err["ate_frac"] < 0.03
    TIMINGS["single_estimated"] = (res.timings, float(f), err)


def test_seeded_single_thread_runs_are_identical(fixed_run, single_dir, tmp_path):
    res1, _ = fixed_run
    res2 = reconstruct(single_dir, CameraSpec(SIZE, SIZE, K90, fixed=True), work_dir=tmp_path,
                       options=SfmOptions(), frames=KEYFRAMES)
    a, b = res1.best.world_from_camera, res2.best.world_from_camera
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])
    assert res1.best.num_points3D == res2.best.num_points3D
    assert res1.best.mean_reprojection_error == res2.best.mean_reprojection_error


def test_register_held_out_frames(fixed_run, single_dir):
    res, _ = fixed_run
    gt = _gt_cam(KEYFRAMES + HELD_OUT)
    err = sv.pose_errors(res.best.world_from_camera, gt)
    out = register_frames(res.best.path, res.database_path, res.image_dir, HELD_OUT)
    assert list(out) == HELD_OUT
    pos_err, rot_err = [], []
    for name, rf in out.items():
        assert rf.pose is not None, name
        assert rf.num_inliers >= 30 and rf.num_inliers <= rf.num_correspondences
        pos = err["scale"] * err["R"] @ rf.pose[:3, 3] + err["t"]
        pos_err.append(np.linalg.norm(pos - gt[name][:3, 3]))
        rot_err.append(sv.rotation_angle_deg(gt[name][:3, :3].T @ err["R_rot"] @ rf.pose[:3, :3]))
    extent = np.ptp(np.stack([gt[n][:3, 3] for n in gt]), axis=0).max()
    TIMINGS["register_single"] = (float(np.max(pos_err)), float(np.max(rot_err)), float(extent))
    assert max(pos_err) < 0.01 * extent  # < 1% of the path (~9 m): a few cm
    assert max(rot_err) < 0.3
    # The model was not modified by registration.
    assert pycolmap.Reconstruction(str(res.best.path)).num_reg_images() == len(KEYFRAMES)


def test_mean_reprojection_error_recomputed_from_disk(fixed_run):
    res, _ = fixed_run
    model = res.best
    assert mean_reprojection_error(model.path) == pytest.approx(model.mean_reprojection_error, rel=1e-12)
    assert 0 < model.mean_reprojection_error < 1.0
    # Independent cross-check: COLMAP's own mean (per-point averages) is of the same size.
    colmap_mean = pycolmap.Reconstruction(str(model.path)).compute_mean_reprojection_error()
    assert model.mean_reprojection_error == pytest.approx(colmap_mean, rel=0.25)
    per_image = model.reprojection_error_per_image
    assert sorted(per_image) == KEYFRAMES and all(0 < e < 1.0 for e in per_image.values())


def test_global_mapper_matches_ground_truth(single_dir, tmp_path):
    res = reconstruct(single_dir, CameraSpec(SIZE, SIZE, K90, fixed=True), work_dir=tmp_path,
                      options=SfmOptions(mapper="global"), frames=KEYFRAMES)
    err = sv.pose_errors(res.best.world_from_camera, _gt_cam(KEYFRAMES))
    TIMINGS["global"] = (res.timings, err)
    assert res.best.num_images == len(KEYFRAMES)
    assert err["rre_deg"] < 0.1 and err["ate_frac"] < 0.02 and err["abs_rot_deg"] < 0.3
    assert res.options["mapper_options"]["mapper"]["bundle_adjustment"]["refine_focal_length"] is False
    assert mean_reprojection_error(res.best.path) == pytest.approx(res.best.mean_reprojection_error, rel=1e-12)
    # every random choice of both mappers is seeded (pycolmap's -1 reseeds from the clock)
    unseeded = [k for k, v in _flat(res.options["mapper_options"]).items() if k.endswith("random_seed") and v == -1]
    assert not unseeded, unseeded
    res2 = reconstruct(single_dir, CameraSpec(SIZE, SIZE, K90, fixed=True), work_dir=tmp_path / "again",
                       options=SfmOptions(mapper="global"), frames=KEYFRAMES)
    for name, pose in res.best.world_from_camera.items():  # seeded, one thread: the same model
        np.testing.assert_array_equal(pose, res2.best.world_from_camera[name])


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        out.update(_flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
    return out


def test_disconnected_sequences_give_two_models_largest_first(tmp_path):
    """Right-side views of frames 0-12 and left-side views of frames 24-34 share nothing: two
    models. (Side views: a sideways baseline; forward-looking views of a short forward walk were a
    near-degenerate case whose accuracy depended on the texture's last bits.)"""
    d = tmp_path / "images"
    sv.write_views(d, range(0, 14, 2), 90.0, K90, SIZE)
    for p in d.iterdir():
        p.rename(d / ("a_" + p.name))
    sv.write_views(d, range(24, 36, 2), 270.0, K90, SIZE)
    # min_model_size 5: the two sequences (7 and 6 images) are smaller than pycolmap's default of 10
    res = reconstruct(d, CameraSpec(SIZE, SIZE, K90, fixed=True), work_dir=tmp_path / "work",
                      options=SfmOptions(matcher="exhaustive", min_model_size=5))
    # COLMAP may also keep a stray two-view model of re-used images; the two sequences come first
    assert [m.num_images for m in res.models][:2] == [7, 6]
    assert all(m.num_images <= 2 for m in res.models[2:])
    assert all(n.startswith("a_") for n in res.models[0].image_names)
    assert all(n.startswith("frame_") for n in res.models[1].image_names)
    assert [m.path.name for m in res.models] == [f"{i:02d}" for i in range(len(res.models))]
    for m in res.models[:2]:
        gt = _gt_cam([n.removeprefix("a_") for n in m.image_names], 270.0 if m.index else 90.0)
        err = sv.pose_errors({n.removeprefix("a_"): T for n, T in m.world_from_camera.items()}, gt)
        assert err["rre_deg"] < 0.1 and err["ate_frac"] < 0.02


def test_textureless_images_give_empty_result(tmp_path):
    d = tmp_path / "black"
    d.mkdir()
    for i in range(6):
        cv2.imwrite(str(d / f"{i:03d}.png"), np.zeros((64, 64, 3), np.uint8))
    res = reconstruct(d, CameraSpec(64, 64), work_dir=tmp_path / "work")
    assert res.models == []
    with pytest.raises(SfmError) as info:
        _ = res.best
    assert isinstance(info.value, OrbitError) and isinstance(info.value, RuntimeError)


def test_invalid_inputs_are_typed(tmp_path, single_dir):
    with pytest.raises(InvalidInputError):
        CameraSpec(SIZE, SIZE, None, fixed=True)
    with pytest.raises(InvalidInputError):
        CameraSpec(SIZE, SIZE, np.eye(2))
    with pytest.raises(InvalidInputError):
        SfmOptions(matcher="vocabtree")
    with pytest.raises(InvalidInputError):
        RigSpec([("a", np.diag([1.0, 1.0, -1.0, 1.0]))])  # a reflection
    with pytest.raises(FileNotFoundError):
        reconstruct(tmp_path / "missing", CameraSpec(SIZE, SIZE), work_dir=tmp_path / "w")
    with pytest.raises(InvalidInputError):  # image size disagrees with the spec
        reconstruct(single_dir, CameraSpec(SIZE + 2, SIZE), work_dir=tmp_path / "w", frames=KEYFRAMES[:3])


def test_camera_mask_keeps_features_out_of_its_black_pixels(single_dir, tmp_path):
    """CameraSpec.mask reaches COLMAP (camera_mask_path): with the left half black, no keypoint that
    COLMAP stored lies there; without it, plenty do. A mask of the wrong size is refused first."""
    mask = np.full((SIZE, SIZE), 255, np.uint8)
    mask[:, : SIZE // 2] = 0
    cv2.imwrite(str(tmp_path / "mask.png"), mask)
    frames = KEYFRAMES[:4]

    def keypoints(spec, work):
        res = reconstruct(single_dir, spec, work_dir=tmp_path / work, frames=frames, options=SfmOptions())
        with pycolmap.Database.open(str(res.database_path)) as db:
            return np.concatenate([db.read_keypoints(im.image_id)[:, :2] for im in db.read_all_images()])

    masked = keypoints(CameraSpec(SIZE, SIZE, K90, fixed=True, mask=tmp_path / "mask.png"), "masked")
    free = keypoints(CameraSpec(SIZE, SIZE, K90, fixed=True), "free")
    left = SIZE // 2  # COLMAP px (pixel centres at +0.5): column c spans [c, c + 1)
    assert len(masked) > 100 and masked[:, 0].min() >= left
    assert np.sum(free[:, 0] < left) > 100
    cv2.imwrite(str(tmp_path / "small.png"), mask[:100, :100])
    with pytest.raises(InvalidInputError, match="100x100"):
        reconstruct(single_dir, CameraSpec(SIZE, SIZE, K90, mask=tmp_path / "small.png"), work_dir=tmp_path / "w",
                    frames=frames)
    with pytest.raises(FileNotFoundError):
        reconstruct(single_dir, CameraSpec(SIZE, SIZE, K90, mask=tmp_path / "none.png"), work_dir=tmp_path / "w2",
                    frames=frames)


@pytest.fixture(scope="module")
def rig_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("rig") / "images"
    K = sv.intrinsics(RIG_SIZE, RIG_FOV)
    for name, yaw in RIG_YAWS.items():
        sv.write_views(d / name, RIG_FRAMES, yaw, K, RIG_SIZE)
    return d


def _rig(flip_right=False):
    return RigSpec([(n, sv.rig_from_view(-y if (flip_right and n == "right") else y)) for n, y in RIG_YAWS.items()])


def _camera_rotation_errors(model, rig_gt_err):
    """Per rig camera, median rotation error (deg) of its world_from_camera vs GT after alignment."""
    out = {}
    for folder, yaw in RIG_YAWS.items():
        gt = _gt_cam([sv.frame_name(i) for i in RIG_FRAMES], yaw)
        errs = [sv.rotation_angle_deg(gt[n][:3, :3].T @ rig_gt_err["R_rot"] @ model.world_from_camera[f"{folder}/{n}"][:3, :3])
                for n in gt if f"{folder}/{n}" in model.world_from_camera]
        out[folder] = float(np.median(errs)) if errs else float("nan")
    return out


@pytest.mark.slow
def test_rig_reconstruction_matches_ground_truth_and_a_flipped_rig_does_not(rig_dir, tmp_path):
    G = sv.ground_truth()
    gt_rig = {sv.frame_name(i): G[i] for i in RIG_FRAMES}
    cam = CameraSpec(RIG_SIZE, RIG_SIZE, sv.intrinsics(RIG_SIZE, RIG_FOV), fixed=True)
    keyframes = [sv.frame_name(i) for i in RIG_FRAMES if i not in (9, 21)]
    t = time.perf_counter()
    good = reconstruct(rig_dir, cam, rig=_rig(), work_dir=tmp_path / "good", options=RIG_OPTIONS, frames=keyframes)
    TIMINGS["rig_good"] = (time.perf_counter() - t, good.timings)
    model = good.best
    assert sorted(model.world_from_rig) == keyframes and model.num_images == 4 * len(keyframes)
    err = sv.pose_errors(model.world_from_rig, gt_rig)
    assert err["rre_deg"] < 0.1 and err["ate_frac"] < 0.01 and err["abs_rot_deg"] < 0.2
    cam_err = _camera_rotation_errors(model, err)
    assert max(cam_err.values()) < 0.3, cam_err
    # world_from_camera = world_from_rig @ rig_from_camera for every image.
    rig = _rig()
    for (folder, rig_from_cam) in rig.cameras:
        for n in keyframes:
            np.testing.assert_allclose(model.world_from_camera[f"{folder}/{n}"], model.world_from_rig[n] @ rig_from_cam,
                                       atol=1e-9)
    # Held-out frames: a generalized absolute pose over all four faces.
    out = register_frames(model.path, good.database_path, good.image_dir, ["frame_0009.png", "frame_0021.png"],
                          rig=rig, options=RIG_OPTIONS)
    reg_err = []
    for name, rf in out.items():
        assert rf.world_from_rig is not None and rf.num_inliers >= 30
        pos = err["scale"] * err["R"] @ rf.world_from_rig[:3, 3] + err["t"]
        reg_err.append((float(np.linalg.norm(pos - gt_rig[name][:3, 3])),
                        sv.rotation_angle_deg(gt_rig[name][:3, :3].T @ err["R_rot"] @ rf.world_from_rig[:3, :3])))
        assert reg_err[-1][0] < 0.05 and reg_err[-1][1] < 0.3, reg_err
    TIMINGS["rig_good_err"] = (err, cam_err, reg_err)

    # One face declared with its yaw sign flipped (right at -90° instead of +90°), kept rigid.
    t = time.perf_counter()
    bad = reconstruct(rig_dir, cam, rig=_rig(flip_right=True), work_dir=tmp_path / "bad", options=RIG_OPTIONS,
                      frames=keyframes)
    TIMINGS["rig_flipped"] = (time.perf_counter() - t, bad.timings)
    if bad.models:
        bmodel = bad.best
        berr = sv.pose_errors(bmodel.world_from_rig, gt_rig)
        bcam = _camera_rotation_errors(bmodel, berr)
        TIMINGS["rig_flipped_err"] = (berr, bcam)
        # The flipped face's cameras are off by ~180° against the exact GT...
        assert bcam["right"] >= 10 * max(cam_err["right"], 0.01)
        # ...and the mapper could not use its observations (its images carry almost no 3D points).
        def obs(m, folder):
            rec = pycolmap.Reconstruction(str(m.path))
            return sum(im.num_points3D for im in rec.images.values() if im.name.startswith(folder + "/"))
        assert obs(bmodel, "right") < 0.1 * obs(model, "right")
