"""Cross-validate an existing annotation on more crops: stage 7 again, without the rig SfM.

The paper cross-validates the crops at yaw 90/180/270 and leaves out the front, because its ORB-SLAM2
bootstrap starts there (Sec. 3.3). ``orbit annotate`` has no such bootstrap (docs/annotation.md,
"Deviations from the paper"), so a front crop is as independent a check of its ground truth as the
other three. :func:`cross_validate_more` runs stage 7 (:func:`.crossval.cross_validate_faces`, the
same thresholds) on the crops you name, against the committed ground truth of an annotation folder
(``segments/NN.tum``), with the annotation's own settings read back from its ``report.json``: the
frame range, the keyframe stride, the face size, the crop HFOV and the SfM options. The rig SfM is
not run again, so the ground truth does not change.

The verdicts go to ``cross_validation_more.json`` beside ``report.json`` (written atomically; crops
checked earlier are kept unless checked again); ``report.json`` itself is left as annotate wrote it.

Conventions: :mod:`orbit_dataset.conventions` (``world_from_rig``, OpenCV axes; yaw as declared there).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import tempfile
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from orbit_builder.annotate import crossval
from orbit_builder.annotate.faces import ALL_CROP_YAWS, cut_faces, cut_masks, read_mask
from orbit_builder.annotate.frames import iter_frames, local_video, projection_decision
from orbit_builder.annotate.rig import keyframe_names
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.files import atomic_write_text
from orbit_dataset.sfm import SfmOptions
from orbit_dataset.trajectories.files import read_trajectory

#: The file :func:`cross_validate_more` writes in the annotation folder.
MORE_FILE = "cross_validation_more.json"
#: Times of the committed trajectory and of the frames decoded again must agree within this (s).
TIME_TOLERANCE_S = 1e-4


def read_more(annotation_dir) -> dict:
    """The ``cross_validation_more.json`` of an annotation folder ({} when there is none)."""
    path = Path(annotation_dir) / MORE_FILE
    if not path.is_file():
        return {}
    return json.loads(path.read_text(encoding="utf-8"))


def _report(annotation_dir: Path) -> dict:
    path = annotation_dir / "report.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InvalidInputError(f"{annotation_dir}: no report.json ({exc.strerror}); give the --out folder of a "
                                "finished `orbit annotate` run") from exc


def _sfm_options(recorded: dict) -> SfmOptions:
    names = {f.name for f in dataclasses.fields(SfmOptions)}
    return SfmOptions(**{k: v for k, v in recorded.items() if k in names})


def _frame_indices(frame_times: np.ndarray, times, tum: Path, video: str) -> list[int]:
    """The index of the decoded frame at each trajectory time (both increasing), or the refusal naming
    the first time no frame matches within :data:`TIME_TOLERANCE_S`."""
    times = np.asarray(times, dtype=np.float64)
    if not len(frame_times):
        raise InvalidInputError(f"{video}: no frame was decoded in the annotation's range")
    right = np.clip(np.searchsorted(frame_times, times), 1, len(frame_times) - 1) if len(frame_times) > 1 \
        else np.zeros(len(times), dtype=int)
    left = np.maximum(right - 1, 0)
    ks = np.where(np.abs(frame_times[left] - times) <= np.abs(frame_times[right] - times), left, right)
    bad = np.flatnonzero(np.abs(frame_times[ks] - times) > TIME_TOLERANCE_S)
    if bad.size:
        raise InvalidInputError(f"{tum}: no decoded frame of {video} at t = {times[bad[0]]:.4f} s: is this the "
                                "video the annotation was made from?")
    return ks.tolist()


def cross_validate_more(video: str, annotation_dir, faces: Sequence[str], *, mask=None,
                        projection: str | None = None, work_dir=None,
                        progress: Callable[[str, int, int | None], None] | None = None) -> dict:
    """Cross-validate the annotation in ``annotation_dir`` of ``video`` on the crops ``faces``.

    Args:
        video: the video the annotation was made from (file, URL or ``synthetic://``), as given to annotate.
        annotation_dir: the ``--out`` folder of that ``orbit annotate`` run (``report.json``, ``segments/``).
        faces: crop names, from :data:`.faces.ALL_CROP_YAWS` (``front``, ``right``, ``back``, ``left``).
        mask: the feature mask the annotation used (path or array); default: the path its report records.
        projection: as given to annotate (None: decided from the file again).
        work_dir: scratch folder (default: a temporary one, removed).
        progress: ``progress(stage, done, total)``.

    Returns:
        The content written to ``cross_validation_more.json``: ``{"video", "settings", "segments": [{"index",
        "tum", "cross_validation": {face: entry}}]}``, each entry as in ``report.json``'s cross-validation
        (``passed``, ``ate``, ``rpe_r``, ``rpe_t``, ``tau``, ``thresholds``, ``checks`` or ``error``).

    Raises:
        InvalidInputError: an unknown crop name, a folder without ``report.json``, a mask that cannot be
            found, or frames that do not line up with the committed trajectory (another video).
    """
    annotation_dir = Path(annotation_dir)
    bad = [f for f in faces if f not in ALL_CROP_YAWS]
    if bad or not faces:
        raise InvalidInputError(f"unknown crop(s) {bad or list(faces)}: choose from {sorted(ALL_CROP_YAWS)}")
    rep = _report(annotation_dir)
    args = rep["options"]["arguments"]
    if mask is None and args.get("mask"):
        mask = Path(args["mask"])
        if not mask.is_file():
            raise InvalidInputError(f"the annotation used the mask {args['mask']}, which is not there from here: "
                                    "pass it with --mask")
    mask_image = read_mask(mask) if mask is not None else None
    say = progress or (lambda *a: None)
    own = work_dir is None
    work = Path(tempfile.mkdtemp(prefix="orbit-recheck-")) if own else Path(work_dir)
    try:
        start, end = float(args["start"]), args.get("end")
        path = local_video(video, work / "cache")
        projection_decision(video, path, start, end, projection)
        frames = iter_frames(video, path, start, end, projection, checked=True)
        cut = cut_faces(frames, work / "images", work / "crops", face_size=int(args["face_size"]),
                        crop_hfov_deg=float(args["crop_hfov_deg"]),
                        crop_yaws={f: ALL_CROP_YAWS[f] for f in faces}, rig_faces=False,
                        progress=lambda k: say("cut crops", k, None))
        if mask_image is not None:
            cut_masks(mask_image, work / "masks", cut)
        options = _sfm_options(rep["options"]["sfm"]["options"])
        keyframes = set(keyframe_names(cut, int(args["stride"])))
        segments = []
        for seg in rep["segments"]:
            traj = read_trajectory(annotation_dir / seg["tum"], "tum")
            interpolated = {int(e["index"]) for e in seg.get("interpolated_frames") or []}
            ks = _frame_indices(cut.times, traj.timestamps, annotation_dir / seg["tum"], video)
            kf = {cut.names[k]: pose for k, pose in zip(ks, np.asarray(traj.poses, dtype=np.float64))
                  if cut.names[k] in keyframes and k not in interpolated}
            cv = crossval.cross_validate_faces(cut, sorted(kf), kf, work / "crossval" / f"{seg['index']:02d}",
                                               options, progress=lambda k: say("cross-validation", k, len(faces)))
            segments.append({"index": seg["index"], "tum": seg["tum"], "cross_validation": cv})
        out = _merged(read_more(annotation_dir), video, rep, faces, segments)
        atomic_write_text(annotation_dir / MORE_FILE, json.dumps(out, indent=1, sort_keys=True) + "\n")
        return out
    finally:
        if own:
            shutil.rmtree(work, ignore_errors=True)


def _merged(old: dict, video: str, rep: dict, faces: Sequence[str], segments: list) -> dict:
    """The new verdicts over the old file's (same segments), the old crops not checked again kept."""
    by_index = {s["index"]: s for s in old.get("segments", [])}
    for seg in segments:
        prev = by_index.get(seg["index"], {}).get("cross_validation", {})
        seg["cross_validation"] = {**{f: e for f, e in prev.items() if f not in faces}, **seg["cross_validation"]}
    args = rep["options"]["arguments"]
    return {"video": str(video), "faces": sorted({*old.get("faces", []), *faces}),
            "settings": {"stride": args["stride"], "face_size": args["face_size"],
                         "crop_hfov_deg": args["crop_hfov_deg"], "start": args["start"], "end": args.get("end"),
                         "sfm_options": rep["options"]["sfm"]["options"],
                         "yaws_deg": {f: ALL_CROP_YAWS[f] for f in sorted({*old.get("faces", []), *faces})}},
            "segments": segments,
            "pycolmap_version": rep.get("pycolmap_version")}
