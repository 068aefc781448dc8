"""orbit_dataset.load: builds what is missing, decodes frames lazily with PyAV, keeps frames, timestamps and
poses aligned; the frames and the loader's K and poses agree geometrically (epipolar and homography tests)."""

from __future__ import annotations

import sys

import cv2
import numpy as np
import pytest

import orbit_dataset
from orbit_dataset.dataset.frames import FrameDecoder, frame_indices
from orbit_dataset.dataset.rows import tag_filters
from orbit_dataset.errors import InvalidInputError, NotABuildError
from orbit_dataset.media.fingerprint import frame_fingerprint, reference_fingerprint
from orbit_dataset.media.video import VideoReader, VideoWriter
from orbit_dataset.release.model import Source
from orbit_dataset.synthetic import trajectory
from orbit_dataset.synthetic.spec import parse_synthetic_url
from orbit_dataset.synthetic.world import render_frame
from tests.support.tiny_release import make_release, synthetic_clip, synthetic_source, tiny, with_fingerprints


def _load(rel, root, work, **kw):
    return orbit_dataset.load(rel, root=root, source_cache=work / "cache", cache_dir=str(root.parent / "hf"), **kw)


@pytest.fixture(scope="module")
def loaded(tmp_path_factory):
    rel, work = tiny()
    root = tmp_path_factory.mktemp("load") / "orbit"
    ds = _load(rel, root, work, challenges=["crowd"], split="test")
    return rel, work, root, ds


def test_load_builds_missing_and_decodes_frames(loaded):
    rel, _, root, ds = loaded
    assert sorted(ds["clip_id"]) == ["a-crowd", "b-fluid"]  # crowd filter
    videos = sorted(p.stem for p in (root / "videos" / "tiny").iterdir() if not p.name.startswith("."))
    assert videos == ["a-crowd", "b-fluid"]  # nothing else built (hidden: their frame records)
    row = ds[0]
    clip = rel.clip(row["clip_id"])
    frames = row["frames"]
    assert frames.dtype == np.uint8 and frames.shape == (clip.n_frames, clip.height, clip.width, 3)
    assert row["world_from_camera"].shape == (clip.n_frames, 4, 4) and row["world_from_camera"].dtype == np.float64
    np.testing.assert_array_equal(row["world_from_camera"], clip.world_from_camera())
    np.testing.assert_array_equal(row["frame_indices"], np.arange(clip.n_frames))
    prints = [reference_fingerprint(f) for f in frames]
    assert prints == list(clip.frame_fingerprints)  # exactly the frames the release describes
    assert "torch" not in sys.modules


def test_frame_range_and_stride_stay_aligned(loaded):
    rel, work, root, full = loaded
    part = _load(rel, root, work, challenges=["crowd"], frame_range=(2, 11), stride=3)
    a, b = full[0], part[0]
    assert b["clip_id"] == a["clip_id"]
    np.testing.assert_array_equal(b["frame_indices"], [2, 5, 8])
    np.testing.assert_array_equal(b["frames"], a["frames"][[2, 5, 8]])
    np.testing.assert_array_equal(b["timestamps"], a["timestamps"][[2, 5, 8]])
    np.testing.assert_array_equal(b["source_times"], a["source_times"][[2, 5, 8]])
    np.testing.assert_array_equal(b["world_from_camera"], a["world_from_camera"][[2, 5, 8]])
    poses_only = _load(rel, root, work, challenges=["crowd"], decode=False, frame_range=slice(-2, None))[0]
    assert "frames" not in poses_only and len(poses_only["timestamps"]) == 2
    splits = _load(rel, root, work, challenges=["crowd"], split=None, stride=4)  # DatasetDict, same transform
    assert list(splits) == ["test"] and splits["test"][0]["frames"].shape[0] == 3


def test_load_without_build_and_argument_errors(loaded, tmp_path):
    rel, work, root, _ = loaded
    with pytest.raises(NotABuildError, match="not built"):
        _load(rel, root, work, clip_ids=["a-plain"], build=False)
    with pytest.raises(InvalidInputError):
        FrameDecoder(root, stride=0)
    with pytest.raises(InvalidInputError):
        frame_indices(10, (1, 2, 3))
    assert list(frame_indices(10, slice(None, None), 4)) == [0, 4, 8]
    assert tag_filters(["fluid", "crowd"], split="test") == [[("tag_crowd", "==", True), ("split", "==", "test")],
                                                             [("tag_fluid", "==", True), ("split", "==", "test")]]
    assert tag_filters() is None


