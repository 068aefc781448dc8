"""orbit_builder.sources.ytdlp: real yt-dlp against loopback servers, format choice, URL refusal, error mapping.

The end-to-end tests point yt-dlp's generic extractor at pages served on 127.0.0.1 by
``tests.loopback.LoopbackServer``: a DASH manifest (``.mpd``) whose representations are plain
single-file MP4s (yt-dlp turns each into a format with width, height and fps), and an HTML5
``<video>`` page with several ``<source>`` elements (width/height attributes, no fps). Every file
is a real tiny video made here with ``VideoWriter`` at its own size and frame rate, so the
downloaded file's decoded size (``probe``) proves which format was fetched. Pacing and retry
sleeps are 0 in every test.

The message strings of the classifier tests are yt-dlp's own (YouTube extractor playability
reasons as yt-dlp prints them, ``GeoRestrictedError`` defaults, ``YoutubeDL`` format errors,
networking errors), copied from yt-dlp's source and its issue tracker.
"""

from __future__ import annotations

import errno
import io
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import yt_dlp  # noqa: F401,E402 - in the test extra

import orbit_builder.sources.ytdlp as fy
from orbit_builder.sources.ytdlp import (
    YtdlpOptions,
    check_url,
    choose_format,
    download_ytdlp,
    read_ytdlp_info,
    youtube_watch_url,
    ytdlp_info_path,
    ytdlp_work_dir,
)
from orbit_builder.sources.ytdlp_errors import classify_ytdlp_error, translate_ytdlp_error
from orbit_dataset.errors import (
    DiskFullError,
    DownloadTimeoutError,
    FormatUnavailableError,
    GeoBlockedError,
    InvalidInputError,
    MissingDependencyError,
    NetworkError,
    RateLimitedError,
    SourceError,
    SourcePrivateError,
    SourceRemovedError,
    SourceUnavailableError,
    UnsupportedSourceError,
)
from orbit_dataset.media.video import VideoWriter, probe
from tests.support.loopback import LoopbackServer
from tests.support.paths import REPO

FAST = YtdlpOptions(sleep_requests=0, sleep_interval=0, max_sleep_interval=0, retry_backoff=0, retries=3,
                    extractor_retries=0, socket_timeout=5, cache_dir=False)
# (width, height, fps) of the served variants; 96x64 is 3:2 (the EAC layout's aspect).
VARIANTS = [(64, 32, 30), (128, 64, 30), (128, 64, 60), (96, 64, 30), (256, 128, 30)]


@pytest.fixture(scope="module")
def videos(tmp_path_factory):
    """Bytes of a real H.264 clip per variant (noise frames, so files are tens of kB)."""
    d = tmp_path_factory.mktemp("variants")
    rng = np.random.default_rng(7)
    out = {}
    for w, h, fps in VARIANTS:
        path = d / f"v{w}x{h}_{fps}.mp4"
        with VideoWriter(path, w, h, fps, gop=4) as vw:
            for _ in range(8):
                vw.write_rgb(rng.integers(0, 256, (h, w, 3), dtype=np.uint8))
        out[(w, h, fps)] = path.read_bytes()
    assert len(out[(128, 64, 30)]) > 30_000 and min(map(len, out.values())) > 8_000  # room for the faults below
    return out


def _mpd(variants) -> bytes:
    reps = "".join(
        f'<Representation id="r{w}x{h}p{fps}" mimeType="video/mp4" codecs="avc1.64000b" width="{w}" '
        f'height="{h}" frameRate="{fps}" bandwidth="{100_000 + i}"><BaseURL>v{i}.mp4</BaseURL></Representation>'
        for i, (w, h, fps) in enumerate(variants))
    return ('<?xml version="1.0"?><MPD xmlns="urn:mpeg:dash:schema:mpd:2011" type="static" '
            'mediaPresentationDuration="PT0.27S" profiles="urn:mpeg:dash:profile:isoff-on-demand:2011">'
            f'<Period><AdaptationSet contentType="video">{reps}</AdaptationSet></Period></MPD>').encode()


