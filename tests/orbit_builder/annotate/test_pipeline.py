"""orbit annotate on a synthetic:// source against its exact ground truth, and the report against the
saved COLMAP model (recomputed with pycolmap, not read back from the pipeline)."""

from __future__ import annotations

import copy

import json
import shutil

import cv2
import numpy as np
import pycolmap
import pytest

from orbit_builder.annotate.pipeline import annotate
from orbit_builder.annotate.recipe import declared_projection
from orbit_builder.authoring.recipe import load_recipe
from orbit_dataset.cli import main
from orbit_dataset.errors import SfmError
from orbit_dataset.evaluation import fit_alignment
from orbit_dataset.evaluation.metrics import ate
from orbit_dataset.geometry.rotations import rotation_from_ypr
from orbit_dataset.sfm import mean_reprojection_error
from orbit_dataset.trajectories.files import read_trajectory

pytestmark = pytest.mark.slow


def _angle(R):
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def _gt_for(a, traj):
    idx = [int(np.argmin(np.abs(a.gt_times - t))) for t in traj.timestamps]
    assert np.allclose(a.gt_times[idx], traj.timestamps, atol=1e-6)
    return a.gt_poses[idx]


def _errors(a, traj):
    G, E = _gt_for(a, traj), traj.poses
    rel = [_angle((G[i, :3, :3].T @ G[i + 1, :3, :3]).T @ (E[i, :3, :3].T @ E[i + 1, :3, :3])) for i in range(len(G) - 1)]
    extent = float(np.linalg.norm(np.ptp(G[:, :3, 3], axis=0)))
    return {"rre": float(np.median(rel)), "ate_frac": ate(G, E) / extent, "sim": fit_alignment(G, E)}


def test_exact_ground_truth_recovered(annotated):
    traj = read_trajectory(annotated.out / "trajectory.tum")
    rep = annotated.report
    assert len(traj.timestamps) == rep["segments"][0]["n_frames"] >= 0.95 * rep["range"]["frames"]
    err = _errors(annotated, traj)
    assert err["rre"] < 0.05, err
    assert err["ate_frac"] < 0.01, err
    estimated = [f for f in json.loads((annotated.out / "registered.json").read_text())["segments"][0]["frames"]
                 if f["how"] != "interpolated"]
    assert len(estimated) >= 0.95 * rep["range"]["frames"]
    # metric scale from --camera-height: the Sim(3) to the exact GT is a scale of ~1
    assert rep["scale"]["method"] == "camera-height" and rep["scale"]["accepted"]
    assert err["sim"].scale == pytest.approx(1.0, rel=0.05)
    # -y is up: the alignment only turns about the vertical
    down = np.array([0.0, 1.0, 0.0])
    assert _angle(np.eye(3)) == 0
    tilt = float(np.degrees(np.arccos(np.clip(err["sim"].rotation @ down @ down, -1, 1))))
    assert tilt < 2.0, tilt
    assert rep["gravity"]["method"] == "ground-plane"
    # cross-validation on the crops passes on a clean street, with the supplement's threshold recorded
    cv = rep["cross_validation"]
    assert sorted(cv) == ["back", "left", "right"] and all(e["passed"] for e in cv.values()), cv
    assert all(e["thresholds"]["ate"] == pytest.approx(2 * e["tau"]) for e in cv.values())