def test_orbit_dataset_load_is_the_documented_function():
    import inspect
    import pydoc
    import subprocess

    from orbit_dataset.dataset import loading

    assert orbit_dataset.load is loading.load
    assert "root" in inspect.signature(orbit_dataset.load).parameters
    text = pydoc.render_doc(orbit_dataset.load, renderer=pydoc.plaintext)  # what help() shows
    assert "frame_range=None" in text and "Build what is missing" in text and "*args" not in text
    assert "load" in dir(orbit_dataset)
    # still lazy: importing the package does not import the loader
    code = "import sys, orbit_dataset; assert 'orbit_dataset.dataset.loading' not in sys.modules; orbit_dataset.load"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_load_shows_build_progress_on_stderr_only_when_it_builds(tmp_path, capsys):
    rel, work = tiny()
    root = tmp_path / "orbit"
    ds = _load(rel, root, work, clip_ids=["b-fluid"], decode=False)
    cap = capsys.readouterr()
    assert cap.out == ""  # library code prints nothing on stdout
    assert "[1/1] clip b-fluid: rendered" in cap.err  # stderr is no terminal here: plain lines
    assert ds["clip_id"] == ["b-fluid"]
    _load(rel, root, work, clip_ids=["b-fluid"], decode=False)
    assert "orbit build:" not in capsys.readouterr().err  # nothing to build: silent
    _load(rel, tmp_path / "quiet", work, clip_ids=["b-fluid"], decode=False, progress=None)
    assert "orbit build:" not in capsys.readouterr().err


# --------------------------------------------------------------------------- geometry of what the loader returns


def _sift_matches(a, b, ratio=0.75):
    sift = cv2.SIFT_create(nfeatures=4000)
    ka, da = sift.detectAndCompute(cv2.cvtColor(a, cv2.COLOR_RGB2GRAY), None)
    kb, db = sift.detectAndCompute(cv2.cvtColor(b, cv2.COLOR_RGB2GRAY), None)
    pairs = cv2.BFMatcher().knnMatch(da, db, k=2)
    good = [m for m, n in (p for p in pairs if len(p) == 2) if m.distance < ratio * n.distance]
    return (np.float64([ka[m.queryIdx].pt for m in good]), np.float64([kb[m.trainIdx].pt for m in good]))


def _h(x):
    return np.concatenate([x, np.ones((len(x), 1))], axis=1)


def _skew(t):
    return np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])


def test_static_scene_matches_satisfy_the_epipolar_constraint(tmp_path):
    url = "synthetic://static?seed=21&w=1024&h=512&fps=30&frames=16&tags=none"
    src = synthetic_source("static", url)
    clip = synthetic_clip("walk", src, range(0, 16), 5, mode="original", noise="none", hfov_deg=90.0,
                          frame_format="16:9-landscape")
    rel = with_fingerprints(make_release("geo", [src], [clip]), tmp_path / "author", tmp_path / "cache")
    row = orbit_dataset.load(rel, root=tmp_path / "orbit", source_cache=tmp_path / "cache",
                             cache_dir=str(tmp_path / "hf"))[0]
    K, poses, frames = row["K"], row["world_from_camera"], row["frames"]
    # OpenCV pixel coordinates have pixel centres at integers, as the loader's K
    Kinv = np.linalg.inv(K)
    for i, j in ((0, 8), (0, 15), (5, 15)):
        cam_j_from_i = np.linalg.inv(poses[j]) @ poses[i]
        R, t = cam_j_from_i[:3, :3], cam_j_from_i[:3, 3]
        assert np.linalg.norm(t) > 0.2  # a real baseline (walking 1.4 m/s)
        F = Kinv.T @ _skew(t) @ R @ Kinv
        xi, xj = _sift_matches(frames[i], frames[j])
        assert len(xi) > 60
        Fx, Ftx = _h(xi) @ F.T, _h(xj) @ F
        num = np.sum(_h(xj) * Fx, axis=1) ** 2
        sampson = np.sqrt(num / (Fx[:, 0] ** 2 + Fx[:, 1] ** 2 + Ftx[:, 0] ** 2 + Ftx[:, 1] ** 2))
        assert np.median(sampson) < 0.5, (i, j, np.median(sampson))
        # a wrong pose (inverted direction of travel) does not satisfy it
        F_bad = Kinv.T @ _skew(-t + np.array([0.3, 0, 0])) @ R.T @ Kinv
        Fb = _h(xi) @ F_bad.T
        bad = np.abs(np.sum(_h(xj) * Fb, axis=1)) / np.hypot(Fb[:, 0], Fb[:, 1])
        assert np.median(bad) > 2.0


