"""orbit build with real (network) sources, end to end against servers on 127.0.0.1.

Sources are tiny synthetic 360° videos rendered by the test and served over HTTP with
injected faults (tests/loopback.py); the release is made the way an author makes one
(fingerprints measured on renders), then its URLs are pointed at the server.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from orbit_builder.assemble.runner import build
from orbit_builder.assemble.verify import verify_folder
from orbit_builder.render.outcome import ClipStatus
from orbit_builder.render.transport import WORKER_CODE
from orbit_builder.sources.cache import download_path
from orbit_builder.sources.fetch import FetchOptions, fetch_source
from orbit_dataset.cli import main
from orbit_dataset.errors import UnsafeIdError
from orbit_dataset.evaluation.scoring import clip_set_signature
from orbit_dataset.release.io import write_release
from orbit_dataset.trajectories.container import Trajectory
from orbit_dataset.trajectories.files import write_tum
from tests.support.ffmpeg_v360 import ffmpeg_eac
from tests.support.loopback import LoopbackServer
from tests.support.paths import REPO
from tests.support.tiny_release import make_release, synthetic_clip, synthetic_source, with_fingerprints

#: Quick retries for the tests (the defaults back off for seconds).
FAST = FetchOptions(http={"retries": 2, "backoff": 0.01, "max_backoff": 0.02, "read_timeout": 5.0})
NAMES = ("north", "east", "south", "west")


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """Four synthetic sources (one clip each), their video bytes, and the measured release."""
    work = tmp_path_factory.mktemp("world")
    sources, clips = [], []
    for k, name in enumerate(NAMES):
        src = synthetic_source(name, f"synthetic://street?seed={20 + k}&w=256&h=128&fps=30&frames=12&tags=none",
                               n_prints=2)
        sources.append(src)
        clips.append(synthetic_clip(f"{name}-0", src, range(2, 10), 40 + k, tags=("crowd",) if k % 2 else ()))
    rel = with_fingerprints(make_release("net", sources, clips), work / "auth", work / "cache")
    data = {s.id: fetch_source(s, work / "cache", verify=False).read_bytes() for s in sources}
    return rel, data


def served(rel, srv: LoopbackServer, urls: dict[str, str]):
    """``rel`` with each source's URL replaced by ``urls[id]`` (a path on ``srv``)."""
    sources = [dataclasses.replace(s, url=srv.url(urls[s.id])) for s in rel.sources.values()]
    return dataclasses.replace(rel, sources={s.id: s for s in sources})


def _exact_predictions(rel, folder: Path) -> Path:
    folder.mkdir(parents=True)
    for clip in rel.clips:
        write_tum(folder / f"{clip.id}.txt", Trajectory(clip.timestamps, clip.world_from_camera()))
    return folder


