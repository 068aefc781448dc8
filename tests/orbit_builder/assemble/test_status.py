"""orbit_builder.assemble.status / `orbit status`: what a folder holds, what is missing and why."""

from __future__ import annotations

import json

import pytest

from orbit_builder.assemble.runner import build
from orbit_builder.assemble.status import VIDEO_GONE, config_status, folder_status, format_status
from orbit_dataset.cli import main
from orbit_dataset.dataset.layout import Manifest
from orbit_dataset.errors import BuildLockedError, NotABuildError, ReleaseLookupError
from orbit_dataset.evaluation.scoring import clip_set_signature
from tests.support.tiny_release import tiny


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    rel, work = tiny()
    out = tmp_path_factory.mktemp("st") / "orbit"
    assert build(rel, out, cache_dir=work / "cache", clip_ids=["a-crowd", "b-fluid"]).ok
    return rel, out


def test_a_partial_build_by_choice_is_not_missing(built, capsys):
    rel, out = built
    st = config_status(out, "tiny")
    assert sorted(st.built) == ["a-crowd", "b-fluid"] and st.total == 4
    # the build was asked for a-crowd and b-fluid only: the other two are not selected, not missing
    assert st.missing == {} and st.not_selected == ["a-light", "a-plain"] and st.complete
    assert st.signature == clip_set_signature(["a-crowd", "b-fluid"])
    assert st.full_signature == clip_set_signature(c.id for c in rel.clips)
    src = {s.source_id: (s.status, s.clips, s.built) for s in st.sources}
    assert src == {"street-a": ("ok", 3, 1), "canal-b": ("ok", 1, 1)}
    assert st.sources[0].record.provider == "synthetic"
    text = format_status(st)
    assert "2 of 4 clips of split test built" in text and "2 clips of split test not selected" in text
    assert "missing clips" not in text and "a subset of 2 clips" in text
    # the load hint names the folder by its absolute path (a bare name may be served from datasets' cache)
    assert f'load: datasets.load_dataset("{out.resolve()}", "tiny", split="test")' in text
    assert main(["status", str(out), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)[0]
    assert got["missing"] == {} and got["not_selected"] == ["a-light", "a-plain"] and got["complete"]


def test_a_selected_clip_that_is_not_built_is_missing(built, tmp_path, capsys):
    import shutil

    _, out = built
    copy = tmp_path / "orbit"
    shutil.copytree(out, copy)
    m = Manifest.load(copy)
    m.config("tiny").selected.append("a-plain")  # asked for, e.g. by a build that was interrupted
    m.save()
    st = config_status(copy, "tiny")
    assert st.missing == {"a-plain": "not_built"} and st.not_selected == ["a-light"] and not st.complete
    assert main(["status", str(copy)]) == 1
    assert "missing clips (1):\n    a-plain: not_built" in capsys.readouterr().out


def test_sources_no_build_asked_for_are_not_selected(tmp_path, capsys):
    rel, work = tiny()
    out = tmp_path / "orbit"
    assert build(rel, out, cache_dir=work / "cache", challenges=["fluid"]).ok  # b-fluid only, source canal-b
    st = config_status(out, "tiny")
    assert {s.source_id: (s.status, s.built) for s in st.sources} == {"street-a": ("not-selected", 0),
                                                                        "canal-b": ("ok", 1)}
    assert st.complete and st.not_selected == ["a-crowd", "a-light", "a-plain"]
    assert main(["status", str(out)]) == 0
    assert "none of its clips was asked for" in capsys.readouterr().out
    # a second build accumulates its selection with the first one's
    assert build(rel, out, cache_dir=work / "cache", clip_ids=["a-crowd"]).ok
    st = config_status(out, "tiny")
    assert st.not_selected == ["a-light", "a-plain"] and st.complete
    assert Manifest.load(out).config("tiny").selected == ["a-crowd", "b-fluid"]


def test_a_deleted_video_and_an_older_manifest(built, tmp_path):
    rel, out = built
    import shutil

    copy = tmp_path / "orbit"
    shutil.copytree(out, copy)
    (copy / "videos" / "tiny" / "a-crowd.mp4").unlink()
    m = Manifest.load(copy)
    m.config("tiny").sources = {}  # a folder built before availability records existed
    m.config("tiny").selected = None  # ... and before selections were recorded
    m.save()
    st = folder_status(copy)[0]
    assert st.missing["a-crowd"] == VIDEO_GONE and st.built == ["b-fluid"]
    assert st.missing["a-light"] == "not_built" and st.not_selected == []  # unknown selection: missing
    # no record: a source whose clips are all there is "ok", one with clips missing "not-fetched"
    assert {s.source_id: s.status for s in st.sources} == {"street-a": "not-fetched", "canal-b": "ok"}
    assert "no build of this folder has fetched it" in format_status(st)


def test_an_unknown_config_is_not_told_to_be_built(built, capsys):
    _, out = built
    with pytest.raises(ReleaseLookupError, match="holds no release 'nope'") as exc:
        folder_status(out, ["nope"])
    assert "orbit build" not in str(exc.value) and "tiny" in str(exc.value)  # what the folder holds
    assert main(["status", str(out), "--config", "nope"]) == 1
    assert "no embedded release or release folder" in capsys.readouterr().err
    # a real release that is not built there: the command that builds it
    with pytest.raises(NotABuildError, match=f"`orbit build mini --out {out}`"):
        folder_status(out, ["mini"])


def test_not_a_build(tmp_path):
    with pytest.raises(NotABuildError, match="orbit build"):
        folder_status(tmp_path)
    assert main(["status", str(tmp_path)]) == 1


def test_a_running_build_is_shown(built):
    import os

    from orbit_builder.assemble.state import FolderLock

    _, out = built
    assert config_status(out, "tiny").building is None
    with FolderLock(out):
        st = config_status(out, "tiny")
        assert st.building == str(os.getpid()) and f"a build (pid {os.getpid()}) is running" in format_status(st)
    assert config_status(out, "tiny").building is None


def test_a_first_build_in_progress_is_reported(tmp_path, capsys):
    import os

    from orbit_builder.assemble.state import FolderLock

    out = tmp_path / "orbit"
    with FolderLock(out):  # a first build that has recorded nothing yet
        with pytest.raises(BuildLockedError, match=f"first build is running now \\(pid {os.getpid()}\\)"):
            folder_status(out)
        assert main(["status", str(out)]) == 1
        err = capsys.readouterr().err
        assert f"pid {os.getpid()}" in err and "not an ORBIT dataset folder" not in err
    with pytest.raises(NotABuildError, match="not an ORBIT dataset folder"):  # the lock file alone: no build
        folder_status(out)


def test_status_while_the_first_build_renders(tmp_path):
    """Seen from inside a real first build (its progress callback): the folder is reported as being
    built, with nothing built yet, not as "not an ORBIT dataset folder"."""
    import os

    rel, work = tiny()
    out = tmp_path / "orbit"
    seen = []

    def progress(ev):
        if ev.kind == "fetch" and not seen:
            seen.append(folder_status(out)[0])

    assert build(rel, out, cache_dir=work / "cache", clip_ids=["b-fluid"], workers=1, progress=progress).ok
    st = seen[0]
    assert st.building == str(os.getpid()) and st.built == [] and st.missing == {"b-fluid": "not_built"}


def test_a_damaged_clip_is_named_damaged_not_missing(built, tmp_path):
    import shutil

    from orbit_builder.assemble.status import DAMAGED
    from orbit_builder.assemble.verify import verify_folder

    _, out = built
    copy = tmp_path / "orbit"
    shutil.copytree(out, copy)
    video = copy / "videos" / "tiny" / "a-crowd.mp4"
    video.write_bytes(video.read_bytes()[: video.stat().st_size // 2])
    st = config_status(copy, "tiny")
    assert st.missing == {"a-crowd": DAMAGED} and not st.complete
    assert {v.clip_id: v.status for v in verify_folder(copy, decode=False)} == {"a-crowd": "damaged", "b-fluid": "ok"}
