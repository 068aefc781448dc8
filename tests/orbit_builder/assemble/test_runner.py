"""orbit_builder.assemble end to end: build a tiny release, load it with `datasets`, resume, lock, staleness."""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import datasets
import numpy as np
import pytest

from orbit_builder.assemble.runner import build
from orbit_builder.assemble.state import FolderLock
from orbit_builder.assemble.verify import verify_folder
from orbit_builder.render.clip_check import check_clip_video
from orbit_dataset.dataset.layout import FRAME_NAME
from orbit_dataset.dataset.render_keys import missing_clips
from orbit_dataset.errors import BuildLockedError, InvalidInputError, UnknownTagError
from orbit_dataset.media.video import VideoReader
from orbit_dataset.release.io import write_release
from tests.support.paths import REPO
from tests.support.tiny_release import tiny


@pytest.fixture(scope="module")
def rel():
    return tiny()[0]


@pytest.fixture(scope="module")
def cache():
    return tiny()[1] / "cache"


@pytest.fixture(scope="module")
def built(rel, cache, tmp_path_factory):
    out = tmp_path_factory.mktemp("built") / "orbit"
    report = build(rel, out, cache_dir=cache)
    return out, report


def load(path, config="tiny", **kw):
    kw.setdefault("cache_dir", str(Path(path).parent / "hf-cache"))
    return datasets.load_dataset(str(path), config, **kw)


def sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def test_build_writes_videos_rows_and_card(built, rel):
    out, report = built
    assert report.ok and len(report.rendered) == 4 and report.rows == 4
    # two sources, each decoded once: 22 + 12 distinct source frames for 48 clip frames
    assert report.source_frames == 30 + 12 and report.clip_frames == 48
    for clip in rel.clips:
        assert (out / "videos" / "tiny" / f"{clip.id}.mp4").is_file()
    card = (out / "README.md").read_text()
    assert "config_name: tiny" in card and f"render fingerprint {report.render_fingerprint}" in card
    assert "CC-BY-4.0" in card and "ORBIT++" in card and "street-a" in card
    shards = list((out / "data" / "tiny").glob("*/test-*.parquet"))
    assert len(shards) == 1 and shards[0].parent.name == report.render_fingerprint[:16]


def test_every_feature_type_and_shape(built, rel):
    out, _ = built
    ds = load(out, split="test")
    f = ds.features
    assert type(f["world_from_camera"]).__name__ == "Array3D" and f["world_from_camera"].shape == (None, 4, 4)
    assert type(f["K"]).__name__ == "Array2D" and f["K"].shape == (3, 3)
    assert f["tags"].feature.names == list(rel.tag_vocabulary)
    assert {f[f"tag_{t}"].dtype for t in rel.tag_vocabulary} == {"bool"}
    for row in ds:
        clip = rel.clip(row["clip_id"])
        n = clip.n_frames
        poses = np.asarray(row["world_from_camera"])
        assert poses.shape == (n, 4, 4)
        np.testing.assert_array_equal(poses, clip.world_from_camera())  # float64, exact
        np.testing.assert_array_equal(np.asarray(row["K"]), clip.K)
        np.testing.assert_allclose(row["timestamps"], np.arange(n) / clip.fps)
        np.testing.assert_allclose(row["source_times"], clip.source_times)
        assert (row["width"], row["height"], row["n_frames"]) == (clip.width, clip.height, n)
        assert row["hfov_deg"] == pytest.approx(clip.hfov_deg)
        assert [rel.tag_vocabulary[t] for t in row["tags"]] == list(clip.tags)
        assert all(row[f"tag_{t}"] == (t in clip.tags) for t in rel.tag_vocabulary)
        assert row["rotation_mode"] == clip.mode and row["noise_level"] == clip.noise
        assert row["split"] == "test" and row["source_id"] == clip.source_id
        assert row["license"] == "CC-BY-4.0" and row["attribution"].startswith("orbit-dataset synthetic")
        assert not os.path.isabs(row["video"]) and (out / row["video"]).is_file() and row["frames_dir"] is None


def test_load_by_folder_name_from_cwd_filters_and_streaming(built, monkeypatch):
    out, _ = built
    monkeypatch.chdir(out.parent)
    cache = str(out.parent / "hf-cache")
    ds = datasets.load_dataset("orbit", "tiny", split="test", cache_dir=cache)
    assert sorted(ds["clip_id"]) == ["a-crowd", "a-light", "a-plain", "b-fluid"]
    crowd = datasets.load_dataset("orbit", "tiny", split="test", cache_dir=cache, filters=[("tag_crowd", "==", True)])
    assert sorted(crowd["clip_id"]) == ["a-crowd", "b-fluid"]
    stream = datasets.load_dataset("orbit", "tiny", split="test", streaming=True)
    assert sorted(r["clip_id"] for r in stream) == sorted(ds["clip_id"])