def _serve(srv, videos, faults_for=None):
    """Serve every variant at /v<i>.mp4 (faults by variant) and a manifest at /m.mpd."""
    for i, key in enumerate(VARIANTS):
        srv.add(f"/v{i}.mp4", videos[key], **(faults_for or {}).get(key, {}))
    srv.add("/m.mpd", _mpd(VARIANTS), content_type="application/dash+xml")
    return srv.url("/m.mpd")


def _path_of(key) -> str:
    return f"/v{VARIANTS.index(key)}.mp4"


# --------------------------------------------------------------------------- end to end


def test_manifest_end_to_end_picks_closest_format_with_the_empty_user_agent(videos, tmp_path):
    with LoopbackServer() as srv:
        url = _serve(srv, videos)
        seen = []
        dest = download_ytdlp(url, tmp_path / "a.mp4", width=128, height=64, fps=30, options=FAST,
                              progress=lambda done, total: seen.append((done, total)), source_id="a")
        info = probe(dest)
        assert (info.width, info.height, float(info.fps)) == (128, 64, 30.0)
        assert dest.read_bytes() == videos[(128, 64, 30)]
        rec = read_ytdlp_info(dest)
        assert ytdlp_info_path(dest) == tmp_path / "a.info.json"
        assert (rec["width"], rec["height"], rec["fps"], rec["projection"]) == (128, 64, 30, "equirectangular")
        assert seen and seen[-1] == (len(videos[(128, 64, 30)]), len(videos[(128, 64, 30)]))
        assert not ytdlp_work_dir(dest).exists()
        assert not [p for p in tmp_path.iterdir() if "part" in p.name]
        # Observed: yt-dlp sends the header with an empty value (it does not omit it), on every request.
        assert srv.requests and all(h.get("User-Agent") == "" for _, _, h in srv.requests)
        assert [p for m, p, _ in srv.requests if m == "GET"] == ["/m.mpd", _path_of((128, 64, 30))]

        # The same page at 60 fps: the 60 fps variant of the same size; 3:2 never beats 2:1.
        d60 = download_ytdlp(url, tmp_path / "b.mp4", width=128, height=64, fps=60, options=FAST)
        assert float(probe(d60).fps) == 60.0
        d48 = download_ytdlp(url, tmp_path / "c.mp4", width=96, height=48, fps=30, options=FAST)
        assert (probe(d48).width, probe(d48).height) == (128, 64)

        # user_agent=None: yt-dlp's own browser user agent instead.
        n = len(srv.requests)
        download_ytdlp(url, tmp_path / "d.mp4", width=64, height=32, fps=30,
                       options=YtdlpOptions(**{**FAST.__dict__, "user_agent": None}))
        assert all(h.get("User-Agent", "").startswith("Mozilla/") for _, _, h in srv.requests[n:])


def test_html5_video_page_sources_by_size(videos, tmp_path):
    sources = "".join(f'<source src="/v{i}.mp4" type="video/mp4" width="{w}" height="{h}" label="{h}p">'
                      for i, (w, h, _) in enumerate(VARIANTS))
    with LoopbackServer() as srv:
        for i, key in enumerate(VARIANTS):
            srv.add(f"/v{i}.mp4", videos[key])
        srv.add("/watch", f"<html><head><title>pano</title></head><body><video controls>{sources}</video>"
                          "</body></html>".encode(), content_type="text/html; charset=utf-8")
        dest = download_ytdlp(srv.url("/watch"), tmp_path / "s.mp4", width=240, height=120, fps=30, options=FAST)
        assert (probe(dest).width, probe(dest).height) == (256, 128)
        assert read_ytdlp_info(dest)["fps"] is None  # HTML5 sources carry no frame rate


def test_404_page_is_source_removed(tmp_path):
    with LoopbackServer() as srv:
        with pytest.raises(SourceRemovedError) as err:
            download_ytdlp(srv.url("/gone"), tmp_path / "x.mp4", width=64, height=32, fps=30, options=FAST,
                           source_id="gone-1")
    assert err.value.source_id == "gone-1" and err.value.status == "removed"
    assert "HTTP Error 404" in str(err.value)  # yt-dlp's own text kept
    assert not (tmp_path / "x.mp4").exists()


@pytest.mark.parametrize("code, cls", [(403, SourcePrivateError), (429, RateLimitedError), (451, GeoBlockedError),
                                       (503, NetworkError)])