def test_rotation_only_clip_satisfies_the_homography(tmp_path):
    world = parse_synthetic_url("synthetic://still?seed=8&w=1024&h=512&fps=30&frames=1&tags=none")
    pano = render_frame(world, 0)
    video = tmp_path / "still.mp4"
    with VideoWriter(video, 1024, 512, 30, crf=10, gop=10) as w:
        for _ in range(16):
            w.write_rgb(pano)
    with VideoReader(video) as r:
        decoded = next(r.frames()).data
    src = Source(id="still", url=video.as_uri(), license="CC0-1.0", attribution="synthetic", projection="equirectangular",
                 width=1024, height=512, fps=30.0, duration_s=16 / 30, fingerprint_times=(0.0,),
                 fingerprints=(frame_fingerprint(decoded),))
    base = synthetic_clip("spin", synthetic_source("tmp", "synthetic://x?seed=8&w=64&h=32&fps=30&frames=16&tags=none",
                                                   n_prints=1),
                          range(16), 9, mode="orbit", noise="none", hfov_deg=80.0, frame_format="16:9-landscape")
    pose0 = trajectory(world)[1][0]
    import dataclasses

    clip = dataclasses.replace(base, source_id="still", world_from_rig=np.repeat(pose0[None], 16, axis=0))
    rel = with_fingerprints(make_release("rot", [src], [clip]), tmp_path / "author", tmp_path / "cache")
    row = orbit_dataset.load(rel, root=tmp_path / "orbit", source_cache=tmp_path / "cache",
                             cache_dir=str(tmp_path / "hf"))[0]
    K, poses, frames = row["K"], row["world_from_camera"], row["frames"]
    np.testing.assert_allclose(poses[:, :3, 3], np.repeat(pose0[None, :3, 3], 16, axis=0))  # no translation
    for i, j in ((0, 6), (0, 15)):
        R_ji = poses[j][:3, :3].T @ poses[i][:3, :3]
        assert np.degrees(np.arccos((np.trace(R_ji) - 1) / 2)) > 3
        H = K @ R_ji @ np.linalg.inv(K)
        xi, xj = _sift_matches(frames[i], frames[j])
        assert len(xi) > 60
        p = _h(xi) @ H.T
        err = np.linalg.norm(p[:, :2] / p[:, 2:] - xj, axis=1)
        assert np.median(err) < 0.5, (i, j, np.median(err))


def test_load_without_build_needs_no_builder_and_names_a_damaged_clip(loaded, tmp_path, monkeypatch):
    import shutil

    from orbit_dataset.dataset import loading
    from orbit_dataset.errors import DamagedClipError

    rel, work, root, _ = loaded

    def no_builder():
        raise AssertionError("load(build=False) looked the builder up")

    monkeypatch.setattr(loading, "builder", no_builder)
    copy = tmp_path / "orbit"
    shutil.copytree(root, copy)
    ds = _load(rel, copy, work, challenges=["crowd"], build=False, decode=False)
    assert sorted(ds["clip_id"]) == ["a-crowd", "b-fluid"]
    video = copy / "videos" / "tiny" / "a-crowd.mp4"
    video.write_bytes(video.read_bytes()[: video.stat().st_size // 2])
    with pytest.raises(DamagedClipError) as err:
        _load(rel, copy, work, challenges=["crowd"], build=False, decode=False)
    assert err.value.clip_ids == ("a-crowd",) and isinstance(err.value, NotABuildError)
    with pytest.raises(NotABuildError) as err:  # a clip never built is not called damaged
        _load(rel, copy, work, clip_ids=["a-plain"], build=False, decode=False)
    assert not isinstance(err.value, DamagedClipError)
