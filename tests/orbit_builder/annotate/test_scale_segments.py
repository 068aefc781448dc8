"""Metric scale by ``--scale F`` and by the depth hook (an exact depth from the synthetic world's own ray
caster, and a noisy one the paper's sigma < mu rule refuses), and several reconstructions becoming
several segments, on the session's annotated synthetic street."""

from __future__ import annotations

import hashlib
import json
import shutil

import cv2
import numpy as np
import pycolmap
import pytest

from orbit_builder.annotate import rig, segments
from orbit_builder.annotate.faces import CutFrames
from orbit_builder.annotate.scale import scale_from_depth
from orbit_dataset.cli import main
from orbit_dataset.evaluation import fit_alignment
from orbit_dataset.geometry.camera import cube_faces, equirect_pixels_from_rays, pixel_grid, rays_from_pinhole_pixels
from orbit_dataset.sfm import RegisteredFrame, SfmModel, SfmResult
from orbit_dataset.sfm.specs import matrix_from_rigid
from orbit_dataset.synthetic import parse_synthetic_url
from orbit_dataset.synthetic.world import get_world
from orbit_dataset.trajectories.files import read_trajectory

pytestmark = pytest.mark.slow


def _gt_for(a, times):
    idx = [int(np.argmin(np.abs(a.gt_times - t))) for t in times]
    assert np.allclose(a.gt_times[idx], times, atol=1e-6)
    return a.gt_poses[idx]


def _true_model_scale(a) -> float:
    """Metres per model unit of segment 0, from the exact GT: trajectory = factor * rigid(model), and the
    Sim(3) of the trajectory onto the GT carries what is left."""
    traj = read_trajectory(a.out / "trajectory.tum")
    sim = fit_alignment(_gt_for(a, traj.timestamps), traj.poses)
    return sim.scale * a.report["segments"][0]["scale"]["factor_applied"]


def _model_world_from_rig(model_dir) -> dict:
    """frame name -> (4, 4) world_from_rig of a saved rig model, read with pycolmap (front face = rig frame)."""
    rec = pycolmap.Reconstruction(str(model_dir))
    out = {}
    for im in rec.images.values():
        if im.has_pose and im.name.startswith("front/"):
            out[im.name.split("/", 1)[1]] = np.linalg.inv(matrix_from_rigid(im.cam_from_world()))
    return out