def test_page_status_maps_to_typed_error(tmp_path, code, cls):
    with LoopbackServer() as srv:
        srv.add("/p", b"<html></html>", content_type="text/html", statuses=[code] * 5)
        with pytest.raises(cls) as err:
            download_ytdlp(srv.url("/p"), tmp_path / "x.mp4", width=64, height=32, fps=30, options=FAST)
    assert f"HTTP Error {code}" in str(err.value)


def test_drop_mid_download_is_resumed_with_a_range_request(videos, tmp_path):
    key = (128, 64, 30)
    with LoopbackServer() as srv:
        url = _serve(srv, videos, {key: {"drop_after": [20_000]}})
        dest = download_ytdlp(url, tmp_path / "a.mp4", width=128, height=64, fps=30, options=FAST)
        gets = srv.gets(_path_of(key))
    assert dest.read_bytes() == videos[key]
    # resumed with a Range request, not restarted: from what had reached the disk when the
    # connection dropped (all 20,000 bytes on an idle machine; on a loaded one the client may
    # not have read the last kernel buffers before the reset)
    assert len(gets) == 2 and gets[1].get("Range", "").startswith("bytes=")
    start = int(gets[1]["Range"].removeprefix("bytes=").rstrip("-"))
    assert 0 < start <= 20_000


def test_part_file_left_by_a_killed_build_is_resumed(videos, tmp_path):
    key = (128, 64, 30)
    dest = tmp_path / "a.mp4"
    work = ytdlp_work_dir(dest)
    work.mkdir()
    (work / f"source.r{key[0]}x{key[1]}p{key[2]}.mp4.part").write_bytes(videos[key][:12_345])
    (work / "source.other.webm.part").write_bytes(b"stale")  # another format's leftover: removed
    with LoopbackServer() as srv:
        url = _serve(srv, videos)
        download_ytdlp(url, dest, width=128, height=64, fps=30, options=FAST)
        gets = srv.gets(_path_of(key))
    assert [g.get("Range") for g in gets] == ["bytes=12345-"]
    assert dest.read_bytes() == videos[key] and not work.exists()


_CHILD = """
import sys
from orbit_builder.sources.ytdlp import YtdlpOptions, download_ytdlp
opts = YtdlpOptions(sleep_requests=0, sleep_interval=0, max_sleep_interval=0, retry_backoff=0, cache_dir=False)
download_ytdlp(sys.argv[1], sys.argv[2], width=128, height=64, fps=30, options=opts)
"""


def test_kill_9_during_download_then_the_rerun_resumes(videos, tmp_path):
    key = (128, 64, 30)
    dest = tmp_path / "a.mp4"
    part = ytdlp_work_dir(dest) / f"source.r{key[0]}x{key[1]}p{key[2]}.mp4.part"
    with LoopbackServer() as srv:
        url = _serve(srv, videos, {key: {"rate": 8_000}})  # ~5 s in full: killed long before the end
        env = dict(os.environ, PYTHONPATH=str(REPO))
        child = subprocess.Popen([sys.executable, "-c", _CHILD, url, str(dest)], env=env)
        try:
            deadline = time.monotonic() + 30
            while not (part.is_file() and part.stat().st_size >= 8_000) and time.monotonic() < deadline:
                time.sleep(0.05)
            os.kill(child.pid, signal.SIGKILL)
        finally:
            child.wait(10)
        assert child.returncode == -signal.SIGKILL
        have = part.stat().st_size
        assert 0 < have < len(videos[key]) and not dest.exists()
        srv.routes[_path_of(key)].rate = None
        download_ytdlp(url, dest, width=128, height=64, fps=30, options=FAST)
        ranges = [g.get("Range") for g in srv.gets(_path_of(key))]
    assert ranges[0] is None and ranges[-1] == f"bytes={have}-"
    assert dest.read_bytes() == videos[key] and probe(dest).width == 128


def test_500_then_ok_is_retried(videos, tmp_path):
    key = (64, 32, 30)
    with LoopbackServer() as srv:
        url = _serve(srv, videos, {key: {"statuses": [500, 502]}})
        dest = download_ytdlp(url, tmp_path / "a.mp4", width=64, height=32, fps=30, options=FAST)
        assert len(srv.gets(_path_of(key))) == 3
    assert dest.read_bytes() == videos[key]