def test_resume_skips_verified_clips(built, rel, cache):
    out, first = built
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and ".lock" not in p.name}
    report = build(rel, out, cache_dir=cache)
    assert len(report.skipped) == 4 and report.source_frames == 0
    assert report.render_fingerprint == first.render_fingerprint
    after = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and ".lock" not in p.name}
    assert after == before  # nothing rewritten
    assert missing_clips(out, rel, rel.clips) == []
    video = out / "videos" / "tiny" / "a-plain.mp4"
    os.utime(video, ns=(video.stat().st_atime_ns, video.stat().st_mtime_ns + 10**9))  # a copy without -p
    again = build(rel, out, cache_dir=cache)
    assert len(again.skipped) == 4  # same bytes: recognised by SHA-256, not re-rendered


def test_filter_by_challenge_before_decoding(rel, cache, tmp_path):
    report = build(rel, tmp_path / "orbit", challenges=["fluid"], cache_dir=cache)
    assert [r.clip_id for r in report.results] == ["b-fluid"]
    assert report.source_frames == 12  # only b-fluid's frames of source canal-b were decoded
    # the clip and its frame record (hidden; orbit verify --exact reads it)
    assert sorted(p.name for p in (tmp_path / "orbit" / "videos" / "tiny").iterdir()) == [".b-fluid.mp4.frames.json",
                                                                                     "b-fluid.mp4"]
    assert load(tmp_path / "orbit", split="test")["clip_id"] == ["b-fluid"]
    with pytest.raises(UnknownTagError):
        build(rel, tmp_path / "orbit", challenges=["rain"], cache_dir=cache)
    with pytest.raises(InvalidInputError, match="no clip"):
        build(rel, tmp_path / "orbit", split="train", cache_dir=cache)
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "README.md").write_text("my project")
    with pytest.raises(InvalidInputError, match="not empty"):
        build(rel, tmp_path / "elsewhere", cache_dir=cache)


def test_stale_cache_rebuild_with_other_clips(rel, cache, tmp_path):
    out = tmp_path / "orbit"
    build(rel, out, clip_ids=["a-crowd"], cache_dir=cache)
    assert load(out, split="test")["clip_id"] == ["a-crowd"]
    build(rel, out, clip_ids=["a-plain"], cache_dir=cache, prune=True)
    assert load(out, split="test")["clip_id"] == ["a-plain"]  # not the cached a-crowd row
    assert not (out / "videos" / "tiny" / "a-crowd.mp4").exists()
    build(rel, out, clip_ids=["a-crowd"], cache_dir=cache)  # without prune, built clips accumulate
    assert sorted(load(out, split="test")["clip_id"]) == ["a-crowd", "a-plain"]
    assert len(list((out / "data" / "tiny").iterdir())) == 1  # old shard folders are gone


def test_rerender_is_bit_identical(built, rel, cache, tmp_path):
    out, _ = built
    build(rel, tmp_path / "again", cache_dir=cache, workers=2)
    for clip in rel.clips:
        rel_path = Path("videos") / "tiny" / f"{clip.id}.mp4"
        assert sha(out / rel_path) == sha(tmp_path / "again" / rel_path)


def test_format_frames_adds_image_folders(built, rel, cache, tmp_path):
    out = tmp_path / "orbit"
    build(rel, out, clip_ids=["a-light"], cache_dir=cache)
    report = build(rel, out, clip_ids=["a-light"], cache_dir=cache, format="frames")
    assert [r.status for r in report.results] == ["frames"] and report.source_frames == 0
    row = load(out, split="test")[0]
    folder = out / row["frames_dir"]
    names = sorted(p.name for p in folder.iterdir())
    assert names == [FRAME_NAME.format(i) for i in range(12)]
    import cv2

    with VideoReader(out / row["video"]) as r:
        first = next(r.frames()).data
    np.testing.assert_array_equal(cv2.cvtColor(cv2.imread(str(folder / names[0])), cv2.COLOR_BGR2RGB), first)


