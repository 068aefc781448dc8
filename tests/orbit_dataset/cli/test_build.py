"""``orbit build`` / ``orbit verify`` / ``orbit export`` through ``orbit_dataset.cli.main`` (subcommands patched in)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import orbit_dataset.cli as cli
from orbit_builder.assemble.state import FolderLock
from orbit_dataset.release.io import write_release
from tests.support.tiny_release import tiny


@pytest.fixture(autouse=True)
def subcommands(monkeypatch):
    monkeypatch.setattr(cli, "SUBCOMMANDS", [*cli.SUBCOMMANDS, *(s for s in ("build", "verify", "export")
                                                                 if s not in cli.SUBCOMMANDS)])


@pytest.fixture(scope="module")
def release_dir(tmp_path_factory):
    rel, work = tiny()
    return write_release(rel, tmp_path_factory.mktemp("rel") / "tiny"), work / "cache"


def test_help_lists_the_commands(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    assert "build" in out and "verify" in out and "export" in out


def test_build_verify_export(release_dir, tmp_path, capsys):
    folder, cache = release_dir
    out = tmp_path / "orbit"
    argv = ["build", str(folder), "--out", str(out), "--cache-dir", str(cache), "--challenges", "crowd", "--quiet"]
    assert cli.main(argv) == 0
    text = capsys.readouterr().out
    assert "2 rendered" in text and f'load_dataset("{out.resolve()}", "tiny", split="test")' in text
    assert cli.main(argv) == 0 and "2 already built" in capsys.readouterr().out

    assert cli.main(["verify", str(out)]) == 0
    text = capsys.readouterr().out
    assert "ok       tiny/a-crowd" in text and "2 of 2 clips ok" in text

    assert cli.main(["export", str(out), "--to", "tum", "--clips", "b-fluid", "--out", str(tmp_path / "tum")]) == 0
    assert (tmp_path / "tum" / "b-fluid.txt").is_file() and "1 clip(s) exported" in capsys.readouterr().out

    videos = out / "videos" / "tiny"
    shutil.copy(videos / "b-fluid.mp4", videos / "a-crowd.mp4")  # another clip's pixels under a-crowd's name
    assert cli.main(["verify", str(out)]) == 1
    assert "damaged  tiny/a-crowd" in capsys.readouterr().out
    # the build notices the change, re-renders a-crowd and verify is happy again
    assert cli.main(argv) == 0 and "1 rendered" in capsys.readouterr().out
    assert cli.main(["verify", str(out), "--quick"]) == 0


def test_errors_are_reported_not_raised(release_dir, tmp_path, capsys):
    folder, cache = release_dir
    out = tmp_path / "orbit"
    with FolderLock(out):
        assert cli.main(["build", str(folder), "--out", str(out), "--cache-dir", str(cache), "--quiet"]) == 1
    assert "locked by another orbit build" in capsys.readouterr().err
    assert cli.main(["build", str(folder), "--out", str(out), "--challenges", "rain", "--quiet"]) == 1
    assert "rain" in capsys.readouterr().err
    assert cli.main(["verify", str(tmp_path / "nothing")]) == 1
    assert "nothing does not exist" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert cli.main(["verify", str(tmp_path / "empty")]) == 1
    assert "not an ORBIT dataset folder" in capsys.readouterr().err
    (tmp_path / "a-file").write_text("x")
    assert cli.main(["build", str(folder), "--out", str(tmp_path / "a-file"), "--quiet"]) == 1
    assert "is a file, not a folder" in capsys.readouterr().err


def test_the_load_hint_names_the_folder_absolutely(release_dir, tmp_path, monkeypatch, capsys):
    """`orbit build mini` (relative --out) prints a load_dataset call that works from any folder:
    a bare "orbit" elsewhere makes `datasets` serve whatever it cached under that name."""
    import re

    from datasets import load_dataset

    folder, cache = release_dir
    monkeypatch.chdir(tmp_path)
    assert cli.main(["build", str(folder), "--out", "orbit", "--cache-dir", str(cache), "--clips", "b-fluid",
                     "--quiet"]) == 0
    hint = re.search(r'load it: datasets\.load_dataset\("([^"]+)", "tiny", split="test"\)',
                     capsys.readouterr().out)
    assert hint, "no load hint printed"
    assert hint.group(1) == str(tmp_path / "orbit") and Path(hint.group(1)).is_absolute()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    ds = load_dataset(hint.group(1), "tiny", split="test", cache_dir=str(tmp_path / "hf"))
    assert ds["clip_id"] == ["b-fluid"]


def test_verify_refuses_unknown_and_unbuilt_clips(release_dir, tmp_path, capsys):
    import shlex

    folder, cache = release_dir
    out = tmp_path / "orbit"
    assert cli.main(["build", str(folder), "--out", str(out), "--cache-dir", str(cache), "--clips", "b-fluid",
                     "--quiet"]) == 0
    capsys.readouterr()
    assert cli.main(["verify", str(out), "--clips", "nope"]) == 1  # a typo verifies nothing: not a pass
    cap = capsys.readouterr()
    assert "0 of 0 clips ok" not in cap.out
    assert "has no clip(s) ['nope']" in cap.err and "the folder holds b-fluid" in cap.err
    assert cli.main(["verify", str(out), "--clips", "b-fluid", "a-plain", "--quick"]) == 1  # in the release, not built
    err = capsys.readouterr().err
    assert "clip(s) ['a-plain']" in err and "not built" in err
    cmd = shlex.split(err.split("`")[1])  # the build command it suggests works as given
    assert cli.main(cmd[1:] + ["--cache-dir", str(cache), "--quiet"]) == 0
    assert cli.main(["verify", str(out), "--clips", "b-fluid", "a-plain", "--quick"]) == 0
    assert "2 of 2 clips ok" in capsys.readouterr().out

