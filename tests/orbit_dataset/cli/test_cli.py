"""The ``orbit`` command: help on every subcommand, and ``orbit view``."""

import subprocess
import sys

import numpy as np
import pytest

from orbit_dataset.cli import SUBCOMMANDS, build_parser, main
from orbit_dataset.media.images import read_image


def test_every_subcommand_has_help(capsys):
    for name in SUBCOMMANDS:
        with pytest.raises(SystemExit) as exc:
            main([name, "--help"])
        assert exc.value.code == 0
        out = capsys.readouterr().out
        assert "usage: orbit " + name in out and len(out) > 200
    assert set(SUBCOMMANDS) <= set(build_parser()._subparsers._group_actions[0].choices)


def test_console_script_runs():
    out = subprocess.run([sys.executable, "-m", "orbit_dataset", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "view" in out.stdout


def test_view_renders_and_prints_k_and_rotation(tmp_path, capsys, real360):
    out = tmp_path / "right.png"
    code = main(["view", str(real360("gvr_testRoom1_2kMono.jpg")), "--yaw", "90", "--hfov", "90",
                 "--size", "320x180", "-o", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "160." in text and "159.5" in text  # f = 160, cx = 159.5
    assert "rig_from_view" in text
    img = read_image(out)
    assert img.shape == (180, 320, 3)
    assert np.abs(img[90, 160].astype(int) - [255, 0, 0]).sum() < 80  # the red sphere is to the right


def test_view_from_video_frame(tmp_path, capsys, real360):
    out = tmp_path / "v.jpg"
    assert main(["view", str(real360("valiant360_overpass-clip.mp4")), "--time", "1.0", "--pitch", "-20",
                 "--size", "360x640", "-o", str(out)]) == 0
    assert "t=1.001" in capsys.readouterr().out
    assert read_image(out).shape == (640, 360, 3)


def test_view_of_the_synthetic_world(tmp_path, capsys):
    out = tmp_path / "s.png"
    url = "synthetic://street?seed=3&w=256&h=128&fps=30&frames=10"
    assert main(["view", url, "--time", "0.2", "--hfov", "90", "--size", "64x48", "-o", str(out)]) == 0
    assert "t=0.200000" in capsys.readouterr().out
    assert read_image(out).shape == (48, 64, 3)


def test_view_errors_are_clear(tmp_path, capsys):
    assert main(["view", str(tmp_path / "missing.jpg"), "-o", str(tmp_path / "o.png")]) == 1
    assert "not found" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["view", "x.jpg", "--size", "640by360", "-o", "o.png"])
    assert "WIDTHxHEIGHT" in capsys.readouterr().err


def test_view_takes_any_storage_and_refuses_half_a_sphere(tmp_path, capsys, real360):
    """The Alcatraz walk in its native 640 x 322 storage renders; the front half of a panorama
    (VR180-like) is refused naming what its pixels show, unless --projection declares it."""
    out = tmp_path / "v.png"
    assert main(["view", str(real360("vrview_alcatraz-walk.mp4")), "--time", "2", "--size", "96x64",
                 "-o", str(out)]) == 0
    assert "640x322" in capsys.readouterr().out and out.exists()
    from orbit_dataset.media.images import read_image, write_image

    pano = read_image(real360("pannellum_examplepano.jpg"))
    half = tmp_path / "half.png"
    write_image(half, pano[::4, 1024:3072:4])
    assert main(["view", str(half), "--size", "64x48", "-o", str(tmp_path / "h.png")]) == 1
    err = capsys.readouterr().err
    assert "not a whole-sphere" in err and "left and right edges" in err and "--projection equirectangular" in err
    assert main(["view", str(half), "--projection", "equirectangular", "--size", "64x48",
                 "-o", str(tmp_path / "h.png")]) == 0
