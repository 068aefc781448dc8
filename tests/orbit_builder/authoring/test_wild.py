"""The embedded ``wild`` release: real 360° videos at their pinned URLs, built from the shared files
(found by content), from a loopback HTTP server (the real fetch path, checksums checked) and from a
loopback Hub, always to the same bytes; nothing lost when the files are missing.

Evidence the code did not produce: the files' own SHA-256 and sizes (../shared/data/real360/README.md),
PyAV's reading of their stored size, and the bytes of two builds made by different paths.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json

import av
import pytest

from orbit_builder.authoring import wild
from orbit_dataset.cli import main
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.release.io import load_release, write_release
from tests.support.loopback import LoopbackServer
from tests.support.paths import REAL360

#: One short clip per source keeps the builds quick.
CLIPS = ("overpass-orbit", "alcatraz-roll")


@pytest.fixture(scope="module")
def release():
    return load_release("wild")


def test_sources_are_the_pinned_real_videos_as_stored(release):
    assert sorted(release.sources) == sorted(s.id for s in wild.SOURCES)
    for s in wild.SOURCES:
        src, path = release.sources[s.id], REAL360 / s.shared_name
        data = path.read_bytes()
        assert src.url == s.url and src.url.startswith("https://raw.githubusercontent.com/")
        assert src.sha256 == hashlib.sha256(data).hexdigest() and src.size_bytes == len(data)
        assert (src.license, src.attribution) == (s.license, s.attribution)
        with av.open(str(path)) as c:  # the stored size (640 x 322 for the walk), not the displayed one
            st = c.streams.video[0]
            assert (src.width, src.height) == (st.codec_context.width, st.codec_context.height)


def test_benchmark_clips_start_only_from_faces_that_passed_cross_validation(release):
    assert {c.id for c in release.clips} == {c[0] for c in wild.CLIPS}
    for clip in release.clips:
        if clip.split != "test":  # not a benchmark clip: the view the independent check runs on
            fixed = wild.FIXED_VIEWS[clip.id]
            assert (clip.split, clip.base_face, clip.hfov_deg) == (fixed["split"], fixed["base_face"], fixed["hfov_deg"])
            assert release.provenance["fixed_views"][clip.id]["why"] == fixed["why"]
            assert clip.id in wild.INDEPENDENT_CHECK_CLIPS.values()
            continue
        # read straight from the committed annotation report: the base face's crop passed there...
        crop = wild.annotation(clip.source_id)["segments"][0]["cross_validation"][clip.base_face]
        assert crop["passed"] is True and crop["ate"] < 2 * crop["tau"]
        # ...and did not fail on a rerun
        assert clip.base_face not in wild.UNSTABLE_FACES.get(clip.source_id, {})
        assert set(clip.tags) == set(wild.CLIP_TAGS[clip.id][0]) and release.provenance["clip_tags"][clip.id]["why"]
    assert release.provenance["unscaled_ground_truth"] == ["overpass"]  # no ground plane under the car


def test_the_front_crop_checked_after_annotation_fails_on_translation_not_rotation(release):
    # read straight from the file `orbit annotate --more-crops front` wrote beside the committed report
    more = json.loads((wild.ANNOTATIONS / "alcatraz" / "cross_validation_more.json").read_text())
    front = more["segments"][0]["cross_validation"]["front"]
    assert front["passed"] is False and front["checks"] == {"ate": False, "rpe_r": True, "rpe_t": False}
    assert front["n_frames"] == wild.annotation("alcatraz")["n_keyframes"]
    assert release.provenance["annotations"]["alcatraz"]["more_cross_validation"]["front"]["passed"] is False
    benchmark = [c for c in release.clips if c.source_id == "alcatraz" and c.split == "test"]
    assert benchmark and all(c.base_face in ("right", "left") for c in benchmark)


def test_a_benchmark_clip_from_a_failed_face_is_refused(monkeypatch):
    fixed = {cid: {**v, "split": "test"} for cid, v in wild.FIXED_VIEWS.items()}
    monkeypatch.setattr(wild, "FIXED_VIEWS", fixed)
    with pytest.raises(InvalidInputError, match="benchmark clip 'alcatraz-forward' starts from the front face"):
        wild.wild_recipe()
    monkeypatch.setattr(wild, "FIXED_VIEWS", {cid: {**v, "split": "check"} for cid, v in fixed.items()})
    assert {c.id: c.split for c in wild.wild_recipe().clips}["alcatraz-forward"] == "check"  # the control


def test_each_source_has_a_clip_for_the_independent_check(release):
    clips = {c.id: c for c in release.clips}
    assert sorted(wild.INDEPENDENT_CHECK_CLIPS) == sorted(release.sources)
    for source_id, clip_id in wild.INDEPENDENT_CHECK_CLIPS.items():
        assert clips[clip_id].source_id == source_id
    assert release.provenance["independent_check_clips"] == wild.INDEPENDENT_CHECK_CLIPS


@pytest.fixture(scope="module")
def built_from_files(tmp_path_factory):
    out = tmp_path_factory.mktemp("wild") / "orbit"
    assert main(["build", "wild", "--out", str(out), "--clips", *CLIPS, "--source-dir", str(REAL360),
                 "--cache-dir", str(out.parent / "cache"), "--quiet"]) == 0
    return out


def _videos(folder):
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.glob("videos/**/*.mp4"))}


@pytest.mark.slow
def test_built_from_the_shared_files_found_by_content_and_verified_exactly(built_from_files, capsys):
    assert len(_videos(built_from_files)) == len(CLIPS)
    assert main(["verify", str(built_from_files), "--exact"]) == 0
    capsys.readouterr()


@pytest.mark.slow
def test_built_by_url_from_a_loopback_server_gives_the_same_bytes(release, built_from_files, tmp_path):
    with LoopbackServer() as srv:
        for s in wild.SOURCES:
            srv.add("/" + s.url.split("/", 3)[3], (REAL360 / s.shared_name).read_bytes())
        sources = {sid: dataclasses.replace(src, url=srv.url("/" + src.url.split("/", 3)[3]))
                   for sid, src in release.sources.items()}
        copy = write_release(dataclasses.replace(release, sources=sources), tmp_path / "wild-loopback")
        out = tmp_path / "orbit"
        assert main(["build", str(copy), "--out", str(out), "--clips", *CLIPS, "--cache-dir", str(tmp_path / "cache"),
                     "--quiet"]) == 0
        assert {p for _m, p, _h in srv.requests} >= {"/" + s.url.split("/", 3)[3] for s in wild.SOURCES}
    assert _videos(out) == _videos(built_from_files)


@pytest.mark.slow
def test_without_the_files_each_missing_url_is_named_with_the_fix(release, tmp_path, capsys):
    with LoopbackServer() as srv:  # nothing served: every download fails with a 404
        sources = {sid: dataclasses.replace(src, url=srv.url(f"/{sid}.mp4")) for sid, src in release.sources.items()}
        copy = write_release(dataclasses.replace(release, sources=sources), tmp_path / "wild-gone")
        out = tmp_path / "orbit"
        code = main(["build", str(copy), "--out", str(out), "--clips", *CLIPS, "--cache-dir", str(tmp_path / "cache"),
                     "--quiet"])
    text = capsys.readouterr()
    said = text.out + text.err
    assert code == 1
    for src in sources.values():  # each missing URL, with the fix: the file found by its content under any name
        line = next(x for x in said.splitlines() if src.url in x)
        assert "--source-dir" in line and src.sha256[:12] in line
    manifest = json.loads((out / ".orbit" / "manifest.json").read_text()) if (out / ".orbit" / "manifest.json").exists() \
        else {}
    assert not any(v.get("status") == "built" for v in manifest.get("clips", {}).values())


@pytest.mark.slow
def test_a_missing_source_loses_nothing_already_built(release, built_from_files, tmp_path, capsys):
    """One source served, the other gone: the served source's clip is built, the missing URL is named
    with the fix, and the rerun with ``--source-dir`` builds the rest without touching what was built."""
    served = next(s for s in wild.SOURCES if s.id == "overpass")
    with LoopbackServer() as srv:
        srv.add("/" + served.url.split("/", 3)[3], (REAL360 / served.shared_name).read_bytes())
        sources = {sid: dataclasses.replace(src, url=srv.url("/" + src.url.split("/", 3)[3]))
                   for sid, src in release.sources.items()}
        copy = write_release(dataclasses.replace(release, sources=sources), tmp_path / "wild-half")
        out = tmp_path / "orbit"
        args = ["build", str(copy), "--out", str(out), "--clips", *CLIPS, "--cache-dir", str(tmp_path / "cache"),
                "--quiet"]
        assert main(args) == 1
        said = capsys.readouterr()
        gone = sources["alcatraz"]
        line = next(x for x in (said.out + said.err).splitlines() if gone.url in x)
        assert "--source-dir" in line and gone.sha256[:12] in line
        first = _videos(out)
        assert list(first) == ["videos/wild/overpass-orbit.mp4"]
        kept = out / "videos/wild/overpass-orbit.mp4"
        stat = kept.stat()
        assert main([*args, "--source-dir", str(REAL360)]) == 0
        capsys.readouterr()
    assert _videos(out) == _videos(built_from_files)  # the rest built, to the same bytes
    assert (kept.stat().st_ino, kept.stat().st_mtime_ns) == (stat.st_ino, stat.st_mtime_ns)  # not rebuilt


@pytest.mark.slow
def test_round_trip_through_the_hub_builds_the_same_bytes(release, built_from_files, tmp_path, monkeypatch, capsys):
    import os
    import re
    import subprocess
    import sys

    import huggingface_hub.constants as hf_constants

    from tests.support.hub_server import WRITE_TOKEN, FakeHub
    from tests.support.paths import REPO

    for var in ("HF_HUB_OFFLINE", "HF_TOKEN", "HUGGING_FACE_HUB_TOKEN", "HF_ENDPOINT"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf-home"))
    monkeypatch.setattr(hf_constants, "HF_TOKEN_PATH", str(tmp_path / "hf-home" / "token"))
    monkeypatch.setattr(hf_constants, "HF_HUB_DISABLE_XET", True)
    folder = write_release(release, tmp_path / "wild")
    with FakeHub() as hub:
        monkeypatch.setenv("HF_TOKEN", WRITE_TOKEN)
        assert main(["release", "publish", str(folder), "--repo", "user/orbit-wild", "--endpoint", hub.endpoint]) == 0
        url = re.search(r"orbit build (hf://user/orbit-wild@[0-9a-f]{40})\n", capsys.readouterr().out).group(1)
        env = {k: v for k, v in os.environ.items() if not k.startswith(("HF_", "HUGGING"))}
        env.update(HF_ENDPOINT=hub.endpoint, HF_HOME=str(tmp_path / "other-home"), HF_HUB_DISABLE_XET="1",
                   PYTHONPATH=str(REPO))
        out = tmp_path / "orbit"
        proc = subprocess.run([sys.executable, "-m", "orbit_dataset", "build", url, "--out", str(out), "--clips", *CLIPS,
                               "--source-dir", str(REAL360), "--cache-dir", str(tmp_path / "cache"), "--quiet"],
                              env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert _videos(out) == _videos(built_from_files)