def test_tampered_clip_fails_verification(built, rel):
    out, _ = built
    good = check_clip_video(out / "videos" / "tiny" / "a-crowd.mp4", rel.clip("a-crowd"))
    assert good.ok and good.match_fraction >= 0.9
    # b-fluid's video has the frame count of a-crowd but other pixels
    bad = check_clip_video(out / "videos" / "tiny" / "b-fluid.mp4", rel.clip("a-crowd"))
    assert not bad.ok and "fingerprints" in bad.problem


def test_lock_refuses_a_concurrent_build(rel, cache, tmp_path):
    out = tmp_path / "orbit"
    with FolderLock(out):
        with pytest.raises(BuildLockedError, match=str(os.getpid())):
            build(rel, out, clip_ids=["a-crowd"], cache_dir=cache)
    # wait=True blocks until the holder releases it
    holder = FolderLock(out).__enter__()
    threading.Timer(0.5, holder.__exit__, args=(None, None, None)).start()
    t0 = time.monotonic()
    report = build(rel, out, clip_ids=["a-crowd"], cache_dir=cache, wait=True)
    assert report.ok and time.monotonic() - t0 >= 0.4


KILL_SCRIPT = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from orbit_builder.assemble import build
    from orbit_dataset.release import load_release
    release, out, cache, marker = sys.argv[1:5]
    def slow(ev):
        if ev.kind == "frames":
            Path(marker).touch()
            time.sleep(0.5)
    build(load_release(release), out, cache_dir=cache, progress=slow, workers=1)
""")

ORPHAN_SCRIPT = textwrap.dedent("""
    import os, sys, time
    from pathlib import Path
    from orbit_builder.assemble import build
    from orbit_dataset.release import load_release
    release, out, cache, marker = sys.argv[1:5]
    def started(ev):
        if ev.kind == "source":
            kids = [k for t in Path(f"/proc/{os.getpid()}/task").iterdir() for k in (t / "children").read_text().split()]
            Path(marker).write_text(" ".join(kids))
            time.sleep(30)
    build(load_release(release), out, cache_dir=cache, progress=started, workers=2)
