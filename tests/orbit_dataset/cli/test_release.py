"""``orbit release info`` and ``orbit release author`` (orbit_dataset/cli/release.py)."""

from __future__ import annotations

import argparse
import json

import pytest

from orbit_dataset.cli import main as orbit_main
from orbit_dataset.cli import release as release_cli
from orbit_dataset.errors import InvalidInputError, ReleaseNotFoundError
from orbit_dataset.release.io import load_release


def _run(argv):
    parser = argparse.ArgumentParser(prog="orbit")
    release_cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["release", *argv])
    return args.func(args)


def test_info_mini(capsys):
    assert _run(["info", "mini"]) == 0
    out = capsys.readouterr().out
    assert "# Release `mini`" in out and "## Clips per challenge tag" in out
    assert "valid: every rule and every trajectory hash passed" in out
    for word in ("crowd", "texture", "orbit", "waypoints", "large", "4:3-portrait", "snowfield-orbit"):
        assert word in out


def test_info_json(capsys):
    assert _run(["info", "mini", "--json", "--no-verify"]) == 0
    data = json.loads(capsys.readouterr().out)
    rel = load_release("mini")
    assert data["clips"] == len(rel.clips) and data["frames"] == rel.n_frames
    assert data["content_fingerprint"] == rel.fingerprint() and data["trajectories_verified"] is False
    assert set(data["per_mode"]) >= {"original", "orbit"}


def test_info_reports_an_invalid_release_through_main(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("orbit_dataset.cli.SUBCOMMANDS", ["release"])
    (tmp_path / "release.json").write_text(json.dumps({"format": "orbit-release", "schema_version": 99}))
    assert orbit_main(["release", "info", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "orbit release: error:" in err and "schema_version = 99" in err and "Fix:" in err
    with pytest.raises(ReleaseNotFoundError):
        _run(["info", str(tmp_path / "nothing")])


def test_author_mini_small_and_variant(tmp_path, capsys):
    out, cache = tmp_path / "m", tmp_path / "cache"
    assert _run(["author", "--recipe", "mini", "--frames", "12", "--height", "64", "--out", str(out),
                 "--cache", str(cache), "--no-progress"]) == 0
    assert "wrote release 'mini-s12-h64'" in capsys.readouterr().out
    rel = load_release(out)
    assert len(rel.clips) == len(load_release("mini").clips) and {c.n_frames for c in rel.clips} <= set(range(2, 13))
    assert _run(["info", str(out), "--no-verify"]) == 0
    capsys.readouterr()
    var = tmp_path / "v"
    assert _run(["author", "--from", str(out), "--master-seed", "3", "--hfov-range", "50", "60",
                 "--force-mode", "orbit", "--out", str(var), "--cache", str(cache), "--no-progress"]) == 0
    derived = load_release(var)
    assert derived.name == "mini-s12-h64-seed3"
    assert all(c.mode == "orbit" and 50 <= c.hfov_deg < 60 for c in derived.clips)
    with pytest.raises(InvalidInputError, match="--master-seed"):
        _run(["author", "--from", str(out), "--out", str(tmp_path / "x"), "--no-progress"])
    with pytest.raises(InvalidInputError, match="go with --from"):
        _run(["author", "--recipe", "mini", "--force-mode", "scan", "--out", str(tmp_path / "x")])


def test_help_lists_actions(capsys, monkeypatch):
    monkeypatch.setattr("orbit_dataset.cli.SUBCOMMANDS", ["release"])
    with pytest.raises(SystemExit):
        orbit_main(["release", "--help"])
    out = capsys.readouterr().out
    assert "info" in out and "author" in out and "orbit release author --recipe mini" in out
