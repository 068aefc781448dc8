"""AnnotateConfig: validated once, when built; a mistyped option is refused naming it, before anything
is decoded or written; the CLI's config without flags is the library's defaults (one default each)."""

from __future__ import annotations

import dataclasses

import pytest

from orbit_builder.annotate.config import AnnotateConfig
from orbit_builder.annotate.pipeline import annotate
from orbit_builder.annotate.results import StageClock
from orbit_dataset.cli import build_parser, main
from orbit_dataset.cli.annotate import config_from_args
from orbit_dataset.errors import InvalidInputError

URL = "synthetic://annot?seed=7&w=1024&h=512&fps=6&frames=12&tags=none"


def test_a_mistyped_option_is_refused_naming_it_before_anything_is_written(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(InvalidInputError) as err:
        annotate(URL, out, stride=2, face_sise=160)
    assert "face_sise" in str(err.value) and "face_size" in str(err.value)  # the bad key and the known ones
    assert not out.exists()
    with pytest.raises(InvalidInputError, match="strid"):
        AnnotateConfig.from_options(AnnotateConfig(stride=2), {"strid": 3})


@pytest.mark.parametrize("bad", [{"stride": 0}, {"stride": 2.5}, {"face_size": 32}, {"mapper": "glomap"},
                                 {"workers": 0}, {"scale_factor": 2.0, "camera_height": 1.6},
                                 {"scale_factor": -1.0}, {"camera_height": 0.0}, {"flip_face": "up"},
                                 {"end": 0.0}, {"projection": "cubemap"}, {"upsample": "yes"}])
def test_bad_values_are_refused_when_the_config_is_built(bad, tmp_path):
    with pytest.raises(InvalidInputError):
        AnnotateConfig(**bad)
    with pytest.raises(InvalidInputError):  # the keyword call goes through the same rule
        annotate(URL, tmp_path / "out", **bad)
    assert not (tmp_path / "out").exists()


def test_the_config_is_frozen_and_round_trips_through_its_dict():
    cfg = AnnotateConfig(stride=2, face_size=192, camera_height=1.6, mask=None)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.stride = 3
    assert AnnotateConfig(**cfg.to_dict()) == cfg
    assert AnnotateConfig.from_options(cfg, {"workers": 2}) == dataclasses.replace(cfg, workers=2)


def test_the_cli_builds_the_config_with_the_librarys_defaults():
    args = build_parser().parse_args(["annotate", "v.mp4", "--out", "d"])
    assert config_from_args(args) == AnnotateConfig()
    args = build_parser().parse_args(["annotate", "v.mp4", "--out", "d", "--stride", "2", "--scale", "0.5",
                                      "--no-cross-validation", "--no-upsample"])
    assert config_from_args(args) == AnnotateConfig(stride=2, scale_factor=0.5, cross_validation=False,
                                                    upsample=False)


def test_the_cli_refuses_scale_and_camera_height_together(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["annotate", URL, "--out", str(out), "--scale", "2", "--camera-height", "1.6"]) == 1
    assert "--scale" in capsys.readouterr().err and not out.exists()


def test_the_stage_clock_adds_up_each_stage_even_when_a_stage_raises():
    clock = StageClock()
    with clock.timed("a"):
        pass
    with pytest.raises(ZeroDivisionError):
        with clock.timed("b"):
            1 / 0
    first = clock.seconds["a"]
    with clock.timed("a"):
        sum(range(10000))
    assert set(clock.seconds) == {"a", "b"} and clock.seconds["a"] > first >= 0 and clock.seconds["b"] >= 0