""")


def test_kill_9_mid_clip_then_resume(rel, cache, tmp_path):
    folder = write_release(rel, tmp_path / "release")
    out, marker = tmp_path / "orbit", tmp_path / "started"
    script = tmp_path / "kill_me.py"
    script.write_text(KILL_SCRIPT)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, str(script), str(folder), str(out), str(cache), str(marker)], env=env)
    try:
        deadline = time.monotonic() + 60
        while not marker.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert marker.exists(), "the build never started rendering"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    videos = out / "videos" / "tiny"
    visible = [p for p in videos.iterdir() if not p.name.startswith(".")] if videos.exists() else []
    assert visible == []  # the first source's clips were mid-render: none is visible
    assert not (out / "README.md").exists()
    report = build(rel, out, cache_dir=cache)
    assert report.ok and len(report.rendered) == 4
    assert not [p for p in videos.iterdir() if ".partial" in p.name]  # partial files cleaned
    assert sorted(p.name for p in videos.iterdir() if p.name.startswith(".")) == sorted(
        f".{c.id}.mp4.frames.json" for c in rel.clips)  # and every clip has its frame record
    assert sorted(load(out, split="test")["clip_id"]) == [c.id for c in sorted(rel.clips, key=lambda c: c.id)]


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "State:\tZ" not in state


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc")
def test_worker_processes_die_with_a_killed_build(rel, cache, tmp_path):
    folder = write_release(rel, tmp_path / "release")
    out, marker = tmp_path / "orbit", tmp_path / "pids"
    script = tmp_path / "orphans.py"
    script.write_text(ORPHAN_SCRIPT)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, str(script), str(folder), str(out), str(cache), str(marker)], env=env)
    try:
        deadline = time.monotonic() + 60
        while not (marker.exists() and marker.read_text()) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        pids = [int(p) for p in marker.read_text().split()]
        assert pids  # the worker processes rendering the two sources
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    deadline = time.monotonic() + 5
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(p) for p in pids)
    time.sleep(0.3)
    videos = out / "videos" / "tiny"
    assert not [p for p in videos.iterdir() if not p.name.startswith(".")] if videos.exists() else True


# --------------------------------------------------------------------------- progress without a terminal


def test_progress_lines_when_stderr_is_no_terminal(rel, cache, tmp_path, capsys):
    """CI, nohup, SLURM: bars would be hidden, so each source and each finished clip is one line."""
    report = build(rel, tmp_path / "orbit", clip_ids=["a-crowd", "b-fluid"], cache_dir=cache, progress=True,
                   workers=1)
    assert report.ok
    cap = capsys.readouterr()
    lines = cap.err.splitlines()
    assert cap.out == "" and "orbit build: 2 clip(s) to render, 0 already built" in lines
    assert "orbit build: source street-a: fetching and checking it" in lines
    assert sorted(line.split("] ")[1] for line in lines if line.startswith("orbit build: [")) == [
        "clip a-crowd: rendered", "clip b-fluid: rendered"]
    assert sum(line.startswith("orbit build: [2/2] ") for line in lines) == 1


def test_line_progress_throttles_frames_and_bars_stay_for_terminals():
    import io

    from orbit_builder.progress import BuildEvent, LineProgress, TqdmProgress, reporter

    now = [0.0]
    out = io.StringIO()
    p = LineProgress(out, interval=10.0, clock=lambda: now[0])
    p(BuildEvent("plan", total=1, done=0))
    p(BuildEvent("source", source_id="s", total=300))
    for i in range(1, 301):
        now[0] = i * 0.1  # 30 s of decoding: a line at 10, 20 and 30 s, not one per frame
        p(BuildEvent("frames", source_id="s", done=i))
    p(BuildEvent("clip", clip_id="c", status="rendered"))
    lines = out.getvalue().splitlines()
    assert [line for line in lines if "source frames" in line and "/" in line] == [
        "orbit build: source s: 100/300 source frames", "orbit build: source s: 200/300 source frames",
        "orbit build: source s: 300/300 source frames"]
    assert lines[-1] == "orbit build: [1/1] clip c: rendered"

    class Tty(io.StringIO):
        def isatty(self):
            return True

    assert isinstance(reporter(True, stream=Tty()), TqdmProgress)
    assert isinstance(reporter(True, stream=io.StringIO()), LineProgress)


def test_synthetic_sources_report_their_render_progress(rel, tmp_path):
    """A synthetic:// source rendered into an empty cache sends (frames done, in all) as it goes:
    the bar (or line) that fills the wait before its clips start."""
    events = []
    report = build(rel, tmp_path / "orbit", clip_ids=["a-crowd"], cache_dir=tmp_path / "fresh-cache",
                   progress=events.append, workers=1)
    assert report.ok
    synth = [(e.done, e.total) for e in events if e.kind == "synthesize"]
    src = rel.sources[rel.clip("a-crowd").source_id]
    n = round(src.fps * src.duration_s)
    assert synth == [(i, n) for i in range(1, n + 1)]
    kinds = [e.kind for e in events]
    assert kinds.index("fetch") < kinds.index("synthesize") < kinds.index("source")


def test_line_progress_of_a_synthetic_render_is_throttled():
    import io

    from orbit_builder.progress import BuildEvent, LineProgress

    now = [0.0]
    out = io.StringIO()
    p = LineProgress(out, interval=10.0, clock=lambda: now[0])
    p(BuildEvent("fetch", source_id="s"))
    for i in range(1, 301):
        now[0] = i * 0.1
        p(BuildEvent("synthesize", source_id="s", done=i, total=300))
    assert [line for line in out.getvalue().splitlines() if "rendered" in line] == [
        "orbit build: source s: rendered 100/300 frames of the synthetic world",
        "orbit build: source s: rendered 200/300 frames of the synthetic world",
        "orbit build: source s: rendered 300/300 frames of the synthetic world"]


def test_summary_calls_clips_of_an_unusable_source_missing_not_failed(tmp_path):
    from orbit_builder.assemble.runner import BuildReport, ClipResult
    from orbit_builder.render.outcome import Cause, ClipStatus

    gone = Cause("fetch", "SourceRemovedError", "gone", source_status="removed", source_id="s2")
    bad = Cause("verify", "ClipVerificationError", "3 of 10 frames match", source_id="s1")
    report = BuildReport(out=tmp_path, config="tiny", results=[
        ClipResult("a", ClipStatus.RENDERED, source_id="s1"),
        ClipResult("b", ClipStatus.MISSING_SOURCE, gone, source_id="s2"),
        ClipResult("c", ClipStatus.MISSING_SOURCE, gone, source_id="s2"),
        ClipResult("d", ClipStatus.REFUSED, bad, source_id="s1"),
    ], sources={"s1": {"status": "ok"}, "s2": {"status": "removed", "error": "gone"}})
    assert [r.clip_id for r in report.missing] == ["b", "c"] and len(report.failed) == 3 and not report.ok
    assert report.counts() == {ClipStatus.MISSING_SOURCE: 2, ClipStatus.REFUSED: 1}
    listed = [line.split()[1].rstrip(":") for line in report.summary().splitlines()[1:] if line.startswith("  REFUSED")]
    assert listed == ["d"]  # the missing clips are covered by their source's line, not listed one by one


def _worker_pid(source_id: str) -> int | None:
    """The pid of this process's build worker rendering ``source_id`` (from /proc)."""
    from orbit_builder.render.transport import WORKER_CODE

    for proc in Path("/proc").iterdir():
        try:
            stat = (proc / "stat").read_text()
            args = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == os.getpid() and WORKER_CODE.encode() in args and f'"source_id": "{source_id}"'.encode() in b" ".join(
                args):
            return int(proc.name)
    return None


