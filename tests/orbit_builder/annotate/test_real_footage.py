"""orbit annotate on real 360° footage (valiant360 overpass clip: a convertible on a freeway, 120 frames).

The pipeline must finish and the report must be truthful (recomputed from the saved COLMAP model with
pycolmap). At 384 px faces the fast path (SIFT at the faces' resolution) reconstructs almost nothing of
this hard clip (blown-out sky, the car in view); the automatic retry on upsampled faces then poses it,
and the non-keyframes are tracked into that model."""

from __future__ import annotations

import json

import pycolmap
import pytest

from orbit_builder.annotate.pipeline import annotate
from orbit_dataset.media.full_sphere import video_projection
from orbit_dataset.sfm import mean_reprojection_error
from orbit_dataset.trajectories.files import read_trajectory
from tests.support.paths import shared_file

pytestmark = pytest.mark.slow


def test_real_clip_annotates_and_reports_truthfully(tmp_path):
    video = shared_file("real360", "valiant360_overpass-clip.mp4")
    res = annotate(str(video), tmp_path / "out", stride=2, face_size=384, workers=2, end=2.0,
                   cross_validation=False)
    rep = res.report
    assert rep["range"]["frames"] >= 55
    retry = rep["options"]["arguments"]["upsample_retry"]
    assert retry is not None and retry["first_try"]["keyframe_coverage"] < 0.8, retry
    assert rep["options"]["arguments"]["sift_first_octave"] == -1  # the model on disk is the upsampled one
    assert rep["options"]["sfm"]["options"]["sift_first_octave"] == -1
    assert rep["registered_fraction"] >= 0.8 and rep["segments"][0]["registration"]["tracked"] > 0
    seg = rep["segments"][0]
    model = tmp_path / "out" / seg["model_dir"]
    assert mean_reprojection_error(model) == pytest.approx(rep["mean_reprojection_px"], rel=1e-9)
    rec = pycolmap.Reconstruction(str(model))
    assert rec.num_reg_frames() == seg["n_keyframes_in_model"]
    frames = json.loads((tmp_path / "out" / "registered.json").read_text())["segments"]
    in_models = {rec2.images[i].name.split("/", 1)[1] for s in rep["segments"]
                 for rec2 in [pycolmap.Reconstruction(str(tmp_path / "out" / s["model_dir"]))]
                 for i in rec2.reg_image_ids()}
    n_est = sum(1 for s in frames for f in s["frames"] if f["name"] in in_models or f["how"] == "registered")
    assert n_est / rep["range"]["frames"] == pytest.approx(rep["registered_fraction"], rel=1e-12)
    assert len(read_trajectory(tmp_path / "out" / "trajectory.tum").timestamps) == seg["n_frames"]
    assert rep["scale"]["method"] == "none"
    # the full-sphere decision on the range annotated, as the rule gives it (no metadata: the frame test)
    assert rep["projection"] == json.loads(json.dumps(video_projection(video, end=2.0).to_dict()))
    assert rep["projection"]["status"] == "full-sphere" and rep["projection"]["method"] in ("metadata", "frames")
    assert json.loads((tmp_path / "out" / "report.json").read_text())["projection"] == rep["projection"]
    assert json.loads((tmp_path / "out" / "recipe.json").read_text())["sources"][0]["scale_method"] == "none"
