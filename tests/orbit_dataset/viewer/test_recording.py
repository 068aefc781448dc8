"""orbit_dataset.viewer.recording: the ``.rrd`` of ``orbit show``, read back with rerun's own API
(``rerun.chunk.RrdReader``, tests/support/rerun_read.py): the GT pose of every frame (float32:
within 1e-6 relative), the frustums textured with the clip's own frames, each prediction's
aligned poses and per-frame errors, the dropped frames; a 10,000-frame clip within 30 s."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest

from orbit_dataset.dataset.frames import decode_frames
from orbit_dataset.evaluation.report import evaluate_predictions
from orbit_dataset.evaluation.scoring import ClipMetrics
from orbit_dataset.viewer.recording import TEXTURE_WIDTH, write_clip_recording
from orbit_dataset.viewer.scene import ClipScene, PredictionTrack, clip_scene, frustum_indices
from tests.support.clip_videos import built_with_videos, clip_frame, write_clip_video
from tests.support.rerun_read import chunks, column, poses

F32 = 1e-6  # float32 round-off, relative


def close_f32(got, want):
    np.testing.assert_allclose(got, want, rtol=F32, atol=F32 * max(1.0, float(np.abs(want).max())))


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("rrd")
    rel, data, preds = built_with_videos(root)
    scene = clip_scene(data, "c0", [f"{m}={p}" for m, p in preds.items()], every=3)
    path = write_clip_recording(scene, root / "c0.rrd")
    report = evaluate_predictions(rel, preds, data_dir=data, keep_trajectories=True)
    return scene, chunks(path), report, path


def test_every_frame_holds_its_ground_truth_pose(recorded):
    scene, found, _, path = recorded
    frames, got = poses(found, "/world/camera")
    assert frames == list(range(30))
    close_f32(got, scene.world_from_camera)
    _, strips = column(found, "/world/ground_truth/path", "LineStrips3D:strips")
    close_f32(np.asarray(strips[0][0]), scene.world_from_camera[:, :3, 3])
    assert not list(path.parent.glob(".*partial"))  # written atomically


def test_frustums_every_k_frames_carry_the_clips_frames(recorded):
    scene, found, _, _ = recorded
    want = [f"/world/ground_truth/frustums/f{i:06d}" for i in range(0, 30, 3)]
    assert sorted(e for e in found if e.startswith("/world/ground_truth/frustums/")) == sorted(
        want + [f"{e}/image" for e in want])
    for i, entity in zip(range(0, 30, 3), want):
        _, pose = poses(found, entity)
        close_f32(pose[0], scene.world_from_camera[i])
        _, blobs = column(found, f"{entity}/image", "EncodedImage:blob")
        # the texture's camera: the clip's K at the texture's size (the stand-in videos are 96 px wide)
        _, k_tex = column(found, f"{entity}/image", "Pinhole:image_from_camera")
        _, res = column(found, f"{entity}/image", "Pinhole:resolution")
        s = 96 / scene.width
        want = np.array(scene.K, dtype=float)
        want[:2, :2] *= s
        want[:2, 2] = s * (want[:2, 2] + 0.5) - 0.5
        close_f32(np.asarray(k_tex[0][0]).reshape(3, 3).T, want)
        assert list(res[0][0]) == [96, 64]
        img = cv2.cvtColor(cv2.imdecode(np.frombuffer(bytes(blobs[0][0]), np.uint8), cv2.IMREAD_COLOR),
                           cv2.COLOR_BGR2RGB)
        assert img.shape == (64, 96, 3) and TEXTURE_WIDTH >= 96  # small frames are not enlarged
        own = clip_frame(i, 30, hue=0)  # c0 is the first clip of real_videos
        other = clip_frame(29 - i, 30, hue=0)
        assert np.abs(img.astype(int) - own).mean() < 8
        assert np.abs(img.astype(int) - other).mean() > np.abs(img.astype(int) - own).mean()
    _, k = column(found, "/world/camera", "Pinhole:image_from_camera")
    close_f32(np.asarray(k[0][0]).reshape(3, 3).T, scene.K)
    frames, blobs = column(found, "/world/camera", "EncodedImage:blob")
    assert frames == list(range(0, 30, 3))  # the timeline shows the frame beside the moving camera


def test_predictions_hold_the_aligned_poses_errors_and_dropped_frames(recorded):
    scene, found, report, _ = recorded
    kept = report.trajectories["c0"].estimates
    for t in scene.predictions:
        frames, got = poses(found, f"/world/predictions/{t.name}/camera")
        assert frames == list(range(30))
        close_f32(got, t.poses)
        close_f32(got[:, :3, 3], kept[t.name])  # what orbit eval aligned
        _, err = column(found, f"/errors/{t.name}", "Scalars:scalars")
        close_f32(np.ravel(err), t.errors)
        _, labels = column(found, f"/world/predictions/{t.name}/path", "LineStrips3D:labels")
        assert labels[0][0].startswith(f"{t.name}: {'ok' if not t.failed else 'failed'}")
    _, dropped = column(found, "/world/predictions/partial/unregistered", "Points3D:positions")
    partial = next(t for t in scene.predictions if t.name == "partial")
    close_f32(np.asarray(dropped[0]), partial.poses[5:10, :3, 3])
    assert "/world/predictions/good/unregistered" not in found
    _, text = column(found, "/summary", "TextDocument:text")
    for t in scene.predictions:
        assert f"| {t.name} | {t.verdict()} |" in text[0][0]


def test_a_failed_or_missing_prediction_is_marked(tmp_path, recorded):
    scene, _, _, _ = recorded
    missing = PredictionTrack("absent", "/nowhere", "no_prediction",
                              ClipMetrics("c0", "absent", False, reasons=("no_prediction",)), np.arange(30))
    s2 = ClipScene(scene.clip_id, scene.release, scene.fps, scene.timestamps, scene.world_from_camera, scene.K,
                   scene.width, scene.height, frustums=frustum_indices(30, 10), predictions=[missing],
                   frames_missing="not built")
    found = chunks(write_clip_recording(s2, tmp_path / "x.rrd"))
    _, text = column(found, "/world/predictions/absent", "TextDocument:text")
    assert "failed (no_prediction)" in text[0][0]
    _, summary = column(found, "/summary", "TextDocument:text")
    assert "No frames" in summary[0][0] and "not built" in summary[0][0]
    assert not any(e.endswith("/camera") and "absent" in e for e in found)


def test_a_10000_frame_clip_is_written_within_30_seconds_with_at_most_500_frustums(tmp_path):
    n, fps = 10_000, 30.0
    video = write_clip_video(tmp_path / "long.mp4", n, fps, width=64, height=48)
    t = np.arange(n) / fps
    gt = np.tile(np.eye(4), (n, 1, 1))
    gt[:, 0, 3], gt[:, 2, 3] = np.cos(t / 20) * 50, np.sin(t / 20) * 50
    c, s = np.cos(t / 20), np.sin(t / 20)
    gt[:, 0, 0], gt[:, 0, 2], gt[:, 2, 0], gt[:, 2, 2] = c, s, -s, c
    est = gt.copy()
    est[:, :3, 3] += 0.01
    errors = np.full(n, 0.01)
    metrics = ClipMetrics("long", "m", True, ate=0.01, failed=False, reasons=(), n_frames=n, n_estimated=n)
    K = np.array([[40.0, 0, 31.5], [0, 40.0, 23.5], [0, 0, 1]])
    start = time.perf_counter()
    scene = ClipScene("long", "bench", fps, t, gt, K, 64, 48, frustums=frustum_indices(n),
                      frames=lambda idx: decode_frames(video, np.asarray(idx) / fps, fps),
                      predictions=[PredictionTrack("m", "-", "scored", metrics, np.arange(n), poses=est,
                                                   estimated=np.ones(n, bool), errors=errors, scale=1.0)])
    path = write_clip_recording(scene, tmp_path / "long.rrd")
    elapsed = time.perf_counter() - start
    assert elapsed <= 30, elapsed
    found = chunks(path)
    assert len([e for e in found if e.startswith("/world/ground_truth/frustums/") and not e.endswith("/image")]) == 500
    frames, got = poses(found, "/world/camera")
    assert frames == list(range(n))  # every pose kept: only the drawing is decimated
    close_f32(got, gt)


def test_a_downscaled_texture_keeps_the_cameras_field_of_view(tmp_path):
    n = 4
    gt = np.tile(np.eye(4), (n, 1, 1))
    gt[:, 0, 3] = np.arange(n)
    K = np.array([[300.0, 0, 319.5], [0, 300.0, 179.5], [0, 0, 1]])
    frames = lambda idx: np.zeros((len(idx), 360, 640, 3), np.uint8) + 128  # noqa: E731
    scene = ClipScene("big", "t", 30.0, np.arange(n) / 30, gt, K, 640, 360, frames=frames, frustums=np.arange(n))
    found = chunks(write_clip_recording(scene, tmp_path / "big.rrd"))
    _, k = column(found, "/world/ground_truth/frustums/f000000/image", "Pinhole:image_from_camera")
    _, res = column(found, "/world/ground_truth/frustums/f000000/image", "Pinhole:resolution")
    k = np.asarray(k[0][0]).reshape(3, 3).T
    w, h = res[0][0]
    assert (w, h) == (TEXTURE_WIDTH, 108)
    # the same rays: the texture's corner pixel centres map to the frame's (pixel centres at integers)
    for u, v in [(0, 0), (w - 1, h - 1), ((w - 1) / 2, (h - 1) / 2)]:
        ray = np.linalg.solve(k, [u, v, 1.0])
        x, y, _ = K @ ray
        assert x == pytest.approx((u + 0.5) * 640 / w - 0.5, abs=1e-3)
        assert y == pytest.approx((v + 0.5) * 360 / h - 0.5, abs=1e-3)
