"""orbit_dataset.viewer.scene: the clip scene of ``orbit show`` holds the release's ground truth and
each prediction exactly as ``orbit eval`` scores and aligns it (its report, computed apart, is
the evidence), and decimates only the frustums."""

from __future__ import annotations

import numpy as np
import pytest

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.evaluation.report import NO_PREDICTION, UNREADABLE, evaluate_predictions
from orbit_dataset.viewer.scene import MAX_FRUSTUMS, clip_scene, error_colours, frustum_indices
from tests.support.clip_videos import built_with_videos
from tests.support.eval_fixtures import eval_release


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """(dataset folder with real videos and the stored release, prediction folders, eval report)."""
    rel, data, preds = built_with_videos(tmp_path_factory.mktemp("show"))
    report = evaluate_predictions(rel, preds, data_dir=data, keep_trajectories=True)
    return data, preds, report


def test_frustum_indices_decimate_to_at_most_the_maximum():
    assert list(frustum_indices(10)) == list(range(10))
    assert list(frustum_indices(10, every=3)) == [0, 3, 6, 9]
    for n in (499, 500, 501, 10_000, 123_457):
        idx = frustum_indices(n)
        assert len(idx) <= MAX_FRUSTUMS and idx[0] == 0 and np.all(np.diff(idx) == np.diff(idx)[0])
        assert n - 1 - idx[-1] < np.diff(idx)[0] if len(idx) > 1 else True  # spread over the whole clip
    assert len(frustum_indices(10_000)) == 500
    with pytest.raises(InvalidInputError, match="frustum spacing"):
        frustum_indices(10, every=0)


def test_error_colours_green_to_red():
    c = error_colours([0.0, 0.2, 0.4, 5.0, np.nan], 0.4)
    assert c.dtype == np.uint8
    assert c.tolist() == [[0, 255, 0], [255, 255, 0], [255, 0, 0], [255, 0, 0], [128, 128, 128]]


@pytest.mark.parametrize("clip_id", ["c0", "c1", "c2", "c4"])
def test_predictions_are_scored_and_aligned_as_orbit_eval_does(built, clip_id):
    data, preds, report = built
    scene = clip_scene(data, clip_id, [f"{m}={p}" for m, p in preds.items()])
    by_method = {r.method: r for r in report.results if r.clip_id == clip_id}
    kept = report.trajectories[clip_id].estimates
    clip = eval_release().clip(clip_id)
    np.testing.assert_array_equal(scene.world_from_camera, clip.world_from_camera())
    assert scene.frames is not None and scene.frames_missing is None
    for t in scene.predictions:
        r = by_method[t.name]
        assert t.metrics == r  # the very verdict and scores of the report
        if t.name not in kept:
            assert t.poses is None
            continue
        # the aligned centres are the report's top-view ones, and their RMS error is its ATE
        np.testing.assert_allclose(t.poses[:, :3, 3], kept[t.name], rtol=0, atol=1e-12)
        assert np.sqrt(np.mean(t.errors ** 2)) == pytest.approx(r.ate, rel=1e-12)
        assert t.estimated.sum() == r.n_estimated


def test_missing_unreadable_and_dropped_frames_are_marked(built):
    data, preds, _ = built
    c0 = {t.name: t for t in clip_scene(data, "c0", [f"{m}={p}" for m, p in preds.items()]).predictions}
    assert list(np.flatnonzero(~c0["partial"].estimated)) == [5, 6, 7, 8, 9]  # the frames the file lacks
    assert c0["good"].estimated.all()
    c1 = {t.name: t for t in clip_scene(data, "c1", [str(preds["broken"])]).predictions}
    assert c1["broken"].status == UNREADABLE and "c1.txt" in c1["broken"].cause and c1["broken"].failed
    c2 = {t.name: t for t in clip_scene(data, "c2", [str(preds["partial"])]).predictions}
    assert c2["partial"].status == NO_PREDICTION and c2["partial"].verdict() == "failed (no_prediction)"
    drift = clip_scene(data, "c1", [str(preds["drift"])]).predictions[0]
    assert drift.failed and drift.verdict().startswith("failed (ate>")


def test_unknown_clip_or_folder_raise_typed_errors(built, tmp_path):
    data, _, _ = built
    with pytest.raises(LookupError, match="nope"):
        clip_scene(data, "nope")
    with pytest.raises(FileNotFoundError):
        clip_scene(tmp_path / "missing", "c0")