def test_stalled_server_times_out_then_the_next_call_resumes(videos, tmp_path):
    key = (128, 64, 30)  # the loopback server writes 16 KiB blocks: the stall comes after the first
    opts = YtdlpOptions(**{**FAST.__dict__, "socket_timeout": 0.5, "retries": 0})
    with LoopbackServer() as srv:
        url = _serve(srv, videos, {key: {"stall_after": 10_000, "stall_seconds": 3.0}})
        with pytest.raises((DownloadTimeoutError, NetworkError)) as err:
            download_ytdlp(url, tmp_path / "a.mp4", width=128, height=64, fps=30, options=opts)
        assert isinstance(err.value, DownloadTimeoutError), str(err.value)
        assert "timed out" in str(err.value) and not (tmp_path / "a.mp4").exists()
        # The next build resumes the partial file (the stall is served once).
        dest = download_ytdlp(url, tmp_path / "a.mp4", width=128, height=64, fps=30, options=opts)
        ranges = [g.get("Range") for g in srv.gets(_path_of(key))]
    assert dest.read_bytes() == videos[key]
    assert ranges[0] is None and ranges[1].startswith("bytes=") and int(ranges[1][6:-1]) > 0


def test_existing_download_is_returned_without_network(videos, tmp_path):
    with LoopbackServer() as srv:
        url = _serve(srv, videos)
        dest = download_ytdlp(url, tmp_path / "a.mp4", width=64, height=32, fps=30, options=FAST)
        n = len(srv.requests)
        assert download_ytdlp(url, dest, width=64, height=32, fps=30, options=FAST) == dest
        assert len(srv.requests) == n
        download_ytdlp(url, dest, width=64, height=32, fps=30, options=FAST, overwrite=True)
        assert len(srv.requests) == n + 2


def test_concurrent_downloads_of_one_dest_fetch_it_once(videos, tmp_path):
    key = (128, 64, 30)
    with LoopbackServer() as srv:
        url = _serve(srv, videos, {key: {"rate": 200_000}})  # ~0.2 s: the second caller waits on the lock
        errors = []

        def run():
            try:
                download_ytdlp(url, tmp_path / "a.mp4", width=128, height=64, fps=30, options=FAST)
            except Exception as exc:  # noqa: BLE001 - reported below
                errors.append(exc)

        threads = [threading.Thread(target=run) for _ in range(2)]
        [t.start() for t in threads]
        [t.join(30) for t in threads]
        assert not errors and len(srv.gets(_path_of(key))) == 1
    assert (tmp_path / "a.mp4").read_bytes() == videos[key]


def test_too_little_disk_space_is_refused_before_downloading(videos, tmp_path, monkeypatch):
    real = fy.choose_format
    monkeypatch.setattr(fy, "choose_format", lambda formats, **kw: dict(real(formats, **kw), filesize=10 ** 15))
    key = (64, 32, 30)
    with LoopbackServer() as srv:
        url = _serve(srv, videos)
        with pytest.raises(DiskFullError, match="MB free") as err:
            download_ytdlp(url, tmp_path / "a.mp4", width=64, height=32, fps=30, options=FAST, source_id="big")
        assert srv.gets(_path_of(key)) == [] and err.value.source_id == "big"


def test_translate_looks_at_the_original_exception():
    from yt_dlp.networking.common import Response
    from yt_dlp.networking.exceptions import HTTPError
    from yt_dlp.utils import DownloadError, ExtractorError, GeoRestrictedError

    def wrapped(inner, text="ERROR: something went wrong"):
        return DownloadError(text, exc_info=(type(inner), inner, None))

    geo = GeoRestrictedError("Sorry.", countries=["US"])
    got = translate_ytdlp_error(wrapped(geo), url="https://x.org/v", source_id="s1")
    assert isinstance(got, GeoBlockedError) and got.source_id == "s1" and "something went wrong" in str(got)
    gone = HTTPError(Response(io.BytesIO(b""), "https://x.org/v", {}, status=410, reason="Gone"))
    try:
        raise gone
    except HTTPError:
        chained = ExtractorError("Unable to download webpage", expected=True)  # keeps sys.exc_info()
    assert isinstance(translate_ytdlp_error(wrapped(chained), url="u"), SourceRemovedError)
    full = OSError(errno.ENOSPC, "No room")
    assert isinstance(translate_ytdlp_error(wrapped(full), url="u"), DiskFullError)
    warned = translate_ytdlp_error(DownloadError("ERROR: No video formats found!"), url="u",
                                   warnings=["n challenge solving failed"])
    assert isinstance(warned, FormatUnavailableError) and "n challenge solving failed" in str(warned)


