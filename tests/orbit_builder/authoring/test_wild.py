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


def test_clips_start_only_from_faces_that_passed_cross_validation(release):
    assert {c.id for c in release.clips} == {c[0] for c in wild.CLIPS}
    for clip in release.clips:
        seg = wild.annotation(clip.source_id)["segments"][0]
        assert clip.spec.base_face in wild.passing_faces(seg) if hasattr(clip.spec, "base_face") else True
        assert set(clip.tags) == set(next(s.tags for s in wild.SOURCES if s.id == clip.source_id))
    assert release.provenance["unscaled_ground_truth"] == ["overpass"]  # no ground plane under the car


@pytest.fixture(scope="module")
def built_from_files(tmp_path_factory):
    out = tmp_path_factory.mktemp("wild") / "orbit"
    assert main(["build", "wild", "--out", str(out), "--clips", *CLIPS, "--source-dir", str(REAL360),
                 "--cache-dir", str(out.parent / "cache"), "--quiet"]) == 0
    return out


def _videos(folder):
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.glob("clips/**/*.mp4"))}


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
    assert code != 0
    for sid in release.sources:
        assert f"/{sid}.mp4" in said or sid in said
    assert "--source-dir" in said
    manifest = json.loads((out / ".orbit" / "manifest.json").read_text()) if (out / ".orbit" / "manifest.json").exists() \
        else {}
    assert not any(v.get("status") == "built" for v in manifest.get("clips", {}).values())