def test_report_is_truthful(annotated):
    rep, out = annotated.report, annotated.out
    seg = rep["segments"][0]
    model_dir = out / seg["model_dir"]
    assert mean_reprojection_error(model_dir) == pytest.approx(rep["mean_reprojection_px"], rel=1e-9)
    rec = pycolmap.Reconstruction(str(model_dir))
    assert rec.num_reg_frames() == seg["n_keyframes_in_model"]
    assert rec.num_points3D() == seg["num_points3D"]
    frames = json.loads((out / "registered.json").read_text())["segments"]
    in_model = {rec.images[i].name.split("/", 1)[1] for i in rec.reg_image_ids()}
    n_est = sum(1 for s in frames for f in s["frames"] if f["name"] in in_model or f["how"] == "registered")
    assert n_est / rep["range"]["frames"] == pytest.approx(rep["registered_fraction"], rel=1e-12)
    tum = read_trajectory(out / "trajectory.tum")
    assert len(tum.timestamps) == len(frames[0]["frames"])
    assert rep["pycolmap_version"] == pycolmap.__version__
    assert rep["projection"] is None  # a synthetic:// source is rendered whole, nothing to test
    assert rep["options"]["sfm"]["options"]["matcher"] == "sequential"
    assert rep["options"]["sfm"]["mapper_options"]["ba_refine_sensor_from_rig"] is False
    for name in ("summary.txt", "top_view.png", "reprojection.png", "scale.png"):
        assert (out / name).stat().st_size > 0
    assert "features" in annotated.stderr and "mapping" in annotated.stderr  # progress for the stages
    # the stage timings are disjoint pieces of the run: they add up to (a little under) its total
    t = rep["timings_s"]
    stages = ("fetch", "source_frames", "cut_faces", "features", "matching", "mapping", "registration",
              "gravity_scale", "cross_validation")
    assert all(t[k] >= 0 for k in stages) and t["source_frames"] > 0
    assert 0.9 * t["total_before_report"] < sum(t[k] for k in stages) <= t["total_before_report"]
    # the segment's frame counts: keyframes + tracked + SIFT-registered + interpolated = frames
    reg = seg["registration"]
    n_key = sum(f["how"] == "keyframe" for f in frames[0]["frames"])
    assert reg["tracked"] + reg["sift_matched"] == seg["n_registered"] and reg["tracked"] > 0
    assert n_key + seg["n_registered"] + seg["n_interpolated"] == seg["n_frames"] == len(frames[0]["frames"])


def test_recipe_is_read_by_release_authoring(annotated):
    """The recipe exactly as orbit annotate wrote it (provenance and scale_method included) loads."""
    recipe = annotated.recipe
    src = recipe["sources"][0]
    assert src["scale_method"] == "camera-height" and recipe["provenance"]["annotation_tool"] == "orbit annotate"
    loaded = load_recipe(annotated.out / "recipe.json")
    s = loaded.sources[0]
    assert len(s.timestamps) == annotated.report["segments"][0]["n_frames"]
    assert s.scale_factor == pytest.approx(annotated.report["scale"]["value"])
    assert loaded.scale_methods == {s0["id"]: "camera-height" for s0 in recipe["sources"]}
    assert loaded.provenance["pycolmap_version"] == pycolmap.__version__
    assert loaded.clips[0].failed_faces == tuple(annotated.report["failed_faces"])
    assert "projection" not in src and s.projection is None  # a synthetic source: nothing declared


def test_a_declared_projection_reaches_the_recipe(annotated, tmp_path):
    # annotate --projection equirectangular (the report's decision is the override's): release authoring
    # honours the same declaration instead of testing the frames again
    override = {"status": "full-sphere", "method": "override", "defects": [], "measures": None, "metadata": None,
                "conclusive": True}
    shutil.copytree(annotated.out / "segments", tmp_path / "segments")  # the recipe's trajectory files
    for decision, expect in ((override, "equirectangular"), ({**override, "method": "frames"}, None), (None, None)):
        recipe = copy.deepcopy(annotated.recipe)
        recipe["sources"][0].update(declared_projection(decision))
        path = tmp_path / "recipe.json"
        path.write_text(json.dumps(recipe))
        assert load_recipe(path).sources[0].projection == expect
    assert annotated.report["projection"] is None and "projection" not in annotated.recipe["sources"][0]  # synthetic


