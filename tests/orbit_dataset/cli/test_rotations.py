"""``orbit rotations`` (orbit_dataset/cli/rotations.py), driven through its own argparse parser."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np
import pytest

from orbit_dataset.cli import options, rotations
from orbit_dataset.errors import InvalidInputError, MissingDependencyError
from orbit_dataset.views.motion import MODES
from orbit_dataset.views.sampler import synthesize_clip

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _run(argv):
    parser = argparse.ArgumentParser(prog="orbit")
    rotations.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["rotations", *argv])
    return args.func(args)


def test_choices_match_the_library():
    from orbit_dataset.conventions import CUBE_FACES
    from orbit_dataset.views.sampler import FRAME_FORMATS, NOISE_LEVELS_DEG

    assert rotations.MODE_CHOICES == MODES
    assert rotations.NOISE_CHOICES == tuple(NOISE_LEVELS_DEG)
    assert rotations.FORMAT_CHOICES == tuple(FRAME_FORMATS)
    assert rotations.FACE_CHOICES == tuple(CUBE_FACES)


def test_prints_spec_and_hash(capsys):
    assert _run(["--mode", "scan", "--seed", "7", "--frames", "300", "--fps", "30"]) == 0
    record = json.loads(capsys.readouterr().out)
    spec, traj = synthesize_clip(7, 300, 30.0, mode="scan")
    assert record["spec"] == json.loads(json.dumps(spec.to_dict()))
    assert record["trajectory_hash"] == traj.hash


def test_plot_one_mode(tmp_path, capsys):
    out = tmp_path / "out.png"
    assert _run(["--mode", "scan", "--seed", "7", "--frames", "300", "--fps", "30", "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == PNG_MAGIC and out.stat().st_size > 10_000
    assert f"wrote {out}" in capsys.readouterr().out


def test_all_modes_plot_json_csv(tmp_path, capsys):
    png, js, csv = tmp_path / "modes.png", tmp_path / "modes.json", tmp_path / "a.csv"
    argv = ["--seed", "3", "--frames", "90", "--all-modes", "--noise", "medium", "--face", "left",
            "--format", "4:3-portrait", "--hfov", "50", "--plot", str(png), "--json", str(js), "--csv", str(csv)]
    assert _run(argv) == 0
    out = capsys.readouterr().out
    assert all(mode in out for mode in MODES)
    assert png.read_bytes()[:8] == PNG_MAGIC
    records = json.loads(js.read_text())
    assert [r["spec"]["motion"]["mode"] for r in records] == list(MODES)
    assert {r["spec"]["base_face"] for r in records} == {"left"}
    assert {(r["spec"]["width"], r["spec"]["height"], r["spec"]["hfov_deg"]) for r in records} == {(384, 512, 50.0)}
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    _, traj = synthesize_clip(3, 90, 30.0, mode="original", noise="medium", base_face="left",
                              frame_format="4:3-portrait", hfov_deg=50.0)
    assert table.shape == (90, 14)
    np.testing.assert_allclose(table[:, 2], traj.yaw_deg, atol=1e-9)
    np.testing.assert_allclose(table[:, 5:].reshape(-1, 3, 3), traj.rig_from_view, atol=1e-10)


def test_missing_matplotlib_gives_a_clear_error(tmp_path, monkeypatch):
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    with pytest.raises(MissingDependencyError, match=r"orbit-dataset\[plot\]") as info:
        _run(["--seed", "1", "--frames", "30", "--plot", str(tmp_path / "x.png")])
    assert isinstance(info.value, ImportError)
    assert not (tmp_path / "x.png").exists()


def test_argument_errors(capsys):
    with pytest.raises(SystemExit):
        _run(["--seed", "1", "--mode", "scan", "--all-modes"])
    with pytest.raises(SystemExit):
        _run(["--seed", "-3"])
    with pytest.raises(SystemExit):
        _run(["--seed", "1", "--frames", "1"])
    with pytest.raises(SystemExit):
        _run(["--seed", "1", "--mode", "zoom"])
    with pytest.raises(InvalidInputError, match="hfov"):
        _run(["--seed", "1", "--hfov", "500"])
    assert "--frames must be an integer >= 2" in capsys.readouterr().err


def test_seed_accepts_hex():
    assert options.seed("0x10") == 16
