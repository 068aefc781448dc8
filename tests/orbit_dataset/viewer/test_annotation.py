"""orbit_dataset.viewer.annotation and its recording: the review view of the shared annotated
synthetic street (tests/support/annotate_fixture.py), checked against the annotation's own
files read apart (numpy on the TUM text, its report.json) and read back from the .rrd with
rerun's API."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from orbit_dataset.errors import OrbitFileNotFoundError
from orbit_dataset.viewer.annotation import annotation_scene, is_annotation
from orbit_dataset.viewer.recording import HOW_COLOURS, write_annotation_recording
from tests.support.rerun_read import chunks, column

F32 = 1e-6


@pytest.fixture(scope="module")
def scene(annotated):
    return annotation_scene(annotated.out)


def test_segments_are_the_tum_files_with_how_each_frame_was_posed(scene, annotated):
    rep = annotated.report
    assert len(scene.segments) == len(rep["segments"])
    for seg, s in zip(scene.segments, rep["segments"]):
        rows = np.loadtxt(annotated.out / s["tum"], ndmin=2)
        np.testing.assert_allclose(seg.times, rows[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(seg.world_from_rig[:, :3, 3], rows[:, 1:4], rtol=0, atol=1e-9)
        np.testing.assert_allclose(seg.world_from_rig[:, :3, :3], Rotation.from_quat(rows[:, 4:8]).as_matrix(),
                                   atol=1e-6)
        assert seg.how.count("interpolated") == s["n_interpolated"]
        assert seg.how.count("registered") == s["registration"]["tracked"] + s["registration"]["sift_matched"]
        assert seg.how.count("keyframe") == s["n_keyframes_in_model"]
        assert [f["name"] for f in s["interpolated_frames"]] == [n for n, h in zip(seg.names, seg.how)
                                                                 if h == "interpolated"]


def test_points_plane_and_up_are_in_the_aligned_world(scene, annotated):
    rep = annotated.report
    assert len(scene.points) == sum(s["num_points3D"] for s in rep["segments"])
    s0 = rep["segments"][0]
    A = np.asarray(s0["aligned_from_model"])
    # the aligned world's up is -y: the model's up maps there
    np.testing.assert_allclose(A[:3, :3] @ np.asarray(s0["gravity"]["up"]), [0, -1, 0], atol=1e-9)
    np.testing.assert_array_equal(scene.up, [0, -1, 0])
    # the ground plane lies the camera height below the rig (y grows downwards), in metres
    heights = scene.plane_point[1] - scene.segments[0].world_from_rig[:, 1, 3]
    assert np.median(heights) == pytest.approx(annotated.camera_height, rel=0.1)
    # and the sparse points of the street's ground are on it
    below = scene.points[np.abs(scene.points[:, 1] - scene.plane_point[1]) < 0.05 * annotated.camera_height]
    assert len(below) > 0.2 * len(scene.points)


def test_crops_are_aligned_as_the_cross_validation_scored_them(scene, annotated):
    cv = annotated.report["segments"][0]["cross_validation"]
    assert sorted(c.name for c in scene.crops) == sorted(cv)
    for c in scene.crops:
        assert c.entry == cv[c.name] and c.passed == cv[c.name]["passed"]
        ate = np.sqrt(np.mean(np.sum((c.aligned[:, :3, 3] - c.gt[:, :3, 3]) ** 2, axis=1)))
        assert ate == pytest.approx(cv[c.name]["ate"], rel=1e-6)
        assert len(c.names) == cv[c.name]["n_frames"]


def test_the_recording_holds_the_review(scene, tmp_path):
    found = chunks(write_annotation_recording(scene, tmp_path / "review.rrd"))
    seg = scene.segments[0]
    _, strips = column(found, "/world/segments/00/path", "LineStrips3D:strips")
    c = seg.world_from_rig[:, :3, 3]
    np.testing.assert_allclose(np.asarray(strips[0][0]), c, rtol=F32, atol=F32 * np.abs(c).max())
    _, colours = column(found, "/world/segments/00/frames", "Points3D:colors")
    want = [int.from_bytes(bytes(HOW_COLOURS[h]) + b"\xff", "big") for h in seg.how]
    assert list(colours[0]) == want
    _, pts = column(found, "/world/points", "Points3D:positions")
    assert len(pts[0]) == len(scene.points)
    for crop in scene.crops:
        _, labels = column(found, f"/world/crops/00/{crop.name}/aligned", "LineStrips3D:labels")
        assert labels[0][0] == f"{crop.name}: {crop.verdict()}"
    _, summary = column(found, "/summary", "TextDocument:text")
    assert "| 00 |" in summary[0][0]


def test_a_folder_that_is_no_annotation_is_refused(tmp_path):
    assert not is_annotation(tmp_path)
    with pytest.raises(OrbitFileNotFoundError, match="orbit annotate"):
        annotation_scene(tmp_path)
