"""orbit_builder.status / `orbit status`: what a folder holds, what is missing and why."""

from __future__ import annotations

import json

import pytest

from orbit_builder.build import build
from orbit_builder.state import Manifest
from orbit_builder.status import config_status, folder_status, format_status
from orbit_dataset.cli import main
from orbit_dataset.errors import NotABuildError
from orbit_dataset.evaluation import clip_set_signature
from tiny_release import tiny


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    rel, work = tiny()
    out = tmp_path_factory.mktemp("st") / "orbit"
    assert build(rel, out, cache_dir=work / "cache", clip_ids=["a-crowd", "b-fluid"]).ok
    return rel, out


def test_partial_build_lists_what_is_missing(built, capsys):
    rel, out = built
    st = config_status(out, "tiny")
    assert sorted(st.built) == ["a-crowd", "b-fluid"] and st.total == 4 and not st.complete
    assert st.missing == {"a-light": "not_built", "a-plain": "not_built"}
    assert st.signature == clip_set_signature(["a-crowd", "b-fluid"])
    assert st.full_signature == clip_set_signature(c.id for c in rel.clips)
    src = {s.source_id: (s.status, s.clips, s.built) for s in st.sources}
    assert src == {"street-a": ("ok", 3, 1), "canal-b": ("ok", 1, 1)}
    assert st.sources[0].record["provider"] == "synthetic"
    text = format_status(st)
    assert "2 of 4 clips of split test built" in text and "a-light: not_built" in text
    assert main(["status", str(out), "--json"]) == 1
    assert json.loads(capsys.readouterr().out)[0]["missing"] == st.missing


def test_a_deleted_video_and_an_older_manifest(built, tmp_path):
    rel, out = built
    import shutil

    copy = tmp_path / "orbit"
    shutil.copytree(out, copy)
    (copy / "videos" / "tiny" / "a-crowd.mp4").unlink()
    m = Manifest.load(copy)
    m.config("tiny").pop("sources")  # a folder built before availability records existed
    m.save()
    st = folder_status(copy)[0]
    assert st.missing["a-crowd"] == "video_missing_or_changed" and st.built == ["b-fluid"]
    # no record: a source whose clips are all there is "ok", one with clips missing "not-fetched"
    assert {s.source_id: s.status for s in st.sources} == {"street-a": "not-fetched", "canal-b": "ok"}


def test_not_a_build(tmp_path):
    with pytest.raises(NotABuildError, match="orbit build"):
        folder_status(tmp_path)
    assert main(["status", str(tmp_path)]) == 1


def test_a_running_build_is_shown(built):
    import os

    from orbit_builder.state import FolderLock

    _, out = built
    assert config_status(out, "tiny").building is None
    with FolderLock(out):
        st = config_status(out, "tiny")
        assert st.building == str(os.getpid()) and f"a build (pid {os.getpid()}) is running" in format_status(st)
    assert config_status(out, "tiny").building is None
