"""Synthetic world API: frames, determinism, URL sources, video encoding, textures, speed."""

from __future__ import annotations

import hashlib
import time

import cv2
import numpy as np
import pytest

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.synthetic import world as world_module
from orbit_dataset.synthetic._rand import Stream
from orbit_dataset.synthetic.spec import SyntheticWorldSpec
from orbit_dataset.synthetic.textures import MipTexture, ground_tile, value_noise
from orbit_dataset.synthetic.video import render_video
from orbit_dataset.synthetic.world import (
    SyntheticWorld,
    get_world,
    iter_frames,
    render_frame,
    scene_points,
)

SMALL = SyntheticWorldSpec(name="small", seed=8, width=256, height=128, n_frames=12, tags=("crowd", "light"))


def _digest(frames) -> str:
    h = hashlib.sha256()
    for f in frames:
        h.update(f.tobytes())
    return h.hexdigest()


def test_frames_have_the_declared_format():
    frame = render_frame(SMALL, 3)
    assert frame.shape == (128, 256, 3) and frame.dtype == np.uint8 and frame.flags.c_contiguous
    frames = list(iter_frames(SMALL, 2, 5))
    assert len(frames) == 3
    np.testing.assert_array_equal(frames[1], frame)
    with pytest.raises(InvalidInputError, match=r"frame index must be an integer in \[0, 12\)"):
        render_frame(SMALL, 12)
    with pytest.raises(InvalidInputError, match="SyntheticWorldSpec"):
        render_frame(object(), 0)


def test_url_sources_render_the_same_frames():
    np.testing.assert_array_equal(render_frame(SMALL.to_url(), 4), render_frame(SMALL, 4))


def test_regenerated_world_is_byte_identical():
    """A fresh world (all caches dropped) renders the same bytes: deterministic from the spec."""
    first = _digest(iter_frames(SMALL))
    world_module._texture.cache_clear()
    get_world.cache_clear()
    fresh = SyntheticWorld(SMALL)
    assert _digest(fresh.render(i) for i in range(SMALL.n_frames)) == first
    assert np.array_equal(scene_points(SMALL), fresh.scene.markers)
    other = SyntheticWorldSpec(name="small", seed=9, width=256, height=128, n_frames=12, tags=("crowd", "light"))
    assert _digest(iter_frames(other)) != first


def test_bytes_do_not_depend_on_the_opencv_thread_count():
    spec = SyntheticWorldSpec(name="threads", seed=8, width=512, height=256, n_frames=4, tags=("fluid", "crowd"))
    world = get_world(spec)
    threads = cv2.getNumThreads()
    try:
        cv2.setNumThreads(1)
        one = world.render(2)
        cv2.setNumThreads(4)
        four = world.render(2)
    finally:
        cv2.setNumThreads(threads)
    np.testing.assert_array_equal(one, four)


def test_render_video_encodes_every_frame(tmp_path):
    import av
    spec = SyntheticWorldSpec(name="vid", seed=8, width=256, height=128, n_frames=8, fps=24)
    path = render_video(spec, tmp_path / "v.mp4", crf=20, gop=4)
    with av.open(path) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264"
        rate = float(stream.average_rate)
        decoded = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
    assert len(decoded) == 8 and decoded[0].shape == (128, 256, 3)
    assert rate == pytest.approx(24.0)
    err = np.abs(decoded[5].astype(int) - render_frame(spec, 5)).mean()
    assert err < 6.0  # lossy H.264 at crf 20
    again = render_video(spec, tmp_path / "w.mp4", crf=20, gop=4)
    assert open(path, "rb").read() == open(again, "rb").read()  # same spec, same file


def test_render_video_takes_a_writer_factory(tmp_path):
    written = []

    class Recorder:
        def __init__(self, path, width, height, fps, **kw):
            self.args = (path, width, height, fps, kw)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def write_rgb(self, frame):
            written.append(frame.copy())

    spec = SyntheticWorldSpec(name="rec", seed=1, width=64, height=32, n_frames=3)
    render_video(spec, tmp_path / "x.mp4", writer_factory=Recorder)
    assert len(written) == 3 and written[2].shape == (32, 64, 3)


def test_textures_tile_seamlessly_and_the_mip_layout_is_exact():
    tile = value_noise(Stream(0, "test/noise"), 64, 8)
    # Periodic: the wrap-around difference is as small as an interior neighbour difference.
    assert np.abs(tile[:, 0] - tile[:, -1]).max() <= 2.0 * np.abs(np.diff(tile, axis=1)).max()
    tex = MipTexture(ground_tile(0, 256), 0.05)
    scale, ox, oy = tex.level_offsets(np.arange(tex.n_levels))
    np.testing.assert_array_equal(scale, 0.5 ** np.arange(tex.n_levels))
    np.testing.assert_allclose(ox + 0.5, tex._ox)
    np.testing.assert_allclose(oy + 0.5, tex._oy)
    # Sampling level 0 at texel centres returns the texels; a large footprint returns the mean.
    s = (np.arange(16, dtype=np.float32) + 0.5) * np.float32(0.05)
    z = np.full(16, 0.5 * 0.05, np.float32)
    got = tex.sample(s, z, np.full(16, 1e-4, np.float32))
    np.testing.assert_allclose(got.T * 255, tex.atlas[2, 2:18].astype(np.float32), atol=0.6)
    # A huge footprint reads the coarsest levels: over the whole tile they average to the tile's mean.
    gu, gv = np.meshgrid(np.arange(64) + 0.5, np.arange(64) + 0.5)
    gu, gv = (gu.ravel() * 4 * 0.05).astype(np.float32), (gv.ravel() * 4 * 0.05).astype(np.float32)
    coarse = tex.sample(gu, gv, np.full(gu.shape, 1e3, np.float32))
    np.testing.assert_allclose(coarse.mean(axis=1) * 255, tex.atlas[2:258, 2:258].reshape(-1, 3).mean(0), atol=1.0)
    assert coarse.std(axis=1).max() * 255 < 0.5 * tex.atlas[2:258, 2:258].reshape(-1, 3).std(0).min()


def test_footprint_selects_blurrier_levels_far_away():
    tex = MipTexture(ground_tile(0, 256), 0.05)
    lod = tex.lod(np.array([0.01, 0.05, 0.1, 0.4, 100.0], np.float32))
    assert lod[0] == 0 and abs(lod[2] - 1) < 0.1 and abs(lod[3] - 3) < 0.1 and lod[-1] == pytest.approx(
        tex.n_levels - 1.001)
    assert np.all(np.diff(lod) >= 0)


def test_frame_time_at_1024x512():
    """The renderer's budget is about 60 ms a frame on one core; fail only on a gross regression."""
    spec = SyntheticWorldSpec(name="perf", seed=0, width=1024, height=512, n_frames=30, tags=("crowd",))
    world = get_world(spec)
    world.render(0)
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        times = []
        for i in (5, 15, 25):
            t0 = time.perf_counter()
            world.render(i)
            times.append(time.perf_counter() - t0)
    finally:
        cv2.setNumThreads(threads)
    assert min(times) < 0.4, f"{min(times) * 1e3:.0f} ms per 1024x512 frame"
