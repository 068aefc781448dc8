"""A wrong direct download is stopped while it arrives; a size that is not the release's is refused
before any decoding; the release's optional ``size_bytes`` column."""

from __future__ import annotations

import dataclasses
import os

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest

from orbit_builder.sources.cache import download_path
from orbit_builder.sources.early import EarlyCheck, mp4_layout
from orbit_builder.sources.fetch import acquire_source
from orbit_builder.sources.http import HttpOptions, download_http
from orbit_dataset.errors import FieldValueError, SourceMismatchError
from orbit_dataset.media.fingerprint import frame_fingerprint
from orbit_dataset.media.video import VideoReader, VideoWriter
from orbit_dataset.release import load_release
from orbit_dataset.release.io import write_release
from orbit_dataset.release.model import Source
from tests.support.loopback import LoopbackServer
from tests.support.mp4_faststart import faststart
from tests.support.paths import shared_file
from tests.support.tiny_release import tiny

FPS, W, H, N = 30, 256, 128, 300  # 10 s; the panorama turns 2 px (2.8 deg) per frame
TIMES = (1.0, 5.0, 9.0)
OPTS = HttpOptions(retries=0, progress_every=1 << 30)


def _video(path, image_name):
    pano = cv2.resize(cv2.imread(str(shared_file("real360", image_name)))[:, :, ::-1], (W, H),
                      interpolation=cv2.INTER_AREA)
    with VideoWriter(path, W, H, FPS, crf=12, gop=30) as w:
        for i in range(N):
            w.write_rgb(np.ascontiguousarray(np.roll(pano, 2 * i, axis=1)))
    return path


@pytest.fixture(scope="module")
def media(tmp_path_factory):
    d = tmp_path_factory.mktemp("early")
    right = _video(d / "right-trailing.mp4", "openmvg_SponzaLion000.jpg")
    wrong = _video(d / "wrong-trailing.mp4", "pannellum_examplepano.jpg")
    with VideoReader(right) as r:
        prints = tuple(frame_fingerprint(f.data) for f in r.frames_at(TIMES, tolerance=0.5 / FPS, format="rgb24"))
    source = Source(id="s0", url="https://example.invalid/s0.mp4", license="CC-BY-4.0", attribution="test",
                    projection="equirectangular", width=W, height=H, fps=FPS, duration_s=N / FPS,
                    fingerprint_times=TIMES, fingerprints=prints, size_bytes=None)
    return {"source": source, "right_trailing": right, "wrong_trailing": wrong,
            "right": faststart(right, d / "right.mp4"), "wrong": faststart(wrong, d / "wrong.mp4")}


def test_mp4_layout_reads_the_box_order(media):
    assert mp4_layout(media["right"]) == "front"
    assert mp4_layout(media["right_trailing"]) == "trailing"
    assert mp4_layout(media["right"], available=20) == "incomplete"
    with VideoReader(media["right"]) as r:  # the relocated file decodes the same frames
        assert len(list(r.frames(format="gray"))) == N


def test_a_wrong_download_is_stopped_early(media, tmp_path):
    data = media["wrong"].read_bytes()
    check = EarlyCheck(media["source"], first_bytes=32 << 10)
    with LoopbackServer() as srv:
        route = srv.add("/s0.mp4", data, rate=len(data) / 5.0)  # the whole file would take 5 s
        with pytest.raises(SourceMismatchError) as err:
            download_http(srv.url("/s0.mp4"), tmp_path / "s0.mp4", options=OPTS, early_check=check,
                          source_id="s0")
    assert "stopped after" in str(err.value) and err.value.source_id == "s0"
    assert check.outcome == "mismatch" and check.bytes_at_decision < len(data)
    assert route.sent < 0.6 * len(data), (route.sent, len(data))  # the server sent fewer bytes than the file
    assert not any(tmp_path.iterdir())  # no part, no sidecar, no file


def _full_download(media, name, tmp_path):
    """Serve ``media[name]`` on loopback and download it with an EarlyCheck: (check, bytes, route, file)."""
    data = media[name].read_bytes()
    check = EarlyCheck(media["source"], first_bytes=32 << 10)
    with LoopbackServer() as srv:
        route = srv.add("/s0.mp4", data)
        out = download_http(srv.url("/s0.mp4"), tmp_path / "s0.mp4", options=OPTS, early_check=check)
    return check, data, route, out