def test_a_worker_killed_by_a_signal_reads_as_crashed_and_the_next_run_rebuilds_it(rel, cache, tmp_path, capsys):
    """SIGSEGV in the worker rendering canal-b: its clip is crashed (with the signal and the
    stage), not missing; its source is not marked unusable; the advice is to re-run; it does."""
    from orbit_builder.render.outcome import ADVICE, ClipStatus
    from orbit_dataset.cli import main

    out = tmp_path / "orbit"
    killed = []

    def progress(ev):
        if ev.kind == "source" and ev.source_id == "canal-b" and not killed:
            pid = _worker_pid("canal-b")
            assert pid is not None
            os.kill(pid, signal.SIGSEGV)
            killed.append(pid)

    report = build(rel, out, cache_dir=cache, workers=2, progress=progress)
    assert killed
    (crash,) = report.failed
    assert crash.clip_id == "b-fluid" and crash.status == ClipStatus.CRASHED
    assert crash.cause.signal == "SIGSEGV" and crash.cause.exit_code == -signal.SIGSEGV
    assert crash.cause.stage == "render"
    assert report.missing == [] and report.unavailable == {} and len(report.rendered) == 3
    assert "SIGSEGV" in crash.error and not crash.error.rstrip().endswith(":")
    assert report.counts() == {ClipStatus.CRASHED: 1}
    from orbit_builder.assemble.status import config_status

    assert config_status(out, "tiny").missing == {"b-fluid": "crashed (SIGSEGV)"}  # orbit status says so too

    again = build(rel, out, cache_dir=cache, workers=2)
    assert again.ok and [r.clip_id for r in again.rendered] == ["b-fluid"] and len(again.skipped) == 3
    assert main(["status", str(out)]) == 0
    # the advice fits the cause: a crash is re-run; --source-dir only for a source that could not be fetched
    assert "--source-dir" not in ADVICE[ClipStatus.CRASHED] and "--source-dir" in ADVICE[ClipStatus.MISSING_SOURCE]


def test_a_truncated_cached_source_heals_itself_within_the_same_build(rel, cache, tmp_path):
    """The synthetic render of street-a cut to half its size after a build: the next build of
    another clip of it moves the damaged file aside, renders the source again, says so, builds."""
    from orbit_builder.sources.cache import synthetic_cache_path

    own = tmp_path / "cache"
    shutil.copytree(cache, own)
    out = tmp_path / "orbit"
    assert build(rel, out, cache_dir=own, clip_ids=["a-plain"]).ok
    cached = synthetic_cache_path(rel.sources["street-a"], own)
    good = cached.read_bytes()
    cached.write_bytes(good[: len(good) // 2])
    report = build(rel, out, cache_dir=own, clip_ids=["a-crowd", "a-light"])
    assert report.ok and sorted(r.clip_id for r in report.rendered) == ["a-crowd", "a-light"], report.summary()
    assert len(report.notes) == 1 and "street-a" in report.notes[0]  # a line says so
    assert cached.read_bytes() == good  # rendered again: the same bytes
    assert (own / "damaged" / cached.name).stat().st_size == len(good) // 2  # the damaged copy, moved aside
    assert all(v.ok for v in verify_folder(out))


def test_a_mistyped_build_option_is_refused_before_anything_is_written(rel, tmp_path):
    from orbit_builder.assemble.runner import BuildConfig

    out = tmp_path / "orbit"
    with pytest.raises(InvalidInputError) as err:
        build(rel, out, clip_idz=["a-plain"])
    assert "clip_idz" in str(err.value)
    with pytest.raises(InvalidInputError) as err:
        build(rel, out, fetch={"http": {"retires": 1}})
    assert "retires" in str(err.value)
    with pytest.raises(InvalidInputError):
        BuildConfig(engine="spark")
    assert not out.exists()
