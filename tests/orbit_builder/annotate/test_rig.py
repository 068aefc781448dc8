"""orbit_builder.annotate.rig.sfm_options: SIFT upsampling by face size unless told, and the CLI's switch."""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import pycolmap
import pytest

from orbit_builder.annotate import rig
from orbit_builder.annotate.pipeline import annotate
from orbit_dataset.cli import annotate as cli_annotate


@pytest.mark.parametrize(("face", "upsample", "octave"), [
    (192, None, -1), (383, None, -1), (384, None, 0), (512, None, 0), (512, True, -1), (192, False, 0)])
def test_sift_upsampling_follows_face_size_unless_told(face, upsample, octave):
    opts = rig.sfm_options(face_size=face, upsample=upsample)
    assert opts.sift_first_octave == octave
    assert opts.to_dict()["sift_first_octave"] == octave  # recorded with every option in the report


def test_cli_upsample_switch():
    p = argparse.ArgumentParser()
    sub = p.add_subparsers()
    cli_annotate.register(sub)
    parse = lambda *a: p.parse_args(["annotate", "v.mp4", "--out", "o", *a])  # noqa: E731
    assert parse().upsample is None and parse("--upsample").upsample is True
    assert parse("--no-upsample").upsample is False
    assert parse("--mask", "m.png").mask == "m.png"
    with pytest.raises(SystemExit):
        parse("--upsample", "--no-upsample")


@pytest.mark.slow
def test_auto_upsampling_redoes_a_rig_sfm_that_covers_too_little(tmp_path, monkeypatch):
    """With the coverage bar above 100% the fast path always 'fails': the pipeline redoes the rig SfM on
    upsampled faces, records why and what the first try reached, and the saved model is the second one
    (its database holds the upsampled faces' features: more keypoints per image than the first try's)."""
    monkeypatch.setattr(rig, "UPSAMPLE_BELOW_PX", 100)  # 160 px faces take the fast path first
    monkeypatch.setattr(rig, "AUTO_UPSAMPLE_MIN_COVERAGE", 1.01)
    url = "synthetic://annot?seed=7&w=1024&h=512&fps=6&frames=12&tags=none"
    first = annotate(url, tmp_path / "fast", stride=2, face_size=160, workers=2, cross_validation=False,
                     upsample=False).report
    rep = annotate(url, tmp_path / "auto", stride=2, face_size=160, workers=2, cross_validation=False).report
    retry = rep["options"]["arguments"]["upsample_retry"]
    assert retry and "of the keyframes" in retry["reason"] and retry["kept"] == "upsampled"
    assert not (tmp_path / "auto" / "sfm-upsampled").exists()
    assert (tmp_path / "auto" / rep["segments"][0]["model_dir"] / "images.bin").is_file()
    assert retry["first_try"]["keyframe_coverage"] == pytest.approx(first["keyframe_registered_fraction"], abs=0.2)
    assert rep["options"]["arguments"]["sift_first_octave"] == -1
    assert rep["options"]["sfm"]["options"]["sift_first_octave"] == -1
    assert first["options"]["sfm"]["options"]["sift_first_octave"] == 0
    assert "retried" in (tmp_path / "auto" / "summary.txt").read_text()

    def mean_keypoints(out):
        with pycolmap.Database.open(str(out / "sfm" / "database.db")) as db:
            return np.mean([db.read_keypoints(im.image_id).shape[0] for im in db.read_all_images()
                            if im.name.startswith("front/")])

    assert mean_keypoints(tmp_path / "auto") > 1.5 * mean_keypoints(tmp_path / "fast")


@pytest.mark.slow
def test_the_retry_keeps_the_first_model_when_upsampling_does_worse(tmp_path, monkeypatch):
    """The upsampled run reconstructs nothing (forced): the first try's model is kept, not thrown away."""
    monkeypatch.setattr(rig, "UPSAMPLE_BELOW_PX", 100)
    monkeypatch.setattr(rig, "AUTO_UPSAMPLE_MIN_COVERAGE", 1.01)
    real = rig.run_rig_sfm

    def run(cut, work_dir, **kw):
        res = real(cut, work_dir, **kw)
        return replace(res, models=[]) if kw["options"].sift_first_octave == -1 else res

    monkeypatch.setattr(rig, "run_rig_sfm", run)
    url = "synthetic://annot?seed=7&w=1024&h=512&fps=6&frames=12&tags=none"
    rep = annotate(url, tmp_path / "out", stride=2, face_size=160, workers=2, cross_validation=False).report
    retry = rep["options"]["arguments"]["upsample_retry"]
    assert retry["kept"] == "first try" and retry["keyframe_coverage"] == 0.0
    assert rep["options"]["sfm"]["options"]["sift_first_octave"] == 0
    assert rep["options"]["arguments"]["sift_first_octave"] == 0
    assert not (tmp_path / "out" / "sfm-upsampled").exists()
    assert rep["registered_fraction"] > 0  # the first try's (poorer) model made the trajectory
    assert (tmp_path / "out" / rep["segments"][0]["model_dir"] / "images.bin").is_file()