class ExactDepth:
    """``depth_fn(rgb, K)`` for the annotated street's face images: identifies the image by its pixels,
    then z-depth (metres) of each pixel from the renderer's ray-hit distances (``SyntheticWorld.hits``),
    sampled along the pixel's ray in the equirect grid. ``per_frame_factor`` spoils it per frame."""

    def __init__(self, a, per_frame_factor=None):
        self.world = get_world(parse_synthetic_url(a.url))
        self.rot = {f.name: f.rig_from_view for f in cube_faces()}
        self.lookup = {}
        for face in self.rot:
            for path in sorted((a.out / "work" / "images" / face).glob("*.png")):
                rgb = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
                self.lookup[hashlib.sha1(rgb.tobytes()).hexdigest()] = (face, int(path.stem))
        self.factor = per_frame_factor or (lambda i: 1.0)
        self.calls = 0

    def __call__(self, rgb, K):
        face, i = self.lookup[hashlib.sha1(np.ascontiguousarray(rgb).tobytes()).hexdigest()]
        self.calls += 1
        h, w = rgb.shape[:2]
        rays = rays_from_pinhole_pixels(pixel_grid(w, h), K)  # unit, camera frame
        hits = self.world.hits(i)
        H, W = hits.t.shape
        uv = equirect_pixels_from_rays(rays @ self.rot[face].T, W, H).astype(np.float32)
        t = np.where(np.isfinite(hits.t), hits.t, np.nan).astype(np.float32)
        dist = cv2.remap(t, uv[..., 0], uv[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        return dist * rays[..., 2] * self.factor(i)


def test_depth_hook_recovers_the_metric_scale(annotated):
    seg = annotated.report["segments"][0]
    model_dir, image_dir = annotated.out / seg["model_dir"], annotated.out / "work" / "images"
    truth = _true_model_scale(annotated)
    depth = ExactDepth(annotated)
    got = scale_from_depth(depth, model_dir, image_dir)
    assert got["method"] == "depth" and got["accepted"] and got["n_frames"] == seg["n_keyframes_in_model"]
    assert depth.calls == 4 * seg["n_keyframes_in_model"]
    assert got["value"] == pytest.approx(truth, rel=0.05), (got["value"], truth)
    assert got["sigma"] < 0.05 * got["mu"]
    # the camera-height estimate of the same model agrees with the depth one (two independent routes)
    assert annotated.report["scale"]["value"] == pytest.approx(got["value"], rel=0.05)


def test_depth_hook_refuses_an_inconsistent_depth_model(annotated):
    seg = annotated.report["segments"][0]
    # a depth model whose scale jumps by 1000x every 4th keyframe: sigma_S > mu_S
    noisy = ExactDepth(annotated, per_frame_factor=lambda i: 100.0 if (i // annotated.stride) % 4 == 0 else 0.1)
    got = scale_from_depth(noisy, annotated.out / seg["model_dir"], annotated.out / "work" / "images")
    assert got["method"] == "depth" and got["n_frames"] == seg["n_keyframes_in_model"]
    assert got["sigma"] >= got["mu"] and not got["accepted"] and got["value"] is None


def test_scale_factor_is_applied_and_recorded(annotated, tmp_path):
    """--scale F on the first 2 s, no cross-validation: the trajectory is F x the saved model (aligned), the
    recipe says so, the summary says cross-validation was not run, and authoring takes it as written."""
    F = 2.5
    out = tmp_path / "scaled"
    assert main(["annotate", annotated.url, "--out", str(out), "--face-size", str(annotated.face_size), "--stride",
                 str(annotated.stride), "--workers", "2", "--end", "2.0", "--scale", str(F), "--no-cross-validation",
                 "--license", "CC0-1.0", "--attribution", "orbit synthetic"]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["scale"]["method"] == "factor" and rep["scale"]["value"] == F and rep["scale"]["factor_applied"] == F
    seg = rep["segments"][0]
    A = np.array(seg["aligned_from_model"])
    model = _model_world_from_rig(out / seg["model_dir"])
    traj = read_trajectory(out / "trajectory.tum")
    names = [f["name"] for f in json.loads((out / "registered.json").read_text())["segments"][0]["frames"]]
    checked = 0
    for name, T in zip(names, traj.poses):
        if name in model:
            expect = A @ model[name]
            np.testing.assert_allclose(T[:3, :3], expect[:3, :3], atol=1e-6)
            np.testing.assert_allclose(T[:3, 3], F * expect[:3, 3], atol=1e-6)
            checked += 1
    assert checked == seg["n_keyframes_in_model"] >= 5
    recipe = json.loads((out / "recipe.json").read_text())
    assert [(s["scale_method"], s["scale_factor"]) for s in recipe["sources"]] == [("factor", F)] * len(rep["segments"])
    summary = (out / "summary.txt").read_text()
    assert "failed faces not run" in summary and "failed faces none" not in summary
    assert rep["cross_validation"] == {}


def _segment_inputs(annotated, tmp_path):
    """(CutFrames, database copy, image dir, frame names) of the annotated street for build_segments."""
    db = tmp_path / "database.db"
    shutil.copyfile(annotated.out / "sfm" / "database.db", db)  # registration writes features into it
    image_dir = annotated.out / "work" / "images"
    names = sorted(p.name for p in (image_dir / "front").glob("*.png"))
    times = np.array([int(n[:-4]) for n in names]) / 6.0
    cut = CutFrames(times=times, names=names, faces=cube_faces(), crops=[], face_size=annotated.face_size,
                    crop_size=annotated.face_size, brightness=np.zeros(len(names)), thumbs=np.zeros((0, 32, 64)),
                    source_size=(1024, 512), image_dir=image_dir)
    return cut, db, image_dir, names


def _median_relative_rotation_error(annotated, seg) -> float:
    G = _gt_for(annotated, seg.times)
    E = seg.world_from_rig
    rel = [np.degrees(np.arccos(np.clip((np.trace((G[i, :3, :3].T @ G[i + 1, :3, :3]).T
                                                  @ (E[i, :3, :3].T @ E[i + 1, :3, :3])) - 1) / 2, -1, 1)))
           for i in range(len(G) - 1)]
    return float(np.median(rel))


def test_frames_the_tracker_cannot_pose_are_registered_by_sift(annotated, tmp_path, monkeypatch):
    """The tracker leaves two frames unposed (as it would a blurred or occluded frame): SIFT registration
    poses them, the segment lists them as ``sift_registered``, and the poses still match the exact GT."""
    seg0 = annotated.report["segments"][0]
    model_dir = annotated.out / seg0["model_dir"]
    poses = _model_world_from_rig(model_dir)
    cut, db, image_dir, names = _segment_inputs(annotated, tmp_path)
    result = SfmResult([SfmModel(0, model_dir, {}, poses, [], 0, 0.0, {}, {})], db, image_dir, [], {})
    others = [n for n in names if n not in poses]
    refused = others[1:3]
    real = segments.track_frames
    calls = []

    def tracker(model_path, image_root, frames, **kw):
        calls.append(list(frames))
        out = real(model_path, image_root, frames, **kw)
        for n in refused:
            out[n] = RegisteredFrame(n, None, {}, 0, 0)
        return out

    monkeypatch.setattr(segments, "track_frames", tracker)
    opts = rig.sfm_options(workers=2, face_size=annotated.face_size)
    (seg,) = segments.build_segments(cut, result, rig.rig_spec(cut), opts, stride=annotated.stride)
    assert calls and set(refused) <= set(calls[0])
    assert [cut.names[i] for i in seg.sift_registered] == refused
    assert all(seg.how[list(seg.frames).index(names.index(n))] == "registered" for n in refused)
    assert seg.estimated_fraction >= 0.95
    assert _median_relative_rotation_error(annotated, seg) < 0.05


def test_two_reconstructions_make_two_segments(annotated, tmp_path):
    """Two models (the saved one's keyframes split in two halves, a gap of one keyframe between them) go
    through the segment stage: two disjoint contiguous segments, largest first, every frame between the
    first and last keyframe of each posed (none extrapolated), the in-between frames registered, each matching the exact GT."""
    seg0 = annotated.report["segments"][0]
    model_dir = annotated.out / seg0["model_dir"]
    poses = _model_world_from_rig(model_dir)
    keys = sorted(poses)
    first, second = keys[: len(keys) // 2 + 1], keys[len(keys) // 2 + 2:]  # one keyframe left out between

    def model(i, names):
        return SfmModel(i, model_dir, {}, {n: poses[n] for n in names}, [], 0, 0.0, {}, {})

    cut, db, image_dir, names = _segment_inputs(annotated, tmp_path)
    result = SfmResult([model(0, first), model(1, second)], db, image_dir, [], {})
    opts = rig.sfm_options(workers=2, face_size=annotated.face_size)
    segs = segments.build_segments(cut, result, rig.rig_spec(cut), opts, stride=annotated.stride)
    assert len(segs) == 2
    a, b = segs
    assert a.index == 0 and b.index == 1 and len(a.frames) >= len(b.frames)
    assert not set(a.frames) & set(b.frames)
    for s, ks in ((a, first), (b, second)):
        assert np.array_equal(s.frames, np.arange(s.frames[0], s.frames[-1] + 1))
        assert s.frames[0] <= names.index(ks[0]) and names.index(ks[-1]) <= s.frames[-1]
        assert "registered" in s.how and s.estimated_fraction >= 0.95
        assert not s.sift_registered  # the tracker posed every frame between the keyframes
        assert _median_relative_rotation_error(annotated, s) < 0.05
    # the keyframe left out lies beyond both spans' reach (stride - 1 frames): no segment extrapolates to it
    gap = names.index(keys[len(keys) // 2 + 1])
    assert gap not in a.frames and gap not in b.frames