def test_no_usable_format_lists_what_was_offered(tmp_path):
    page = b'<html><body><audio><source src="/a.m4a" type="audio/mp4"></audio></body></html>'
    with LoopbackServer() as srv:
        srv.add("/a.m4a", b"\0" * 100, content_type="audio/mp4")
        srv.add("/p", page, content_type="text/html")
        with pytest.raises(FormatUnavailableError) as err:
            download_ytdlp(srv.url("/p"), tmp_path / "x.mp4", width=64, height=32, fps=30, options=FAST,
                           source_id="s")
    assert "no video" in str(err.value) and err.value.source_id == "s"


def test_missing_yt_dlp_names_the_extra(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "yt_dlp", None)  # import yt_dlp -> ImportError
    with pytest.raises(MissingDependencyError, match=r"orbit-dataset\[download\]"):
        download_ytdlp("https://example.org/v", tmp_path / "x.mp4", width=64, height=32, fps=30, options=FAST)


# --------------------------------------------------------------------------- URLs


@pytest.mark.parametrize("url", [
    "-o/tmp/x", "--exec=rm -rf ~", "-https://www.youtube.com/watch?v=dQw4w9WgXcQ",
    "https://example.org/v --exec x", "https://example.org/v\n--batch-file=/etc/passwd", "https://ex\tample.org/",
    "https://example.org/\x00v", "ytsearch:360 video", "file:///etc/passwd", "ftp://example.org/v.mp4",
    "youtube://not-an-id", "https://", "", "https://www.youtube.com/watch?v=short",
])
def test_option_like_and_foreign_urls_are_refused_before_any_request(url, tmp_path):
    with LoopbackServer() as srv:
        with pytest.raises(UnsupportedSourceError) as err:
            download_ytdlp(url.replace("example.org", f"127.0.0.1:{srv.port}"), tmp_path / "x.mp4",
                           width=64, height=32, fps=30, options=FAST)
        assert srv.requests == []
    assert isinstance(err.value, InvalidInputError) and isinstance(err.value, SourceError)


def test_youtube_watch_url():
    want = "https://www.youtube.com/watch?v=dQw4w9WgXcQ"
    for url in ("youtube://dQw4w9WgXcQ", "yt://dQw4w9WgXcQ", "https://youtu.be/dQw4w9WgXcQ?t=42",
                "https://www.youtube.com/watch?v=dQw4w9WgXcQ&list=PL123&index=2",
                "http://m.youtube.com/watch?v=dQw4w9WgXcQ",
                "https://youtube.com/shorts/dQw4w9WgXcQ", "https://www.youtube.com/embed/dQw4w9WgXcQ",
                "https://www.youtube-nocookie.com/embed/dQw4w9WgXcQ"):
        assert youtube_watch_url(url) == want, url
    assert youtube_watch_url("youtube://-abc_DEF123") == "https://www.youtube.com/watch?v=-abc_DEF123"
    assert youtube_watch_url("https://vimeo.com/76979871") == "https://vimeo.com/76979871"
    assert youtube_watch_url("https://www.youtube.com/@channel") == "https://www.youtube.com/@channel"
    for bad in ("youtube://dQw4w9WgXc", "youtube://dQw4w9WgXcQ/x", "https://youtu.be/",
                "https://youtube.com/watch?x=1"):
        with pytest.raises(InvalidInputError):
            youtube_watch_url(bad)
    assert check_url("youtube://-abc_DEF123").startswith("https://")  # an id may start with '-'


# --------------------------------------------------------------------------- formats

