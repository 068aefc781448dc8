"""builder/annotate/catalog/run.py (+ engine.py, worker.py, report.py): orbit annotate --catalog end to end.

A catalogue of four small videos: a synthetic street of 24 frames (two chunks of 12), a canal of 12,
a dark one (refused: too dark) and a local file whose SHA-256 is not the catalogue's (not usable).
128 px faces, stride 2, one thread per chunk, no cross-validation: a chunk takes about two seconds.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import signal
import threading
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from orbit_builder.annotate.catalog.run import annotate_catalogue
from orbit_builder.annotate.config import AnnotateConfig
from orbit_dataset.cli import main
from orbit_dataset.release.io import load_release
from orbit_dataset.synthetic import parse_synthetic_url, trajectory
from orbit_dataset.trajectories.files import read_trajectory

pytestmark = pytest.mark.slow

STREET = "synthetic://street?seed=7&w=512&h=256&fps=6&frames=24&tags=none"
CANAL = "synthetic://canal?seed=8&w=512&h=256&fps=6&frames=12&tags=none"
DARK = "synthetic://dark?seed=7&w=512&h=256&fps=6&frames=12&tags=none&gain=0.03"
CONFIG = AnnotateConfig(face_size=128, stride=2, workers=1, cross_validation=False, seed=0)
CHUNK = 12
DONE_CHUNKS = ("street/k00", "street/k01", "canal/k00")


def _height(url):
    return parse_synthetic_url(url).resolved().camera_height_m


@pytest.fixture(scope="module")
def catalogue(tmp_path_factory):
    folder = tmp_path_factory.mktemp("catalogue")
    (folder / "junk.mp4").write_bytes(b"not the video the catalogue names")
    path = folder / "videos.csv"
    path.write_text("video,sha256,camera_height,license,attribution,tags,name\n"
                    f"{STREET},,{_height(STREET)},CC0-1.0,orbit synthetic,crowd,street\n"
                    f"{CANAL},,{_height(CANAL)},CC0-1.0,orbit synthetic,,canal\n"
                    f"{DARK},,1.6,CC0-1.0,orbit synthetic,,dark\n"
                    f"junk.mp4,{'0' * 64},1.6,CC0-1.0,someone,,junk\n")
    return path


@pytest.fixture(scope="module")
def cluster():
    ray = pytest.importorskip("ray")
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def local_run(catalogue, tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "gt"
    return annotate_catalogue(catalogue, out, CONFIG, chunk_frames=CHUNK, engine="local", jobs=2)


def _tums(out) -> dict:
    return {str(p.relative_to(out)): p.read_bytes() for key in DONE_CHUNKS
            for p in sorted((out / key).glob("**/*.tum"))}


def _catalogue(out) -> dict:
    return {v["name"]: v for v in json.loads((out / "catalogue.json").read_text())["videos"]}


def test_local_and_ray_give_identical_trajectories_and_the_same_catalogue(local_run, catalogue, cluster, tmp_path):
    on_ray = annotate_catalogue(catalogue, tmp_path / "ray", CONFIG, chunk_frames=CHUNK, engine="ray", jobs=2)
    local = _tums(local_run.out)
    assert len(local) == 6  # trajectory.tum + segments/00.tum of each of the three done chunks
    assert _tums(on_ray.out) == local
    for run in (local_run, on_ray):
        videos = _catalogue(run.out)
        assert {n: v["status"] for n, v in videos.items()} == {"street": "done", "canal": "done", "dark": "refused",
                                                               "junk": "unfetchable"}
        assert [(c["chunk"], c["range"]["first"], c["frames"]) for c in videos["street"]["chunks"]] == [
            ("k00", 0, 12), ("k01", 12, 12)]
        assert run.exit_status == 1  # not everything is done: the summary says which
    assert on_ray.book.videos["street"].chunks["k00"]["worker_pid"] != os.getpid()


def test_each_chunk_is_the_ground_truth_of_its_frames(local_run):
    """Each chunk's trajectory against the synthetic world's exact one (rotations relative to the chunk's first
    frame: independent of the chunk's own gravity alignment and scale)."""
    for key, url in (("street/k00", STREET), ("street/k01", STREET), ("canal/k00", CANAL)):
        tum = read_trajectory(local_run.out / key / "trajectory.tum")
        t, w = trajectory(parse_synthetic_url(url))
        idx = np.round(tum.timestamps * 6).astype(int)
        assert len(idx) == 12 and idx[0] == (12 if key.endswith("k01") else 0)
        est = Rotation.from_matrix(tum.poses[:, :3, :3])
        gt = Rotation.from_matrix(w[idx, :3, :3])
        err = ((est[0].inv() * est) * (gt[0].inv() * gt).inv()).magnitude()
        assert np.degrees(err).max() < 0.5, key


def test_a_refused_and_an_unusable_video_are_recorded_with_their_causes(local_run):
    videos = _catalogue(local_run.out)
    (dark,) = videos["dark"]["chunks"]
    assert dark["status"] == "refused" and dark["cause"]["refusal"] == "too_dark"
    assert dark["cause"]["error_type"] == "VideoTooDarkError" and "too dark" in dark["cause"]["text"]
    assert (local_run.out / "dark" / "k00" / "chunk.json").is_file()  # the verdict is kept: a rerun skips it
    junk = videos["junk"]
    assert junk["status"] == "unfetchable" and junk["chunks"] == []
    assert junk["cause"]["source_status"] == "checksum-mismatch"
    assert junk["cause"]["error_type"] == "ChecksumMismatchError"
    summary = (local_run.out / "summary.txt").read_text()
    assert "dark: refused" in summary and "refused (too_dark)" in summary and "junk: unfetchable" in summary
    assert "not everything is done" in summary


def test_the_recipe_goes_to_release_author_and_then_orbit_build(local_run, tmp_path):
    recipe = json.loads((local_run.out / "recipe.json").read_text())
    assert [s["id"] for s in recipe["sources"]] == ["street-k00-s00", "street-k01-s00", "canal-k00-s00"]
    assert recipe["sources"][0]["tags"] == ["crowd"] and "tags" not in recipe["sources"][2]
    rel, data, cache = tmp_path / "release", tmp_path / "data", tmp_path / "cache"
    assert main(["release", "author", "--recipe", str(local_run.out / "recipe.json"), "--out", str(rel),
                 "--cache", str(cache), "--no-progress"]) == 0
    release = load_release(rel)
    assert sorted(release.sources) == ["canal-k00-s00", "street-k00-s00", "street-k01-s00"]
    for clip in release.clips:  # each clip's GT is its chunk's trajectory, on the source timeline
        key = "/".join(clip.source_id.split("-")[:2])
        tum = read_trajectory(local_run.out / key / "segments" / "00.tum")
        idx = np.searchsorted(tum.timestamps, np.asarray(clip.source_times) - 1e-6)
        np.testing.assert_allclose(tum.timestamps[idx], clip.source_times, atol=1e-6)
        np.testing.assert_allclose(clip.world_from_rig, tum.poses[idx], atol=1e-6)
    assert main(["build", str(rel), "--out", str(data), "--cache-dir", str(cache), "--workers", "1", "--quiet"]) == 0


class _Killer(threading.Thread):
    """SIGKILL the worker annotating chunk ``chunk`` of ``video`` once its hidden partial folder holds the cut
    faces (mid-run); meanwhile check that the chunk's final folder is never there without its record."""

    def __init__(self, out, video, chunk):
        super().__init__(daemon=True)
        self.folder, self.chunk = out / video, chunk
        self.pattern = re.compile(rf"^\.{chunk}\.partial-(\d+)$")
        self.killed: dict = {}
        self.incomplete_final: list = []
        self.stop = threading.Event()

    def run(self):
        while not self.stop.is_set():
            final = self.folder / self.chunk
            if final.is_dir() and not (final / "chunk.json").is_file():
                self.incomplete_final.append(sorted(p.name for p in final.iterdir()))
            if not self.killed and self.folder.is_dir():
                for name in os.listdir(self.folder):
                    m = self.pattern.match(name)
                    if m and (self.folder / name / "work" / "images").is_dir():
                        self.killed.update(pid=int(m.group(1)), final_existed=final.exists(), partial=name)
                        os.kill(int(m.group(1)), signal.SIGKILL)
                        break
            time.sleep(0.002)

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.join(5)


def test_a_killed_ray_task_runs_again_and_no_partial_chunk_is_ever_visible(catalogue, cluster, tmp_path):
    one = tmp_path / "one.csv"
    one.write_text("video,camera_height,license,attribution,name\n"
                   f"{STREET},{_height(STREET)},CC0-1.0,orbit synthetic,street\n")
    out = tmp_path / "gt"
    with _Killer(out, "street", "k00") as killer:
        run = annotate_catalogue(one, out, CONFIG, chunk_frames=24, engine="ray", jobs=2)
    assert killer.killed, "no chunk was seen mid-run"
    assert killer.killed["final_existed"] is False and killer.incomplete_final == []
    record = run.book.videos["street"].chunks["k00"]
    assert record["status"] == "done" and record["worker_pid"] != killer.killed["pid"]  # Ray's retry finished it
    assert run.exit_status == 0
    assert sorted(p.name for p in (out / "street").iterdir()) == ["k00"]  # the killed attempt's folder is gone


def test_resume_redoes_only_a_killed_chunk_and_force_redoes_all(local_run, catalogue, tmp_path):
    two = tmp_path / "two.csv"
    rows = catalogue.read_text().splitlines()[:3]  # street and canal
    two.write_text("\n".join(rows) + "\n")
    out = tmp_path / "gt"
    with _Killer(out, "street", "k01") as killer:
        first = annotate_catalogue(two, out, CONFIG, chunk_frames=CHUNK, engine="local", jobs=1)
    assert killer.killed and killer.killed["final_existed"] is False and killer.incomplete_final == []
    k01 = first.book.videos["street"].chunks["k01"]
    assert k01["status"] == "crashed" and k01["cause"]["signal"] == "SIGKILL"
    assert first.exit_status == 1 and not (out / "street" / "k01").exists()
    assert _catalogue(out)["street"]["status"] == "partial"
    assert "street-k01-s00" not in (out / "recipe.json").read_text()
    kept = {k: json.loads((out / k / "chunk.json").read_text())["worker_pid"] for k in ("street/k00", "canal/k00")}

    again = annotate_catalogue(two, out, CONFIG, chunk_frames=CHUNK)
    statuses = {f"{v}/{c}": r["status"] for v, e in again.book.videos.items() for c, r in e.chunks.items()}
    assert statuses == {"street/k00": "skipped", "street/k01": "done", "canal/k00": "skipped"}
    assert {k: json.loads((out / k / "chunk.json").read_text())["worker_pid"] for k in kept} == kept
    assert again.exit_status == 0 and sorted(p.name for p in (out / "street").iterdir()) == ["k00", "k01"]
    assert _tums(out) == _tums(local_run.out)  # the rerun chunk is the same ground truth

    forced = annotate_catalogue(two, out, CONFIG, chunk_frames=CHUNK, force=True, jobs=2)
    assert all(r["status"] == "done" for e in forced.book.videos.values() for r in e.chunks.values())
    assert all(json.loads((out / k / "chunk.json").read_text())["worker_pid"] != pid for k, pid in kept.items())
    assert _tums(out) == _tums(local_run.out)


def test_the_cli_runs_a_catalogue_and_refuses_a_bad_row_before_any_work(local_run, catalogue, tmp_path, capsys):
    args = ["annotate", "--catalog", str(catalogue), "--face-size", "128", "--stride", "2", "--workers", "1",
            "--no-cross-validation", "--chunk-frames", str(CHUNK), "--quiet"]
    out = tmp_path / "gt"
    shutil.copytree(local_run.out, out)  # finished before: every chunk is kept, nothing is annotated
    assert main([*args, "--out", str(out)]) == 1  # the refused and the unusable video
    printed = capsys.readouterr().out
    assert "street: done" in printed and "3 skipped" in printed and "1 refused" in printed
    assert main([*args, "--out", str(tmp_path / "plan"), "--plan"]) == 0
    assert "predicted on 64 cores" in capsys.readouterr().out and not (tmp_path / "plan").exists()
    bad = tmp_path / "bad.csv"
    bad.write_text(catalogue.read_text().replace(",crowd,", ",rain,"))
    assert main([*args, "--catalog", str(bad), "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    assert "row 1" in err and "column tags" in err and not (tmp_path / "bad").exists()
    assert main(["annotate", "--out", str(tmp_path / "x")]) == 2  # neither VIDEO nor --catalog
    assert main(["annotate", STREET, "--out", str(tmp_path / "x"), "--jobs", "2"]) == 2


def test_the_junk_files_checksum_is_what_the_catalogue_records(local_run, catalogue):
    # the video's cause names the SHA-256 found, computed independently here
    digest = hashlib.sha256((catalogue.parent / "junk.mp4").read_bytes()).hexdigest()
    assert digest in _catalogue(local_run.out)["junk"]["cause"]["message"]


def test_a_url_is_downloaded_once_for_all_its_chunks_and_checked(tmp_path):
    """The street, encoded and served over HTTP on loopback: the driver and both chunk workers share one download
    (one GET), the catalogue's SHA-256 is checked, and the recipe names the URL and the file's SHA-256. With
    cross-validation: the catalogue records each crop's verdict."""
    from orbit_dataset.synthetic.video import render_video
    from tests.support.loopback import LoopbackServer

    video = tmp_path / "street.mp4"
    render_video(STREET, video, crf=12)
    data = video.read_bytes()
    sha = hashlib.sha256(data).hexdigest()
    with LoopbackServer() as srv:
        srv.add("/street.mp4", data)
        cat = tmp_path / "web.csv"
        cat.write_text("video,sha256,camera_height,license,attribution,name\n"
                       f"{srv.url('/street.mp4')},{sha},{_height(STREET)},CC0-1.0,orbit synthetic,web\n")
        with_crops = AnnotateConfig.from_options(CONFIG, {"cross_validation": True})
        run = annotate_catalogue(cat, tmp_path / "gt", with_crops, chunk_frames=CHUNK, jobs=2,
                                 cache_dir=tmp_path / "cache")
        assert len(srv.gets("/street.mp4")) == 1
    assert run.exit_status == 0 and [c["status"] for c in run.book.videos["web"].chunks.values()] == ["done"] * 2
    recipe = json.loads((tmp_path / "gt" / "recipe.json").read_text())
    assert {s["url"] for s in recipe["sources"]} == {srv.url("/street.mp4")}
    assert {s["sha256"] for s in recipe["sources"]} == {sha}
    assert _catalogue(tmp_path / "gt")["web"]["sha256"] == sha
    for chunk in _catalogue(tmp_path / "gt")["web"]["chunks"]:  # each crop's verdict, as the chunk's report has it
        report = json.loads((tmp_path / "gt" / chunk["key"] / "report.json").read_text())
        (seg,) = chunk["segments"]
        assert sorted(seg["crops"]) == ["back", "left", "right"]
        assert sorted(c for c, ok in seg["crops"].items() if not ok) == sorted(report["segments"][0]["failed_faces"])