def _recipe_the_old_way(rep: dict, video: str, license: str, attribution: str) -> dict:
    """The recipe as ``write_recipe`` used to derive it, by reading ``report.json`` back (the reference
    for the recipe now written from the typed stage results)."""
    base = "synthetic"
    sources, clips = [], []
    for s in rep["segments"]:
        sid = f"{base}-s{s['index']:02d}"
        sc = s["scale"]
        sources.append({"id": sid, "url": video, "license": license, "attribution": attribution,
                        "trajectory": s["tum"], "trajectory_format": "tum",
                        "scale_factor": float(sc.get("factor_applied", 1.0)),
                        "scale_method": sc["method"] if sc.get("accepted") else "none"})
        clips.append({"id": f"{sid}-c00", "source_id": sid, "start_s": s["start_s"], "n_frames": s["n_frames"],
                      "failed_faces": s["failed_faces"]})
    return {"name": base, "version": "1.0.0", "master_seed": 2025,
            "description": f"Clips of {video} with rig-SfM ground truth from orbit annotate (see provenance).",
            "sources": sources, "clips": clips,
            "provenance": {"annotation_tool": "orbit annotate", "pycolmap_version": rep["pycolmap_version"],
                           "colmap_version": rep["colmap_version"], "options": rep["options"]["arguments"],
                           "sfm_options": rep["options"]["sfm"]["options"],
                           "report": {"registered_fraction": rep["registered_fraction"],
                                      "mean_reprojection_px": rep["mean_reprojection_px"],
                                      "segments": [[s["start_s"], s["end_s"]] for s in rep["segments"]],
                                      "scale": {k: rep["scale"].get(k) for k in
                                                ("method", "value", "mu", "sigma", "accepted")},
                                      "gravity": rep["gravity"]["method"], "failed_faces": rep["failed_faces"]}}}


#: Keys of report.json that other code reads (the wild recipe, benchmarks, the viewer, these tests): they
#: stay, whatever is added.
REPORT_KEYS = {"video", "range", "source_size", "stride", "n_keyframes", "registered_fraction",
               "keyframe_registered_fraction", "mean_reprojection_px", "trajectory", "segments", "scale", "gravity",
               "cross_validation", "failed_faces", "interpolated_frames", "refusal_checks", "pycolmap_version",
               "colmap_version", "options", "timings_s", "seconds_per_frame", "conventions"}
SEGMENT_KEYS = {"index", "tum", "model_dir", "start_s", "end_s", "n_frames", "n_keyframes_in_model", "n_registered",
                "registration", "n_interpolated", "estimated_fraction", "interpolated_frames", "num_points3D",
                "mean_reprojection_px", "per_frame_reprojection_px", "gravity", "scale", "aligned_from_model",
                "baseline_ratio", "cross_validation", "failed_faces"}
ARGUMENT_KEYS = {"start", "end", "stride", "face_size", "mapper", "workers", "crop_hfov_deg", "scale", "camera_height",
                 "depth_hook", "flip_face", "seed", "upsample", "sift_first_octave", "upsample_retry", "mask",
                 "masked_fraction", "register_neighbors", "crossval_feature_fraction"}


def test_report_and_recipe_are_written_from_the_same_typed_results(annotated):
    """The recipe written from the typed stage results is exactly the one the report alone gives (as
    the old path derived it); the report keeps every key it had, its arguments record the run's config."""
    rep = annotated.report
    assert _recipe_the_old_way(rep, annotated.url, "CC0-1.0", "orbit synthetic") == annotated.recipe
    assert REPORT_KEYS <= set(rep) and all(SEGMENT_KEYS <= set(s) for s in rep["segments"])
    args = rep["options"]["arguments"]
    assert ARGUMENT_KEYS <= set(args)
    assert (args["stride"], args["face_size"], args["workers"]) == (annotated.stride, annotated.face_size, 2)
    assert args["camera_height"] == pytest.approx(annotated.camera_height) and args["scale"] is None
    assert args["upsample_retry"] is None and args["depth_hook"] is False
    assert set(rep["timings_s"]) >= {"fetch", "source_frames", "cut_faces", "features", "matching", "mapping",
                                     "registration", "gravity_scale", "cross_validation", "total_before_report"}