def _yt(fid, w, h, fps, vcodec, ext="mp4", acodec="none", protocol="https", **kw):
    return {"format_id": fid, "url": f"https://rr1---sn.googlevideo.com/videoplayback?itag={fid}", "width": w,
            "height": h, "fps": fps, "vcodec": vcodec, "acodec": acodec, "ext": ext, "protocol": protocol,
            "dynamic_range": "SDR", **kw}


YOUTUBE_360 = [
    {"format_id": "sb0", "format_note": "storyboard", "ext": "mhtml", "protocol": "mhtml", "vcodec": "none",
     "acodec": "none", "width": 160, "height": 80, "fps": 0.5,
     "url": "https://i.ytimg.com/sb/x/storyboard3_L3/M$M.jpg"},
    _yt("251", None, None, None, "none", ext="webm", acodec="opus", abr=129.5),
    _yt("140", None, None, None, "none", ext="m4a", acodec="mp4a.40.2", abr=129.5),
    _yt("18", 640, 320, 30, "avc1.42001E", acodec="mp4a.40.2", tbr=500),
    _yt("401", 3840, 1920, 30, "av01.0.12M.08", tbr=17000),
    _yt("313", 3840, 1920, 30, "vp9", ext="webm", tbr=18000),
    _yt("400", 2560, 1280, 60, "av01.0.12M.08", tbr=9000),
    _yt("271", 2560, 1280, 30, "vp9", ext="webm", tbr=8000),
    _yt("337", 3840, 1920, 30, "vp09.02.51.10.01.09.16.09.00", ext="webm", tbr=25000, dynamic_range="HDR10"),
    _yt("315", 3840, 2560, 30, "vp9", ext="webm", tbr=16000),  # EAC: 3 x 2 faces
    _yt("266", 3840, 1920, 30, "avc1.640033", protocol="m3u8", tbr=20000),  # needs ffmpeg
]


def test_choose_format_on_youtube_like_formats():
    pick = lambda **k: choose_format(YOUTUBE_360, **k)["format_id"]  # noqa: E731
    assert pick(width=3840, height=1920, fps=30) == "313"  # vp9 and av01 equal: the higher bitrate wins
    assert pick(width=2560, height=1280, fps=60) == "400"
    assert pick(width=2560, height=1280, fps=30) == "271"
    assert pick(width=3000, height=1500, fps=30) == "313"  # rather larger than smaller
    assert pick(width=640, height=320, fps=30) == "18"  # muxed single file is fine
    assert pick(width=1920, height=960, fps=60) == "400"  # the only 60 fps one
    # A multiple of the fps keeps every frame time: full size at 60 beats a quarter size at 30.
    by_id = {f["format_id"]: f for f in YOUTUBE_360}
    assert choose_format([by_id["18"], by_id["400"]], width=2560, height=1280, fps=30)["format_id"] == "400"
    assert choose_format([by_id["18"], by_id["400"]], width=640, height=320, fps=30)["format_id"] == "18"
    assert choose_format([by_id["400"], by_id["271"]], width=1920, height=960, fps=25)["format_id"] == "271"
    # EAC only when no 2:1 is offered; HDR only when no SDR is.
    eac = [f for f in YOUTUBE_360 if f["format_id"] in ("315", "251", "sb0")]
    assert choose_format(eac, width=3840, height=1920, fps=30)["format_id"] == "315"
    hdr = [f for f in YOUTUBE_360 if f["format_id"] in ("337", "315")]
    assert choose_format(hdr, width=3840, height=1920, fps=30)["format_id"] == "337"


def test_choose_format_refuses_when_nothing_is_usable():
    offered = [f for f in YOUTUBE_360 if f["format_id"] in ("sb0", "251", "140", "266")]
    offered.append(_yt("999", 1280, 640, 30, "mjpeg"))
    with pytest.raises(FormatUnavailableError) as err:
        choose_format(offered, width=3840, height=1920, fps=30)
    msg = str(err.value)
    for fid, why in (("sb0", "storyboard"), ("251", "no video"), ("266", "protocol m3u8"), ("999", "mjpeg")):
        assert fid in msg and why in msg
    with pytest.raises(FormatUnavailableError):
        choose_format([], width=3840, height=1920, fps=30)
    with pytest.raises(InvalidInputError):
        choose_format(YOUTUBE_360, width=0, height=1920, fps=30)


