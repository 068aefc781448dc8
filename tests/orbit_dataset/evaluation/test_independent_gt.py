"""Issue 23 item 5 end to end, on a clip built the real way: plain pycolmap (tests/support/independent_gt.py)
against the exact synthetic ground truth of the embedded ``controls`` release's ``street-orbit``.

Why this clip and this range: ``orbit build controls --clips street-orbit`` (the Python API, into a
temporary folder) is the same path a user's build takes, and its ground truth is exact. ``mini``'s clips
all carry a challenge tag that degrades SfM on purpose; measured with this harness on ``mini`` 1.0.2 (frames
0-40, seed 0, 2026-12-24): ``snowfield-orbit`` (texture) 0.56 / 0.77 deg at gaps 10 / 30, ``canal-waypoints`` (fluid)
0.16 / 0.31, ``snowfield-scan`` 2.8 / 8.3, ``drive-cinematic`` (ego: the car in view) 6.1 / 18.5,
``night-crowd-original`` no model; the tag-free controls' ``street-orbit`` gives 0.06 / 0.11 (and
``street-cinematic``, a ground-plane view at 56 deg, 11 / 34: plain COLMAP's wrong model, whose
reprojection error is 1.07 px, not a wrong ground truth). So the positive check runs on ``street-orbit``.
Frames 0-90 at stride 5 (19 images; gaps 10 and 30 are 2 and 6 images apart) keep the COLMAP part to
about 10 s; the build (the 300-frame synthetic source, then 240 clip frames) takes 15-45 s by load.
"""

from __future__ import annotations

import numpy as np
import pytest

from orbit_builder.assemble.runner import build
from orbit_builder.authoring import wild
from orbit_dataset.evaluation.relative_rotation import ISSUE_THRESHOLDS, PASS
from tests.support.independent_gt import SEEDS, clip_evidence, write_frames
from tests.support.paths import REAL360

CLIP = "street-orbit"
FRAMES, STRIDE = (0, 91), 5


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("controls") / "orbit"
    report = build("controls", out, clip_ids=[CLIP], workers=1)
    assert report.ok, [(r.clip_id, r.status, r.error) for r in report.results]
    return out


@pytest.mark.slow
def test_plain_pycolmap_confirms_the_exact_ground_truth_and_the_shifted_control_fails(built, tmp_path):
    ev = clip_evidence(built, CLIP, frame_range=FRAMES, stride=STRIDE, seeds=SEEDS, work=tmp_path / "work")
    assert ev.n_given == 19 and ev.n_frames == 240
    assert ev.passed, [(r.seed, r.n_models, r.evidence and r.evidence.to_dict()) for r in ev.runs]
    run = next(r for r in ev.runs if r.seed == ev.passing_seed)
    chk, ctl = run.evidence.check, run.evidence.control
    assert run.evidence.status == PASS
    assert chk.coverage >= ISSUE_THRESHOLDS.min_coverage
    assert chk.median(10) < ISSUE_THRESHOLDS.max_median_deg and chk.median(30) < ISSUE_THRESHOLDS.max_median_deg
    assert min(g.n_pairs for g in chk.gaps) >= 10
    # the control fails by a wide margin at both gaps (measured: 3.9 and 6.4 deg), not at the edge of the bound
    assert ctl.median(10) > 4 * ISSUE_THRESHOLDS.max_median_deg and ctl.median(30) > 4 * ISSUE_THRESHOLDS.max_median_deg
    # the poses really are COLMAP's: another world frame and scale than the ground truth's
    est = run.est_world_from_camera
    reg = np.isfinite(est).all(axis=(1, 2))
    gt = write_frames(built, CLIP, tmp_path / "again", frame_range=(0, 1)).world_from_camera
    assert reg.sum() == chk.n_estimated and not np.allclose(est[reg][:, :3, :3], gt[reg][:, :3, :3], atol=1e-2)


def test_frames_are_the_clips_own_pixels_and_ground_truth(built, tmp_path):
    import cv2

    from orbit_dataset.dataset.frames import decode_frames
    from orbit_dataset.dataset.layout import built_rows

    frames = write_frames(built, CLIP, tmp_path / "img", frame_range=(10, 31), stride=10)
    assert frames.indices.tolist() == [10, 20, 30] and frames.names == ("000010.png", "000020.png", "000030.png")
    _, (row,) = built_rows(built, None, [CLIP])
    ref = decode_frames(built / row["video"], np.asarray(row["timestamps"])[[10, 20, 30]], row["fps"])
    for k, name in enumerate(frames.names):
        np.testing.assert_array_equal(cv2.imread(str(frames.image_dir / name))[..., ::-1], ref[k])
    np.testing.assert_array_equal(frames.world_from_camera, np.asarray(row["world_from_camera"]).reshape(-1, 4, 4))
    assert (frames.width, frames.height) == (row["width"], row["height"])
    np.testing.assert_array_equal(frames.K, np.asarray(row["K"]))


#: The wild clips the check holds on, one per source (orbit_builder.authoring.wild.INDEPENDENT_CHECK_CLIPS).
#: Measured on every wild clip (benchmarks/independent_gt.py, stride 2, seeds 0-2; docs/benchmarks.md):
#: ``overpass-orbit`` passes (0.116 / 0.235 deg at gaps 10 / 30, the shifted control 3.2 / 2.6 deg);
#: ``alcatraz-forward``, the walk seen along its direction, passes on every seed (0.14 / 0.17 deg, control
#: 3.2 / 4.4 deg), while the walk's side views do not (``alcatraz-scan`` 0.45 / 0.50 deg): there the
#: camera's translation past the near walls is confused with rotation (docs/wild.md).
WILD = sorted(wild.INDEPENDENT_CHECK_CLIPS.values())


@pytest.mark.slow
@pytest.mark.parametrize("clip_id", WILD)
def test_plain_pycolmap_confirms_the_real_ground_truth(clip_id, tmp_path):
    """The same check on the real release, built from the shared files (stride 2: every other frame;
    measured: overpass-orbit 17 s, alcatraz-forward 50 s, the build included)."""
    out = tmp_path / "orbit"
    report = build("wild", out, clip_ids=[clip_id], local_dir=REAL360, workers=1)
    assert report.ok, [(r.clip_id, r.status, r.error) for r in report.results]
    ev = clip_evidence(out, clip_id, stride=2, seeds=SEEDS, work=tmp_path / "work")
    assert ev.passed, [(r.seed, r.n_models, r.evidence and r.evidence.to_dict()) for r in ev.runs]
    run = next(r for r in ev.runs if r.seed == ev.passing_seed)
    chk, ctl = run.evidence.check, run.evidence.control
    assert chk.coverage >= ISSUE_THRESHOLDS.min_coverage
    assert chk.median(10) < ISSUE_THRESHOLDS.max_median_deg and chk.median(30) < ISSUE_THRESHOLDS.max_median_deg
    # the shifted control fails by a wide margin (measured: 2.6-4.4 deg), not at the edge of the bound
    assert ctl.median(10) > 4 * ISSUE_THRESHOLDS.max_median_deg and ctl.median(30) > 4 * ISSUE_THRESHOLDS.max_median_deg
