"""``orbit annotate`` as a function: :func:`annotate` runs every stage of :mod:`orbit_builder.annotate`.

Outputs in ``out`` (docs/annotation.md): ``trajectory.tum`` (``world_from_rig`` of every frame of the
largest segment, source-timeline seconds, -y up, metres when scaled), ``segments/NN.tum``,
``sfm/models/NN`` (the COLMAP model of each segment, SfM frame; ``aligned_from_model`` and the scale
in the report map it to the trajectory), ``registered.json`` (how each frame got its pose),
``report.json`` + ``summary.txt`` + plots, ``recipe.json`` (for ``orbit release author --recipe``).
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orbit_builder.annotate import crossval, gravity, refusals, report, rig, scale, segments
from orbit_builder.annotate.faces import cut_faces, cut_masks, read_mask
from orbit_builder.annotate.frames import iter_frames, local_video, projection_decision
from orbit_builder.annotate.recipe import write_recipe
from orbit_dataset.errors import InvalidInputError, SfmError
from orbit_dataset.files import atomic_write_text
from orbit_dataset.trajectories.container import Trajectory
from orbit_dataset.trajectories.files import write_tum

#: ``progress(stage, done, total)``; stages (``timings`` adds "fetch" and "source_frames"): "cut faces", "features", "matching", "mapping",
#: "registration", "gravity+scale", "cross-validation", "report".
Progress = Callable[[str, int, "int | None"], None]

_SFM_STAGES = {"extract": "features", "rig": "features", "match": "matching", "map": "mapping", "write": "mapping",
               "register": "registration"}


@dataclass
class AnnotationResult:
    out: Path
    report: dict
    segments: list
    recipe_path: Path


def _check_args(stride, face_size, mapper, scale_factor, camera_height):
    if not isinstance(stride, int) or stride < 1:
        raise InvalidInputError(f"--stride must be a positive integer; got {stride!r}")
    if not isinstance(face_size, int) or face_size < 64:
        raise InvalidInputError(f"--face-size must be an integer >= 64 px; got {face_size!r}")
    if mapper not in ("incremental", "global"):
        raise InvalidInputError(f"--mapper must be incremental or global; got {mapper!r}")
    if scale_factor is not None and camera_height is not None:
        raise InvalidInputError("give --scale or --camera-height, not both")
    if scale_factor is not None and not scale_factor > 0:
        raise InvalidInputError(f"--scale must be > 0; got {scale_factor}")


def annotate(video: str, out, *, start: float = 0.0, end: float | None = None, stride: int = 3,
             face_size: int = 512, mapper: str = "incremental", workers: int = 1, license: str = "unknown",
             attribution: str = "unknown", scale_factor: float | None = None, camera_height: float | None = None,
             depth_fn=None, crop_hfov_deg: float = 90.0, cross_validation: bool = True, flip_face: str | None = None,
             seed: int = 0, name: str | None = None, keep_images: bool = False, upsample: bool | None = None,
             mask=None, projection: str | None = None,
             progress: Progress | None = None) -> AnnotationResult:
    """Annotate a 360° video: rig SfM ground truth, validated, as a recipe.

    Args:
        video: a file path or any URL :func:`orbit_builder.sources.fetch.fetch_source` takes, or
            ``synthetic://...``.
        out: output folder (created; files in it are replaced).
        start, end: source time range (s); stride: SfM keyframe step (frames).
        face_size: cube face side (px); mapper: "incremental" or "global"; workers: threads (-1 = all).
        license, attribution: the source's, for the recipe.
        scale_factor / camera_height / depth_fn: metric scale (:mod:`.scale`); none = SfM scale.
        crop_hfov_deg: HFOV of the cross-validation crops; cross_validation: run it.
        flip_face: declare that face's yaw with the wrong sign (a wrong rig, for checks).
        name: recipe/release name (default from the file name).
        keep_images: keep the cut faces and crops in ``out/work``.
        mask: an equirectangular image, black where no feature may be taken (sky, own vehicle, a
            logo), fixed in the rig (:func:`orbit_builder.annotate.faces.cut_masks`); None: no mask.
        projection: None (the file must be the whole sphere by its metadata or frames:
            :mod:`orbit_builder.annotate.frames`) or ``"equirectangular"`` (declared, not tested).
        upsample: SIFT on 2x-upsampled faces (None: only below
            :data:`orbit_builder.annotate.rig.UPSAMPLE_BELOW_PX`, and again upsampled when the largest
            model holds fewer than :data:`~.rig.AUTO_UPSAMPLE_MIN_COVERAGE` of the keyframes, keeping
            the run that covers more: the report's ``options.arguments.upsample_retry`` says why and
            which; see :func:`~.rig.sfm_options`).
        progress: ``progress(stage, done, total)``.

    Raises:
        AnnotationRefusedError subclasses (static, cut, too short, too dark); SfmError when nothing
        reconstructs.
    """
    _check_args(stride, face_size, mapper, scale_factor, camera_height)
    mask_image = read_mask(mask) if mask is not None else None  # refused before any decoding
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    work = out / "work"
    say = progress or (lambda *a: None)
    timings: dict = {}
    t0 = time.perf_counter()
    path = local_video(video, work / "cache")
    timings["fetch"] = time.perf_counter() - t0  # a URL's download (or the cached file's check)
    t_cut = time.perf_counter()
    shutil.rmtree(work / "images", ignore_errors=True)
    shutil.rmtree(work / "crops", ignore_errors=True)
    shutil.rmtree(work / "masks", ignore_errors=True)
    t = time.perf_counter()
    decision = projection_decision(video, path, start, end, projection)  # refused before any face is cut
    test_s = time.perf_counter() - t  # decoding a few frames: counted with the source's frames
    source = _Timed(iter_frames(video, path, start, end, projection, checked=True))
    cut = cut_faces(source, work / "images", work / "crops", face_size=face_size, crop_hfov_deg=crop_hfov_deg,
                    color=depth_fn is not None, progress=lambda k: say("cut faces", k, None))
    timings["source_frames"] = source.seconds + test_s
    masked = cut_masks(mask_image, work / "masks", cut) if mask is not None else None
    timings["cut_faces"] = time.perf_counter() - t_cut - timings["source_frames"]
    checks = refusals.check_frames(video, cut.times, cut.brightness, cut.thumbs, stride)

    options = rig.sfm_options(mapper=mapper, workers=workers, face_size=face_size, seed=seed, upsample=upsample)
    rig_spec = rig.rig_spec(cut, flip_face)

    def sfm_progress(stage, done, total):
        say(_SFM_STAGES.get(stage, stage), done, total)

    result = rig.run_rig_sfm(cut, out / "sfm", stride=stride, options=options, rig=rig_spec, progress=sfm_progress)
    retry = None
    coverage = rig.keyframe_coverage(cut, stride, result)
    if upsample is None and options.sift_first_octave == 0 and coverage < rig.AUTO_UPSAMPLE_MIN_COVERAGE:
        # the fast path (SIFT at the faces' resolution) left most of the video out: redo it upsampled
        retry = {"reason": f"the largest model held {coverage:.0%} of the keyframes (< "
                           f"{rig.AUTO_UPSAMPLE_MIN_COVERAGE:.0%}) with SIFT at the faces' resolution",
                 "first_try": {"keyframe_coverage": coverage, "models": len(result.models),
                               "seconds": {k: float(v) for k, v in result.timings.items()}}}
        first, first_options = result, options
        up_options = rig.sfm_options(mapper=mapper, workers=workers, face_size=face_size, seed=seed, upsample=True)
        shutil.rmtree(out / "sfm-upsampled", ignore_errors=True)
        second = rig.run_rig_sfm(cut, out / "sfm-upsampled", stride=stride, options=up_options, rig=rig_spec,
                                 progress=sfm_progress)
        retry["keyframe_coverage"] = rig.keyframe_coverage(cut, stride, second)
        retry["kept"] = "upsampled" if retry["keyframe_coverage"] >= coverage else "first try"
        if retry["kept"] == "upsampled":  # the better of the two becomes out/sfm; the other is removed
            shutil.rmtree(out / "sfm")
            (out / "sfm-upsampled").rename(out / "sfm")
            result, options = rig.relocated(second, out / "sfm-upsampled", out / "sfm"), up_options
        else:
            shutil.rmtree(out / "sfm-upsampled")
            result, options = first, first_options
        result.timings = {k: first.timings.get(k, 0.0) + second.timings.get(k, 0.0)
                          for k in set(first.timings) | set(second.timings)}
    timings.update({"features": result.timings.get("extract", 0.0) + result.timings.get("rig", 0.0),
                    "matching": result.timings.get("match", 0.0),
                    "mapping": result.timings.get("map", 0.0) + result.timings.get("write", 0.0)})
    if not result.models:
        raise SfmError(f"{video}: the rig SfM reconstructed nothing from {len(rig.keyframe_names(cut, stride))} "
                       "keyframes (too little texture or overlap?): try a smaller --stride or a larger --face-size")
    t = time.perf_counter()
    segs = segments.build_segments(cut, result, rig_spec, options, stride=stride, progress=sfm_progress)
    timings["registration"] = time.perf_counter() - t
    if not segs:
        raise SfmError(f"{video}: no reconstruction spans {segments.MIN_SEGMENT_FRAMES} frames; try a smaller --stride")

    t = time.perf_counter()
    seg_info = []
    for seg in segs:
        say("gravity+scale", seg.index, len(segs))
        seg_info.append(_align_and_scale(video, cut, seg, scale_factor, camera_height, depth_fn, seed))
    timings["gravity_scale"] = time.perf_counter() - t

    t = time.perf_counter()
    keyframes = set(rig.keyframe_names(cut, stride))
    for seg, info in zip(segs, seg_info):
        info["cross_validation"] = {}
        if cross_validation:
            kf = {cut.names[i]: T for i, T, h in zip(seg.frames, seg.world_from_rig, seg.how)
                  if cut.names[i] in keyframes and h != "interpolated"}
            info["cross_validation"] = crossval.cross_validate_faces(
                cut, sorted(kf), kf, out / "crossval" / f"{seg.index:02d}", options,
                progress=lambda k: say("cross-validation", k, 3))
    timings["cross_validation"] = time.perf_counter() - t

    t = time.perf_counter()
    say("report", 0, 1)
    (out / "segments").mkdir(exist_ok=True)
    for old in (out / "segments").glob("*.tum"):
        old.unlink()
    for seg in segs:
        tmp = out / "segments" / f".{seg.index:02d}.tum.tmp"
        write_tum(tmp, Trajectory(seg.times, seg.world_from_rig, name=f"segment {seg.index}"))
        tmp.replace(out / "segments" / f"{seg.index:02d}.tum")
    shutil.copyfile(out / "segments" / "00.tum", out / ".trajectory.tum.tmp")
    (out / ".trajectory.tum.tmp").replace(out / "trajectory.tum")
    timings["total_before_report"] = time.perf_counter() - t0
    rep = report.build_report(video=video, cut=cut, stride=stride, result=result, segs=segs, seg_info=seg_info,
                              checks=checks, options=options, timings=timings,
                              projection=None if decision is None else decision.to_dict(),
                              args={"start": start, "end": end, "stride": stride, "face_size": face_size,
                                    "mapper": mapper, "workers": workers, "crop_hfov_deg": crop_hfov_deg,
                                    "scale": scale_factor, "camera_height": camera_height,
                                    "depth_hook": depth_fn is not None, "flip_face": flip_face, "seed": seed,
                                    "upsample": upsample, "sift_first_octave": options.sift_first_octave,
                                    "upsample_retry": retry,
                                    "mask": None if mask is None else str(mask), "masked_fraction": masked,
                                    "register_neighbors": segments.REGISTER_NEIGHBORS,
                                    "crossval_feature_fraction": crossval.FEATURE_FRACTION})
    atomic_write_text(out / "registered.json", report.dumps(report.registration_record(cut, segs)))
    report.write_report(out, rep, cut, segs)
    recipe_path = write_recipe(out, rep, video=video, license=license, attribution=attribution, name=name)
    if not keep_images:
        shutil.rmtree(work / "images", ignore_errors=True)
        shutil.rmtree(work / "crops", ignore_errors=True)
    say("report", 1, 1)
    return AnnotationResult(out, rep, segs, recipe_path)


class _Timed:
    """An iterator that counts the seconds spent producing its items (decoding / rendering the source)."""

    def __init__(self, it):
        self.it, self.seconds = iter(it), 0.0

    def __iter__(self):
        return self

    def __next__(self):
        t = time.perf_counter()
        try:
            return next(self.it)
        finally:
            self.seconds += time.perf_counter() - t


def _align_and_scale(video, cut, seg, scale_factor, camera_height, depth_fn, seed) -> dict:
    """Rotate/translate the segment so -y is up, scale it; the segment's poses are replaced."""
    seen, xyz = scale.visibility(seg.model.path)
    points = np.array(list(xyz.values())) if xyz else np.zeros((0, 3))
    est = np.array([h != "interpolated" for h in seg.how])
    plane = gravity.ground_plane(points, seg.world_from_rig[est], seed=seed)
    if seg.index == 0:
        baseline = refusals.check_baseline(video, seg.world_from_rig[est][:, :3, 3], points)
    else:
        baseline = None
    model_from_rig = {n: T for n, T in seg.model.world_from_rig.items()}
    if scale_factor is not None:
        sc = {"method": "factor", "value": float(scale_factor), "accepted": True, "per_frame": {}}
    elif camera_height is not None:
        sc = scale.scale_from_camera_height(camera_height, seg.model.path, model_from_rig, plane["point"], plane["up"])
    elif depth_fn is not None:
        sc = scale.scale_from_depth(depth_fn, seg.model.path, cut.image_dir)
    else:
        sc = {"method": "none", "value": None, "accepted": False, "per_frame": {}}
    factor = sc["value"] if sc.get("accepted") and sc.get("value") else 1.0
    A = gravity.aligned_from_model(plane["up"], seg.world_from_rig[0])
    seg.world_from_rig = scale.apply_scale(A @ seg.world_from_rig, factor)
    return {"gravity": plane, "scale": {**sc, "factor_applied": factor}, "aligned_from_model": A,
            "baseline_ratio": baseline}