def test_two_of_four_sources_unavailable(world, tmp_path, capsys):
    """The build renders the two sources it can get (one after a dropped connection, one after a
    500), records the other two with their reasons, and status/eval report the reduced subset."""
    rel, data = world
    with LoopbackServer() as srv:
        srv.add("/north.mp4", data["north"], drop_after=[len(data["north"]) // 3])
        srv.add("/east.mp4", data["east"], statuses=[500])
        srv.add("/west.mp4", data["west"], statuses=[403] * 10)
        # /south.mp4 is not served: 404
        net = served(rel, srv, {n: f"/{n}.mp4" for n in NAMES})
        out = tmp_path / "orbit"
        events = []
        report = build(net, out, cache_dir=tmp_path / "cache", fetch=FAST, workers=1, progress=events.append)
        ranges = [h.get("Range") for h in srv.gets("/north.mp4")]
    notes = {e.source_id: e.message for e in events if e.kind == "note"}
    assert "500" in notes["east"] and "retry 1 of 2" in notes["east"]  # retries are told, not silent
    assert sorted(e.clip_id for e in events if e.kind == "clip" and e.status == ClipStatus.MISSING_SOURCE) == ["south-0", "west-0"]
    assert sorted(r.clip_id for r in report.rendered) == ["east-0", "north-0"]
    assert {k: v["status"] for k, v in report.unavailable.items()} == {"south": "removed", "west": "private"}
    assert "404" in report.unavailable["south"]["error"] and "403" in report.unavailable["west"]["error"]
    assert ranges[0] is None and ranges[1].startswith("bytes=") and int(ranges[1][6:-1]) > 0  # resumed
    assert "south: removed" in report.summary() and "west: private" in report.summary()
    assert all(v.ok for v in verify_folder(out))
    # downloads are deleted once their clips are built (no --keep-sources)
    assert not download_path(net.sources["north"], tmp_path / "cache").exists()
    card = (out / "README.md").read_text()
    assert "`south`: removed" in card and clip_set_signature(["east-0", "north-0"]) in card

    assert main(["status", str(out)]) == 1
    text = capsys.readouterr().out
    assert "2 of 4 clips of split test built" in text
    assert clip_set_signature(["east-0", "north-0"]) in text and clip_set_signature(c.id for c in rel.clips) in text
    assert "south-0: source south removed" in text and "west-0: source west private" in text
    assert main(["status", str(out), "--json"]) == 1
    st = json.loads(capsys.readouterr().out)[0]
    assert {s["source_id"]: s["status"] for s in st["sources"]} == {"north": "ok", "east": "ok", "south": "removed",
                                                                     "west": "private"}

    preds = _exact_predictions(rel, tmp_path / "preds" / "exact")
    assert main(["eval", str(preds), "--release", str(write_release(net, tmp_path / "rel")), "--data", str(out),
                 "--out", str(tmp_path / "report")]) == 0
    rep = json.loads((tmp_path / "report" / "report.json").read_text())["clips"]
    assert rep["signature"] == clip_set_signature(["east-0", "north-0"]) != rep["selected_signature"]
    assert rep["no_local_render_ids"] == {"south-0": "not_built", "west-0": "not_built"}
    # without --release, or naming it: the copy of the release the build stored in the folder
    for extra in ([], ["--release", "net"]):
        assert main(["eval", str(preds), "--data", str(out), "--out", str(tmp_path / "r2"), *extra]) == 0
        again = json.loads((tmp_path / "r2" / "report.json").read_text())["clips"]
        assert again["signature"] == rep["signature"]


def test_source_dir_overrides_urls_and_unsafe_ids_are_refused(world, tmp_path):
    rel, data = world
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "north.mp4").write_bytes(data["north"])
    with LoopbackServer() as srv:  # nothing served: only the source-dir copy can be used
        net = served(rel, srv, {n: f"/{n}.mp4" for n in NAMES})
        report = build(net, tmp_path / "orbit", clip_ids=["north-0"], cache_dir=tmp_path / "cache", fetch=FAST,
                       local_dir=mine)
        assert report.ok and report.sources["north"]["provider"] == "source-dir" and srv.requests == []
        assert report.sources["north"]["file"] == str(mine / "north.mp4")
    evil = dataclasses.replace(rel.clips[0], id="../../evil")
    with pytest.raises(UnsafeIdError, match="evil"):
        build(dataclasses.replace(rel, clips=(evil,)), tmp_path / "other", cache_dir=tmp_path / "cache")
    assert not (tmp_path / "other").exists() and not (tmp_path / "evil.mp4").exists()


def test_concurrent_builds_share_one_download(world, tmp_path):
    rel, data = world
    with LoopbackServer() as srv:
        srv.add("/east.mp4", data["east"], rate=200_000)
        net = served(rel, srv, {n: f"/{n}.mp4" for n in NAMES})
        keep = dataclasses.replace(FAST, keep_sources=True)
        reports = {}

        def run(k):
            try:
                reports[k] = build(net, tmp_path / f"orbit{k}", clip_ids=["east-0"], cache_dir=tmp_path / "cache",
                                   fetch=keep)
            except Exception as exc:  # noqa: BLE001 - shown by the assertion below
                reports[k] = exc

        threads = [threading.Thread(target=run, args=(k,)) for k in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(120)
        assert len(srv.gets("/east.mp4")) == 1  # the second build waited for the first's download
    assert len(reports) == 2 and all(r.ok and len(r.rendered) == 1 for r in reports.values()), reports
    kept = download_path(net.sources["east"], tmp_path / "cache")
    assert kept.is_file()  # --keep-sources
    from orbit_builder.assemble.status import config_status, format_status

    assert f"kept at {kept}" in format_status(config_status(tmp_path / "orbit0", "net"))
    # a later build without --keep-sources, with nothing to render, removes what is no longer needed
    again = build(net, tmp_path / "orbit0", clip_ids=["east-0"], cache_dir=tmp_path / "cache", fetch=FAST)
    assert [r.status for r in again.results] == ["skipped"] and not kept.exists()


def test_disk_full_is_recorded_and_nothing_built_is_damaged(world, tmp_path, monkeypatch):
    rel, data = world
    import shutil as shutil_mod

    with LoopbackServer() as srv:
        for n in NAMES:
            srv.add(f"/{n}.mp4", data[n])
        net = served(rel, srv, {n: f"/{n}.mp4" for n in NAMES})
        out = tmp_path / "orbit"
        first = build(net, out, clip_ids=["north-0"], cache_dir=tmp_path / "cache", fetch=FAST)
        assert first.ok
        before = (out / "videos" / "net" / "north-0.mp4").read_bytes()
        real = shutil_mod.disk_usage
        monkeypatch.setattr(shutil_mod, "disk_usage",
                            lambda p: real(p)._replace(free=1000))  # every disk is nearly full
        report = build(net, out, clip_ids=["north-0", "east-0"], cache_dir=tmp_path / "cache", fetch=FAST)
    assert report.unavailable["east"]["status"] == "disk-full" and "--cache-dir" in report.unavailable["east"]["error"]
    assert [r.clip_id for r in report.skipped] == ["north-0"]
    assert (out / "videos" / "net" / "north-0.mp4").read_bytes() == before
    assert all(v.ok for v in verify_folder(out))


KILL_SCRIPT = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from orbit_builder.assemble import build
    from orbit_builder.sources import FetchOptions
    release, out, cache, marker, phase = sys.argv[1:6]
    def slow(ev):
        if phase == "render" and ev.kind == "frames":
            Path(marker).touch()
            time.sleep(0.5)
    build(release, out, cache_dir=cache, progress=slow, workers=1,
          fetch=FetchOptions(http={"retries": 0}))
""")


@pytest.mark.parametrize("phase", ["download", "render"])
def test_kill_9_then_resume(world, tmp_path, phase):
    """kill -9 mid-download (the next build resumes the part with a Range request) or mid-render
    (no partial clip visible); the resumed build verifies."""
    rel, data = world
    script = tmp_path / "kill_me.py"
    script.write_text(KILL_SCRIPT)
    out, cache, marker = tmp_path / "orbit", tmp_path / "cache", tmp_path / "marker"
    with LoopbackServer() as srv:
        body = data["south"]
        srv.add("/south.mp4", body, rate=len(body) / 4 if phase == "download" else None)
        net = served(rel, srv, {n: f"/{n}.mp4" for n in NAMES})
        net = dataclasses.replace(net, clips=tuple(c for c in net.clips if c.source_id == "south"))
        folder = write_release(net, tmp_path / "release")
        part = download_path(net.sources["south"], cache).with_name(
            download_path(net.sources["south"], cache).name + ".part")
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        proc = subprocess.Popen([sys.executable, str(script), str(folder), str(out), str(cache), str(marker), phase],
                                env=env)
        try:
            deadline = time.monotonic() + 60
            ready = (lambda: part.is_file() and part.stat().st_size > 0) if phase == "download" else marker.exists
            while not ready() and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.02)
            assert ready(), f"the build never reached the {phase}"
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(10)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert not (out / "videos" / "net" / "south-0.mp4").exists()
        srv.routes["/south.mp4"].rate = None
        report = build(folder, out, cache_dir=cache, fetch=FAST)
        ranges = [h.get("Range") for h in srv.gets("/south.mp4")]
    assert report.ok and [r.clip_id for r in report.rendered] == ["south-0"]
    if phase == "download":
        assert len(ranges) == 2 and ranges[1] and int(ranges[1][6:-1]) > 0  # resumed, not restarted
    else:
        assert len(ranges) == 1  # the download had finished: not fetched again
    assert all(v.ok for v in verify_folder(out))


def test_a_video_page_is_fetched_through_yt_dlp(world, tmp_path):
    """A source URL that is a page (not a video file) goes to yt-dlp's extractors; here yt-dlp's
    generic extractor reads an HTML5 <video> page on loopback and picks the release's size."""
    import yt_dlp  # noqa: F401 - in the test extra
    rel, data = world
    page = ('<html><head><title>north 360</title></head><body><video controls>'
            '<source src="/north-small.mp4" type="video/mp4" width="128" height="64" label="64p">'
            '<source src="/north.mp4" type="video/mp4" width="256" height="128" label="128p">'
            '</video></body></html>').encode()
    quick = dataclasses.replace(FAST, ytdlp={"sleep_requests": 0, "sleep_interval": 0, "max_sleep_interval": 0,
                                             "retries": 1, "extractor_retries": 0, "cache_dir": False})
    with LoopbackServer() as srv:
        srv.add("/watch/north", page, content_type="text/html; charset=utf-8")
        srv.add("/north.mp4", data["north"])
        net = served(rel, srv, {n: f"/{n}.mp4" for n in NAMES})
        north = dataclasses.replace(net.sources["north"], url=srv.url("/watch/north"))
        net = dataclasses.replace(net, sources={**net.sources, "north": north})
        report = build(net, tmp_path / "orbit", clip_ids=["north-0"], cache_dir=tmp_path / "cache", fetch=quick)
        agents = {h.get("User-Agent") for _, p, h in srv.requests if p.startswith("/watch")}
        small = srv.gets("/north-small.mp4")
    assert report.ok and report.sources["north"]["provider"] == "yt-dlp"
    assert small == [] and agents == {""}  # the closest format, asked for with the empty user agent
    assert all(v.ok for v in verify_folder(tmp_path / "orbit"))


def _decoded(data: bytes, tmp: Path) -> list:
    from orbit_dataset.media.video import VideoReader

    tmp.write_bytes(data)
    with VideoReader(tmp) as reader:
        return [f.data.copy() for f in reader.frames(format="rgb24")]


def _encoded(frames, path: Path, fps: float = 30) -> bytes:
    from orbit_dataset.media.video import VideoWriter

    h, w = frames[0].shape[:2]
    with VideoWriter(path, w, h, fps) as writer:
        for f in frames:
            writer.write_rgb(f)
    return path.read_bytes()


@pytest.mark.parametrize("variant", ["offset", "eac"])
def test_offset_and_cubemap_downloads_are_corrected_then_clips_verify(world, tmp_path, variant):
    """A re-upload with three extra frames at its start is detected (+3 frames) and the clip is
    rendered from the shifted times; an equi-angular cubemap download (made by FFmpeg) is
    converted to equirectangular first. Either way the clip's per-frame fingerprints match."""
    rel, data = world
    frames = _decoded(data["west"], tmp_path / "orig.mp4")
    if variant == "offset":
        body = _encoded([frames[0]] * 3 + frames, tmp_path / "shifted.mp4")
    else:
        body = _encoded([ffmpeg_eac(f, 96) for f in frames], tmp_path / "eac.mp4")  # 288x192: YouTube's 3:2
    with LoopbackServer() as srv:
        srv.add("/west.mp4", body)
        net = served(rel, srv, {n: f"/{n}.mp4" for n in NAMES})
        report = build(net, tmp_path / "orbit", clip_ids=["west-0"], cache_dir=tmp_path / "cache", fetch=FAST)
    rec = report.sources["west"]
    assert report.ok, report.summary()
    if variant == "offset":
        assert rec["time_offset_s"] == pytest.approx(3 / 30) and rec["projection"] == "equirectangular"
    else:
        assert rec["projection"] == "eac-3x2" and rec["time_offset_s"] == 0
        assert not list((tmp_path / "cache" / "converted").glob("*.mp4"))  # deleted with the download
    assert all(v.ok for v in verify_folder(tmp_path / "orbit"))


def test_truncated_download_is_corrupt(world, tmp_path):
    rel, data = world
    with LoopbackServer() as srv:
        srv.add("/east.mp4", data["east"][: len(data["east"]) // 2])
        net = served(rel, srv, {n: f"/{n}.mp4" for n in NAMES})
        report = build(net, tmp_path / "orbit", clip_ids=["east-0"], cache_dir=tmp_path / "cache", fetch=FAST)
        assert report.unavailable["east"]["status"] == "corrupt", report.summary()
        assert "a rerun fetches it again" in report.unavailable["east"]["error"]
        assert not download_path(net.sources["east"], tmp_path / "cache").exists()
        srv.routes["/east.mp4"].body = data["east"]  # the host serves the whole file again
        again = build(net, tmp_path / "orbit", clip_ids=["east-0"], cache_dir=tmp_path / "cache", fetch=FAST)
    assert again.ok and again.sources["east"]["status"] == "ok"


def test_release_and_sources_from_the_hub_pinned_and_offline(world, tmp_path, monkeypatch, capsys):
    """`orbit build hf://ORG/REPO@SHA`: the release metadata and its hf:// sources come from a
    (fake, loopback) Hub at a pinned commit; file:// sources of a Hub release are refused; with
    HF_HUB_OFFLINE=1 the build runs from the cache without a request."""
    from tests.support.hub_server import FakeHub

    for var in ("HF_HUB_OFFLINE", "HF_TOKEN", "HUGGING_FACE_HUB_TOKEN"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf-home"))
    rel, data = world
    with FakeHub() as hub:
        vids = hub.commit("org/videos", {f"360/{n}.mp4": data[n] for n in ("north", "east")})
        sources = {n: dataclasses.replace(rel.sources[n], url=f"hf://datasets/org/videos@{vids}/360/{n}.mp4")
                   for n in ("north", "east")}
        sources["south"] = dataclasses.replace(rel.sources["south"], url=f"file://{tmp_path}/south.mp4")
        (tmp_path / "south.mp4").write_bytes(data["south"])
        hub_rel = dataclasses.replace(rel, name="hubrel", sources=sources,
                                      clips=tuple(c for c in rel.clips if c.source_id in sources))
        folder = write_release(hub_rel, tmp_path / "publish")
        meta = hub.commit("org/meta", {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()})
        fetch = dataclasses.replace(FAST, hub_endpoint=hub.endpoint)
        out = tmp_path / "orbit"
        report = build(f"hf://org/meta@{meta}", out, cache_dir=tmp_path / "cache", fetch=fetch)
        assert report.origin["commit"] == meta and report.origin["pinned"]
        assert sorted(r.clip_id for r in report.rendered) == ["east-0", "north-0"]
        assert report.unavailable["south"]["status"] == "not-allowed"  # a Hub release may not read local files
        assert main(["status", str(out)]) == 1
        assert f"at commit {meta}" in capsys.readouterr().out
        # the same folder again, offline: metadata from the cache, nothing re-fetched, nothing asked
        n = len(hub.requests)
        monkeypatch.setenv("HF_HUB_OFFLINE", "1")
        again = build(f"hf://org/meta@{meta}", out, cache_dir=tmp_path / "cache",
                      fetch=dataclasses.replace(fetch, allowed_kinds=("hf", "file")))
        assert len(hub.requests) == n
    assert sorted(r.clip_id for r in again.skipped) == ["east-0", "north-0"]
    assert [r.clip_id for r in again.rendered] == ["south-0"]  # allowed explicitly this time
    assert all(v.ok for v in verify_folder(out))


def test_a_crash_while_rendering_fails_that_source_only(world, tmp_path, monkeypatch):
    """A non-Orbit error inside one source's render (here a full disk raised by the encoder) fails
    that source's clips with a clear status; the other sources are built and served."""
    import errno

    import orbit_builder.render.group as group

    rel, data = world
    real = group.render_source

    def flaky(path, jobs, **kw):
        if any("east" in str(j.output) for j in jobs):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, jobs, **kw)

    monkeypatch.setattr(group, "render_source", flaky)  # where the group calls it
    with LoopbackServer() as srv:
        for n in ("north", "east"):
            srv.add(f"/{n}.mp4", data[n])
        net = served(rel, srv, {n: f"/{n}.mp4" for n in NAMES})
        out = tmp_path / "orbit"
        report = build(net, out, clip_ids=["north-0", "east-0"], cache_dir=tmp_path / "cache", fetch=FAST, workers=1)
    assert [r.clip_id for r in report.rendered] == ["north-0"]
    assert [r.clip_id for r in report.failed] == ["east-0"] and "disk is full" in report.failed[0].error
    assert report.rows == 1 and (out / "README.md").is_file()


def test_frames_for_built_clips_need_no_source_and_bad_inputs_fail_first(world, tmp_path):
    rel, data = world
    out, cache = tmp_path / "orbit", tmp_path / "cache"
    with LoopbackServer() as srv:
        srv.add("/north.mp4", data["north"])
        net = served(rel, srv, {n: f"/{n}.mp4" for n in NAMES})
        assert build(net, out, clip_ids=["north-0"], cache_dir=cache, fetch=FAST).ok
        del srv.routes["/north.mp4"]  # the source is gone now
        n = len(srv.requests)
        frames = build(net, out, clip_ids=["north-0"], cache_dir=cache, fetch=FAST, format="frames")
        assert frames.ok and [r.status for r in frames.results] == ["frames"] and len(srv.requests) == n
    assert frames.sources == {} and (out / "frames" / "net" / "north-0" / "000000.png").is_file()
    from orbit_dataset.errors import InvalidInputError, OrbitFileNotFoundError

    with pytest.raises(OrbitFileNotFoundError, match="--source-dir"):
        build(net, out, local_dir=tmp_path / "nowhere", cache_dir=cache)
    with pytest.raises(OrbitFileNotFoundError, match="--cookies"):
        build(net, out, cache_dir=cache, fetch=dataclasses.replace(FAST, ytdlp={"cookies": str(tmp_path / "none.txt")}))
    with pytest.raises(InvalidInputError, match="max_offset_frames"):
        build(net, out, cache_dir=cache, fetch=dataclasses.replace(FAST, max_offset_frames=-1))


def test_stale_partials_in_the_cache_are_cleaned(tmp_path):
    from orbit_builder.sources.cache import clean_stale_partials

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    (tmp_path / "synthetic").mkdir()
    (tmp_path / "converted").mkdir()
    stale = tmp_path / "synthetic" / f".street-1234.mp4.{pid}.partial"
    stale2 = tmp_path / "converted" / f".x.mp4.{pid}-140000-0a1b2c3d.partial"
    live = tmp_path / "converted" / f".y.mp4.{os.getpid()}.partial"
    part = tmp_path / "synthetic" / "street.mp4.part"
    for f in (stale, stale2, live, part):
        f.write_bytes(b"x")
    assert clean_stale_partials(tmp_path) == 2
    assert not stale.exists() and not stale2.exists() and live.exists() and part.exists()


def test_a_worker_that_raises_crashes_its_source_only_and_leaves_its_availability_alone(world, tmp_path,
                                                                                         monkeypatch):
    import orbit_builder.assemble.runner as build_mod
    from orbit_dataset.errors import OrbitError

    rel, data = world
    real = build_mod.run_subprocess

    def dying(release_dir, task, emit):
        if task.source_id == "east":
            raise OrbitError("the pool thread broke")
        return real(release_dir, task, emit)

    monkeypatch.setattr(build_mod, "run_subprocess", dying)
    with LoopbackServer() as srv:
        for n in ("north", "east"):
            srv.add(f"/{n}.mp4", data[n])
        net = served(rel, srv, {n: f"/{n}.mp4" for n in NAMES})
        report = build(net, tmp_path / "orbit", clip_ids=["north-0", "east-0"], cache_dir=tmp_path / "cache",
                       fetch=FAST, workers=2)
    assert [r.clip_id for r in report.rendered] == ["north-0"] and [r.clip_id for r in report.failed] == ["east-0"]
    crashed = report.failed[0]
    assert crashed.status == ClipStatus.CRASHED and crashed.cause.error_type == "OrbitError"
    assert report.missing == [] and "east" not in report.unavailable  # nothing says the source is unusable
    assert report.rows == 1


def test_a_full_disk_deep_in_a_cause_chain_is_reported_as_disk_full():
    """E.g. the encoder writing a cubemap conversion: VideoError from an ENOSPC OSError."""
    import errno

    from orbit_builder.render.outcome import as_orbit_error
    from orbit_dataset.errors import VideoError, source_status

    try:
        try:
            raise OSError(errno.ENOSPC, "No space left on device")
        except OSError as exc:
            raise VideoError("cannot write converted/x.mp4") from exc
    except VideoError as exc:
        mapped = as_orbit_error(exc)
    assert source_status(mapped) == "disk-full" and "converted/x.mp4" in str(mapped) and "--cache-dir" in str(mapped)
    assert source_status(as_orbit_error(VideoError("bad stream"))) == "error"
    assert source_status(as_orbit_error(KeyError("x"))) == "error"


INTERRUPT_SCRIPT = textwrap.dedent("""
    import sys
    from orbit_builder.assemble import build
    from orbit_builder.sources import FetchOptions
    release, out, cache = sys.argv[1:4]
    try:
        build(release, out, cache_dir=cache, workers=2, fetch=FetchOptions(http={"retries": 0}))
    except KeyboardInterrupt:
        sys.exit(130)
""")


def test_ctrl_c_with_worker_processes_stops_at_once_and_keeps_what_finished(world, tmp_path):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) during a build with
    two workers: no queued source starts, the running workers stop, the finished clip is kept."""
    from orbit_dataset.dataset.layout import Manifest

    rel, data = world
    script = tmp_path / "interrupt_me.py"
    script.write_text(INTERRUPT_SCRIPT)
    out, cache = tmp_path / "orbit", tmp_path / "cache"
    with LoopbackServer() as srv:
        srv.add("/north.mp4", data["north"])
        for n in ("east", "south", "west"):
            srv.add(f"/{n}.mp4", data[n], rate=1000)  # ~40 s each
        folder = write_release(served(rel, srv, {n: f"/{n}.mp4" for n in NAMES}), tmp_path / "release")
        proc = subprocess.Popen([sys.executable, str(script), str(folder), str(out), str(cache)],
                                env={**os.environ, "PYTHONPATH": str(REPO)}, start_new_session=True)
        try:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and proc.poll() is None:
                try:
                    if "north-0" in Manifest.load(out).config("net").clips:
                        break
                except Exception:  # noqa: BLE001 - not written yet
                    pass
                time.sleep(0.05)
            assert proc.poll() is None, "the build ended before it could be interrupted"
            t0 = time.monotonic()
            os.killpg(proc.pid, signal.SIGINT)
            rc = proc.wait(20)
            took = time.monotonic() - t0
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
        gets = {n: len(srv.gets(f"/{n}.mp4")) for n in NAMES}
    assert rc == 130 and took < 10, (rc, took)
    assert sum(gets.values()) <= 3, gets  # north + the one slow source running beside it (+1 started late)
    assert list(Manifest.load(out).config("net").clips) == ["north-0"]
    assert not subprocess.run(["pgrep", "-f", re.escape(f"{WORKER_CODE} {folder}")], capture_output=True).stdout


def test_frames_for_built_clips_survive_an_unavailable_source_and_a_new_clip(world, tmp_path):
    """--format frames for a built clip and a new clip of the same source, the source gone: the
    new clip is missing, the built one still gets its image folder (from its own video)."""
    rel, data = world
    two = dataclasses.replace(rel, clips=rel.clips + (synthetic_clip("north-1", rel.sources["north"], range(0, 6),
                                                                     77),))
    out, cache = tmp_path / "orbit", tmp_path / "cache"
    with LoopbackServer() as srv:
        srv.add("/north.mp4", data["north"])
        net = served(two, srv, {n: f"/{n}.mp4" for n in NAMES})
        assert build(net, out, clip_ids=["north-0"], cache_dir=cache, fetch=FAST).ok
        del srv.routes["/north.mp4"]
        report = build(net, out, clip_ids=["north-0", "north-1"], cache_dir=cache, fetch=FAST, format="frames")
    assert {r.clip_id: r.status for r in report.results} == {"north-0": ClipStatus.FRAMES,
                                                               "north-1": ClipStatus.MISSING_SOURCE}
    assert [r.clip_id for r in report.missing] == ["north-1"]
    assert (out / "frames" / "net" / "north-0" / "000000.png").is_file()
    assert (out / "videos" / "net" / "north-0.mp4").is_file()


def test_a_damaged_kept_download_is_fetched_again_once_and_a_second_failure_stops_it(world, tmp_path):
    rel, data = world
    keep = dataclasses.replace(FAST, keep_sources=True)
    out, cache = tmp_path / "orbit", tmp_path / "cache"
    with LoopbackServer() as srv:
        srv.add("/north.mp4", data["north"])
        net = served(rel, srv, {n: f"/{n}.mp4" for n in NAMES})
        assert build(net, out, clip_ids=["north-0"], cache_dir=cache, fetch=keep).ok
        kept = download_path(net.sources["north"], cache)
        video = out / "videos" / "net" / "north-0.mp4"

        def damage():
            kept.write_bytes(data["north"][: len(data["north"]) // 2])
            video.unlink()  # the clip must be rendered again: the source is needed

        damage()
        healed = build(net, out, clip_ids=["north-0"], cache_dir=cache, fetch=keep)
        assert healed.ok and [r.clip_id for r in healed.rendered] == ["north-0"], healed.summary()
        assert len(healed.notes) == 1 and len(srv.gets("/north.mp4")) == 2  # fetched once more, said so
        assert kept.read_bytes() == data["north"]

        damage()
        srv.routes["/north.mp4"].body = data["north"][: len(data["north"]) // 2]  # the host's copy is bad too
        stopped = build(net, out, clip_ids=["north-0"], cache_dir=cache, fetch=keep)
    (res,) = stopped.results
    assert res.status == ClipStatus.SOURCE_REFUSED and res.cause.source_status == "corrupt"
    assert len(stopped.notes) == 1 and len(srv.gets("/north.mp4")) == 3  # one more attempt, not a loop