# --------------------------------------------------------------------------- error messages

REAL_MESSAGES = [
    ("ERROR: [youtube] Xy3Ffz8sGQo: Video unavailable. This video has been removed by the uploader",
     SourceRemovedError),
    ("ERROR: [youtube] m0b5hBKvmTM: Video unavailable. This video is no longer available because the YouTube "
     "account associated with this video has been terminated.", SourceRemovedError),
    ("ERROR: [youtube] Gw9v2hZ0Qxk: Video unavailable. This video is no longer available due to a copyright claim "
     "by Foo", SourceRemovedError),
    ("ERROR: [youtube] 5nqY8pCaA9k: This video has been removed for violating YouTube's policy on hate speech.",
     SourceRemovedError),
    ("ERROR: [youtube] abcdefghijk: Video unavailable", SourceRemovedError),
    ("ERROR: [youtube] abcdefghijk: Private video. Sign in if you've been granted access to this video. Use "
     "--cookies-from-browser or --cookies for the authentication. See  https://github.com/yt-dlp/yt-dlp/wiki/FAQ#"
     "how-do-i-pass-cookies-to-yt-dlp  for how to manually pass cookies", SourcePrivateError),
    ("ERROR: [youtube] abcdefghijk: Join this channel to get access to members-only content like this video, and "
     "other exclusive perks.", SourcePrivateError),
    ("ERROR: [youtube] abcdefghijk: This video is available to this channel's members on level: Tier 1 (or any "
     "higher level). Join this channel to get access to members-only content and other exclusive perks.",
     SourcePrivateError),
    ("ERROR: [youtube] abcdefghijk: Sign in to confirm your age. This video may be inappropriate for some users. "
     "Use --cookies-from-browser or --cookies for the authentication.", SourcePrivateError),
    ("ERROR: [youtube] abcdefghijk: Sign in to confirm you\u2019re not a bot. Use --cookies-from-browser or "
     "--cookies for the authentication. See  https://github.com/yt-dlp/yt-dlp/wiki/FAQ", RateLimitedError),
    ("ERROR: [youtube] abcdefghijk: Video unavailable. This content isn't available, try again later. The current "
     "session has been rate-limited by YouTube for up to an hour.", RateLimitedError),
    ("ERROR: unable to download video data: HTTP Error 429: Too Many Requests", RateLimitedError),
    ("ERROR: [youtube] abcdefghijk: The uploader has not made this video available in your country",
     GeoBlockedError),
    ("ERROR: [generic] x: This video is not available from your location due to geo restriction", GeoBlockedError),
    ("ERROR: [youtube] abcdefghijk: Requested format is not available. Use --list-formats for a list of available "
     "formats", FormatUnavailableError),
    ("ERROR: [youtube] abcdefghijk: No video formats found!; please report this issue on  "
     "https://github.com/yt-dlp/yt-dlp/issues", FormatUnavailableError),
    ("ERROR: [generic] Unable to download webpage: HTTP Error 404: Not Found (caused by <HTTPError 404: Not Found>)",
     SourceRemovedError),
    ("ERROR: [generic] Unable to download webpage: <urlopen error [Errno 111] Connection refused> (caused by "
     "TransportError('<urlopen error [Errno 111] Connection refused>'))", NetworkError),
    ("ERROR: [generic] Unable to download webpage: <urlopen error [Errno -2] Name or service not known>",
     NetworkError),
    ("ERROR: unable to download video data: HTTP Error 503: Service Unavailable", NetworkError),
    ("ERROR: [download] Got error: 12345 bytes read, 54321 more expected. Giving up after 10 retries", NetworkError),
    ("ERROR: [download] Got error: The read operation timed out. Giving up after 3 retries", DownloadTimeoutError),
    ("ERROR: unable to write data: [Errno 28] No space left on device", DiskFullError),
    ("ERROR: Unsupported URL: https://example.org/page", UnsupportedSourceError),
    ("ERROR: [youtube] abcdefghijk: Unable to extract yt initial data; please report this issue",
     SourceUnavailableError),
]


@pytest.mark.parametrize("message, cls", REAL_MESSAGES)
def test_classify_ytdlp_error_on_real_messages(message, cls):
    assert classify_ytdlp_error(message) is cls