def _face_rotation_error(a, out, face_yaw):
    """Median rotation error (deg) of a face's cameras (world_from_rig @ declared face) vs the exact GT
    camera of that face (GT rig @ true face rotation), after the Sim(3) rotation of the rig centres."""
    traj = read_trajectory(out / "trajectory.tum")
    G = _gt_for(a, traj)
    sim = fit_alignment(G, traj.poses)
    R_true = rotation_from_ypr(face_yaw, 0.0, 0.0)
    rep = json.loads((out / "report.json").read_text())
    declared = dict(rep["options"]["sfm"]["rig"]["cameras"])["right"]
    R_decl = np.array(declared)[:3, :3]
    return float(np.median([_angle((G[i, :3, :3] @ R_true).T @ sim.rotation @ traj.poses[i, :3, :3] @ R_decl)
                            for i in range(len(G))]))


def _face_points(out, face):
    rec = pycolmap.Reconstruction(str(out / "sfm" / "models" / "00"))
    return sum(im.num_points3D for im in rec.images.values() if im.name.startswith(face + "/"))


def test_wrong_rig_is_much_worse_or_fails(annotated, tmp_path):
    """The right face declared at yaw -90: the rig trajectory may survive (the mapper drops that face), but
    that face's cameras are >= 10x worse against the exact GT and it carries almost no 3D points."""
    good = _face_rotation_error(annotated, annotated.out, 90.0)
    try:
        annotate(annotated.url, tmp_path / "bad", stride=annotated.stride, face_size=annotated.face_size, workers=2,
                 flip_face="right",
                 cross_validation=False, end=2.0)
    except SfmError:
        return
    bad = _face_rotation_error(annotated, tmp_path / "bad", 90.0)
    assert bad >= 10 * max(good, 0.01), (good, bad)
    assert _face_points(tmp_path / "bad", "right") < 0.1 * _face_points(annotated.out, "right")


def test_feature_mask_keeps_every_keypoint_off_the_masked_road(tmp_path):
    """``orbit annotate --mask``: a mask that blacks out the lower 35% of the sphere (where a car's hood
    or a rider would be) reaches COLMAP on every face: no keypoint COLMAP stored for a face image lies
    on a black pixel of that face's mask; the report records the mask and the masked fractions."""
    url = "synthetic://annot?seed=7&w=1024&h=512&fps=6&frames=12&tags=none"
    mask = np.full((256, 512), 255, np.uint8)
    mask[int(0.65 * 256):] = 0
    cv2.imwrite(str(tmp_path / "mask.png"), mask)
    out = tmp_path / "masked"
    assert main(["annotate", url, "--out", str(out), "--face-size", "160", "--stride", "2", "--workers", "2",
                 "--no-cross-validation", "--mask", str(tmp_path / "mask.png")]) == 0
    rep = json.loads((out / "report.json").read_text())
    args = rep["options"]["arguments"]
    assert args["mask"] == str(tmp_path / "mask.png")
    assert 0.2 < args["masked_fraction"]["faces/front"] < 0.5 and set(args["masked_fraction"]) >= {
        "faces/front", "faces/right", "faces/back", "faces/left", "crops/right"}
    face_masks = {f: cv2.imread(str(out / "work" / "masks" / "faces" / f"{f}.png"), cv2.IMREAD_UNCHANGED)
                  for f in ("front", "right", "back", "left")}
    n = 0
    with pycolmap.Database.open(str(out / "sfm" / "database.db")) as db:
        for im in db.read_all_images():
            xy = db.read_keypoints(im.image_id)[:, :2]
            col, row = np.floor(xy[:, 0]).astype(int), np.floor(xy[:, 1]).astype(int)  # COLMAP px -> pixel
            m = face_masks[im.name.split("/")[0]]
            assert np.all(m[row, col] == 255), im.name
            n += len(xy)
    assert n > 1000
    assert read_trajectory(out / "trajectory.tum").poses.shape[0] >= 10
