"""What ``orbit show ANNOTATION_DIR`` draws: the review view of an ``orbit annotate`` folder
(docs/annotation.md lists what the folder holds).

* each segment's rig trajectory ``segments/NN.tum`` (``world_from_rig``, the aligned world:
  OpenCV axes, ``-y`` up, metres when scaled) and how each of its frames got its pose
  (``registered.json``: ``keyframe``, ``registered`` (tracked or SIFT-registered), ``interpolated``);
* the sparse points of each segment's COLMAP model ``sfm/models/NN``, mapped into the aligned
  world as the annotation mapped the poses: ``x = factor * (aligned_from_model @ p)``
  (``report.json``'s ``aligned_from_model`` and ``scale.factor_applied``);
* the ground plane (through ``gravity.plane_point``, mapped the same way; its normal is the up
  axis, ``-y`` of the aligned world) and the up axis;
* each cross-validation crop of each segment: the single-camera model
  ``crossval/NN/<crop>/models/00``, Sim(3)-aligned (:func:`~orbit_dataset.evaluation.alignment.fit_alignment`,
  the Umeyama fit ``cross_validate`` uses) to the rig's crop camera ``world_from_rig @ rig_from_crop``
  on their common keyframes, with the report's verdict.

The COLMAP models are read with pycolmap (the ``[sfm]`` extra); without it the points and the
crops' trajectories are left out and :attr:`AnnotationScene.notes` says so.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orbit_dataset.errors import InvalidInputError, MissingDependencyError, OrbitFileNotFoundError
from orbit_dataset.evaluation.alignment import fit_alignment
from orbit_dataset.geometry.camera import CubeFace
from orbit_dataset.geometry.rotations import make_pose
from orbit_dataset.sfm.specs import import_pycolmap, matrix_from_rigid
from orbit_dataset.trajectories.files import read_trajectory

REPORT, TRAJECTORY, REGISTERED = "report.json", "trajectory.tum", "registered.json"
#: How a frame got its pose (``registered.json``).
HOWS = ("keyframe", "registered", "interpolated")


@dataclass(eq=False)
class Segment:
    """One segment: ``times`` (N,) source seconds, ``world_from_rig`` (N, 4, 4), ``how`` (N,)
    one of :data:`HOWS` per frame, ``names`` (N,) frame file names."""

    index: int
    times: np.ndarray
    world_from_rig: np.ndarray
    how: list
    names: list


@dataclass(eq=False)
class Crop:
    """A cross-validation crop of a segment: the report's ``entry`` (``passed``, ``ate``, ...),
    the rig's crop camera ``gt`` (K, 4, 4) and the crop model's poses Sim(3)-aligned to it
    ``aligned`` (K, 4, 4) on the common keyframes ``names``; None where not available (``note``)."""

    segment: int
    name: str
    entry: dict
    names: list = field(default_factory=list)
    gt: np.ndarray | None = None
    aligned: np.ndarray | None = None
    note: str | None = None

    @property
    def passed(self) -> bool:
        return bool(self.entry.get("passed"))

    def verdict(self) -> str:
        e = self.entry
        if e.get("passed"):
            return "passed"
        return "FAILED" + (f" ({e['error']})" if e.get("error") else
                           f" ({', '.join(k for k, ok in (e.get('checks') or {}).items() if not ok)})")


@dataclass(eq=False)
class AnnotationScene:
    """An annotation folder to review. ``points`` (P, 3) and ``point_colours`` (P, 3) uint8 in
    the aligned world; ``up`` (3,) the up axis there; ``plane_point`` (3,) or None."""

    folder: Path
    report: dict
    segments: list
    points: np.ndarray
    point_colours: np.ndarray
    up: np.ndarray
    plane_point: np.ndarray | None
    crops: list
    notes: list = field(default_factory=list)


def is_annotation(folder) -> bool:
    """True when ``folder`` looks like an ``orbit annotate`` output (report.json + trajectory.tum)."""
    return (Path(folder) / REPORT).is_file() and (Path(folder) / TRAJECTORY).is_file()


def _to_aligned(points: np.ndarray, seg: dict) -> np.ndarray:
    A = np.asarray(seg["aligned_from_model"], dtype=np.float64)
    factor = float((seg.get("scale") or {}).get("factor_applied") or 1.0)
    return factor * (np.asarray(points, dtype=np.float64) @ A[:3, :3].T + A[:3, 3])


def _pycolmap():
    return import_pycolmap()


def _model_points(model_dir: Path):
    rec = _pycolmap().Reconstruction(str(model_dir))
    pts = list(rec.points3D.values())
    xyz = np.array([p.xyz for p in pts], dtype=np.float64).reshape(-1, 3)
    rgb = np.array([p.color for p in pts], dtype=np.uint8).reshape(-1, 3)
    return xyz, rgb


def _model_poses(model_dir: Path) -> dict:
    """frame name -> world_from_camera of a single-camera COLMAP model."""
    rec = _pycolmap().Reconstruction(str(model_dir))
    return {rec.images[i].name.split("/", 1)[-1]: np.linalg.inv(matrix_from_rigid(rec.images[i].cam_from_world()))
            for i in rec.reg_image_ids()}


def _crops(folder: Path, rep: dict, seg: Segment, seg_rep: dict) -> list:
    names = rep["options"]["crops"]["names"]
    yaws = rep["options"]["crops"]["yaw_deg"]
    hfov = rep["options"]["crops"]["hfov_deg"]
    out = []
    for name, yaw in zip(names, yaws):
        entry = (seg_rep.get("cross_validation") or {}).get(name)
        if entry is None:
            continue
        crop = Crop(seg.index, name, entry)
        model = folder / "crossval" / f"{seg.index:02d}" / name / "models" / "00"
        if not model.is_dir():
            crop.note = f"no crop model ({model} is missing)"
            out.append(crop)
            continue
        est = _model_poses(model)
        pose_of = dict(zip(seg.names, seg.world_from_rig))
        common = sorted(set(est) & set(pose_of))
        if len(common) < 3:
            crop.note = f"the crop model poses {len(common)} of the segment's frames"
            out.append(crop)
            continue
        rig_from_crop = make_pose(CubeFace(name, float(yaw), 0.0, 0.0, hfov_deg=float(hfov)).rig_from_view)
        gt = np.stack([pose_of[n] @ rig_from_crop for n in common])
        e = np.stack([est[n] for n in common])
        crop.names, crop.gt, crop.aligned = common, gt, fit_alignment(gt, e, "sim3").apply_poses(e)
        out.append(crop)
    return out


def annotation_scene(folder) -> AnnotationScene:
    """Read an ``orbit annotate`` folder into an :class:`AnnotationScene`.

    Raises:
        OrbitFileNotFoundError: ``folder`` is not an annotation folder. InvalidInputError: its
        report.json cannot be read.
    """
    folder = Path(folder)
    if not is_annotation(folder):
        raise OrbitFileNotFoundError(f"{folder} is not an `orbit annotate` output folder (no {REPORT} and "
                                     f"{TRAJECTORY}); make one with `orbit annotate VIDEO --out {folder}`")
    try:
        rep = json.loads((folder / REPORT).read_text(encoding="utf-8"))
        reg = json.loads((folder / REGISTERED).read_text(encoding="utf-8")) if (folder / REGISTERED).is_file() else {}
    except ValueError as exc:
        raise InvalidInputError(f"{folder}: report.json / registered.json cannot be read ({exc}); re-run "
                                "`orbit annotate`") from None
    how = {s["index"]: s["frames"] for s in reg.get("segments", [])}
    segments, notes = [], []
    for s in rep["segments"]:
        traj = read_trajectory(folder / s["tum"], "tum")
        frames = how.get(s["index"], [])
        kinds = [f["how"] for f in frames] if len(frames) == len(traj) else ["registered"] * len(traj)
        names = [f["name"] for f in frames] if len(frames) == len(traj) else [""] * len(traj)
        segments.append(Segment(s["index"], traj.timestamps, traj.poses, kinds, names))
    xyz, rgb, crops = np.zeros((0, 3)), np.zeros((0, 3), np.uint8), []
    try:
        parts = [(_to_aligned(p, s), c) for s in rep["segments"]
                 for p, c in [_model_points(folder / s["model_dir"])] if (folder / s["model_dir"]).is_dir()]
        if parts:
            xyz, rgb = np.concatenate([p for p, _ in parts]), np.concatenate([c for _, c in parts])
        for seg, s in zip(segments, rep["segments"]):
            crops += _crops(folder, rep, seg, s)
    except MissingDependencyError:
        notes.append("pycolmap is not installed (pip install 'orbit-dataset[sfm]'): no sparse points and no "
                     "cross-validation trajectories")
        crops = [Crop(seg.index, n, e, note="pycolmap not installed") for seg, s in zip(segments, rep["segments"])
                 for n, e in (s.get("cross_validation") or {}).items()]
    g = rep["segments"][0].get("gravity") or {}
    plane = g.get("plane_point")
    plane_point = _to_aligned(np.asarray(plane)[None], rep["segments"][0])[0] if plane is not None else None
    up = np.array([0.0, -1.0, 0.0])  # the aligned world's up (gravity.py makes -y up)
    return AnnotationScene(folder, rep, segments, xyz, rgb, up, plane_point, crops, notes)


__all__ = ["AnnotationScene", "Crop", "HOWS", "Segment", "annotation_scene", "is_annotation"]