def test_the_right_download_is_completed(media, tmp_path):
    check, data, route, out = _full_download(media, "right", tmp_path)
    assert out.read_bytes() == data and route.sent == len(data)
    assert check.outcome == "match" and check.probes >= 1 and check.bytes_at_decision < len(data)


def test_a_trailing_moov_falls_back_to_the_full_download(media, tmp_path):
    check, data, route, out = _full_download(media, "wrong_trailing", tmp_path)
    assert check.outcome == "trailing-moov" and check.probes == 0
    assert out.read_bytes() == data and route.sent == len(data)  # the full check refuses it later


def test_content_length_not_the_release_size_is_refused_before_the_body(media, tmp_path):
    data = media["right"].read_bytes()
    source = dataclasses.replace(media["source"], url="http://127.0.0.1/s0.mp4", size_bytes=len(data) + 1)
    with LoopbackServer() as srv:
        route = srv.add("/s0.mp4", data, rate=len(data) / 4.0)
        source = dataclasses.replace(source, url=srv.url("/s0.mp4"))
        with pytest.raises(SourceMismatchError, match=f"has {len(data)} bytes, the release expects {len(data) + 1}"):
            acquire_source(source, tmp_path / "cache")
    assert route.sent < 0.5 * len(data)
    assert not download_path(source, tmp_path / "cache").exists()


def test_a_cached_download_of_another_size_is_refused_before_decoding(media, tmp_path):
    source = dataclasses.replace(media["source"], url="http://127.0.0.1:9/s0.mp4", size_bytes=12345)
    path = download_path(source, tmp_path / "cache")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"not a video at all")  # would be CorruptSourceError if anything decoded it
    with pytest.raises(SourceMismatchError, match="has 18 bytes, the release's file has 12345"):
        acquire_source(source, tmp_path / "cache")
    assert not path.exists()  # discarded, so a rerun downloads it again


def test_size_bytes_round_trips_and_old_releases_stay_valid(tmp_path):
    release, _ = tiny()
    sid = next(iter(release.sources))
    sized = dataclasses.replace(release, sources={**release.sources,
                                                  sid: dataclasses.replace(release.sources[sid], size_bytes=4321)})
    write_release(sized, tmp_path / "new")
    assert load_release(tmp_path / "new").sources[sid].size_bytes == 4321
    assert sized.fingerprint() != release.fingerprint()
    write_release(release, tmp_path / "old")
    table = pq.read_table(tmp_path / "old" / "sources.parquet")
    pq.write_table(table.drop(["size_bytes"]), tmp_path / "old" / "sources.parquet")  # as written before the column
    old = load_release(tmp_path / "old")
    assert old.sources[sid].size_bytes is None and old.fingerprint() == release.fingerprint()
    with pytest.raises(FieldValueError, match="size_bytes = 0 is not a positive integer"):
        dataclasses.replace(release, sources={**release.sources,
                                              sid: dataclasses.replace(release.sources[sid], size_bytes=0)})
    assert os.path.getsize(tmp_path / "new" / "sources.parquet") > 0


def test_authoring_records_the_byte_size_of_the_source_file(media, tmp_path):
    from orbit_builder.authoring.author import author_release
    from orbit_builder.authoring.plan import ClipRequest, SourceInput

    video = media["right_trailing"]
    n = N
    world = np.repeat(np.eye(4)[None], n, axis=0)
    world[:, 0, 3] = 0.01 * np.arange(n)
    # declared: at 256 x 128 the Sponza render's top and bottom rows vary too much for the frame test's pole rule
    src = SourceInput(id="s0", url="https://example.invalid/s0.mp4", license="CC-BY-4.0", attribution="test",
                      timestamps=np.arange(n) / FPS, world_from_rig=world, video=video, projection="equirectangular")
    rel = author_release("sized", [src], [ClipRequest(id="s0-c0", source_id="s0", start_s=1.0, n_frames=20,
                                                      frame_format="16:9-landscape")],
                         master_seed=1, out=tmp_path / "sized", cache_dir=tmp_path / "cache")
    assert rel.sources["s0"].size_bytes == os.path.getsize(video)
    assert load_release(tmp_path / "sized").sources["s0"].size_bytes == os.path.getsize(video)
