"""builder/assemble/ray_engine.py: orbit build --engine ray (one Ray task per source, the driver commits).

One local Ray cluster of 2 CPUs for the module; a two-source release.
"""

from __future__ import annotations

import os
import re
import signal
import threading
import time

import pytest
import ray

from orbit_builder.assemble.runner import build
from orbit_builder.assemble.verify import verify_folder
from tests.support.tiny_release import make_release, synthetic_clip, synthetic_source, tiny, with_fingerprints

#: Two 256x128 sources of 72 frames; one clip of 60 frames each (long enough to be killed mid-clip).
SRC_A = "synthetic://street?seed=7&w=256&h=128&fps=30&frames=72&tags=none"
SRC_B = "synthetic://canal?seed=8&w=256&h=128&fps=30&frames=72&tags=crowd"


@pytest.fixture(scope="module")
def cluster():
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def longer(tmp_path_factory):
    work = tmp_path_factory.mktemp("ray-release")
    a, b = synthetic_source("street-r", SRC_A), synthetic_source("canal-r", SRC_B)
    clips = [synthetic_clip("r-a", a, range(6, 66), 21, frame_format="16:9-landscape"),
             synthetic_clip("r-b", b, range(0, 60), 22, frame_format="16:9-landscape")]
    return with_fingerprints(make_release("raytiny", [a, b], clips), work / "authoring", work / "cache"), work


@pytest.mark.slow
def test_ray_engine_gives_the_default_engines_render_fingerprint(cluster, tmp_path):
    rel, work = tiny()
    local = build(rel, tmp_path / "local", cache_dir=work / "cache", workers=1)
    on_ray = build(rel, tmp_path / "ray", cache_dir=work / "cache", workers=2, engine="ray")
    assert local.ok and on_ray.ok and len(on_ray.rendered) == 4
    assert on_ray.render_fingerprint == local.render_fingerprint
    assert all("ray_worker_pid" in rec for rec in on_ray.sources.values())
    verdicts = verify_folder(tmp_path / "ray")
    assert len(verdicts) == 4 and all(v.ok for v in verdicts)


@pytest.mark.slow
def test_a_killed_task_runs_again_and_its_partial_clip_is_never_visible(cluster, longer, tmp_path):
    """SIGKILL the Ray worker writing a clip (found by the pid in its hidden partial file's name):
    Ray runs the task again in another worker, the final clip name never appeared before the kill
    and the killed worker's partial file is gone; every clip is verified."""
    rel, work = longer
    out = tmp_path / "out"
    folder = out / "videos" / rel.name
    killed: dict = {}
    seen_final_at_kill: list = []
    stop = threading.Event()

    def killer():
        pattern = re.compile(r"^\.(r-[ab])\.mp4\.(\d+)\.partial$")
        while not stop.is_set() and not killed:
            if folder.is_dir():
                for name in os.listdir(folder):
                    m = pattern.match(name)
                    if m and (folder / name).stat().st_size > 0:
                        clip, pid = m.group(1), int(m.group(2))
                        seen_final_at_kill.extend(n for n in os.listdir(folder) if n == f"{clip}.mp4")
                        os.kill(pid, signal.SIGKILL)
                        killed.update(clip=clip, pid=pid, partial=name)
                        break
            time.sleep(0.002)

    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    try:
        report = build(rel, out, cache_dir=work / "cache", workers=2, engine="ray")
    finally:
        stop.set()
        thread.join(5)
    assert killed, "no partial clip was seen while the build ran"
    assert seen_final_at_kill == []  # the clip was half-written, under its hidden name only
    source = rel.clip(killed["clip"]).source_id
    assert report.ok, report.summary()
    assert report.sources[source]["ray_worker_pid"] != killed["pid"]  # a second attempt finished it
    assert not (folder / killed["partial"]).exists()
    names = sorted(p.name for p in folder.iterdir())
    # the clips, and beside each its frame record (hidden; orbit verify --exact reads it); no partial
    assert [n for n in names if not n.startswith(".")] == ["r-a.mp4", "r-b.mp4"]
    assert [n for n in names if n.startswith(".")] == [".r-a.mp4.frames.json", ".r-b.mp4.frames.json"]
    verdicts = verify_folder(out)
    assert len(verdicts) == 2 and all(v.ok for v in verdicts)
