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
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from orbit_builder.annotate import crossval, gravity, refusals, report, rig, scale, segments
from orbit_builder.annotate.config import AnnotateConfig
from orbit_builder.annotate.faces import cut_faces, cut_masks, read_mask
from orbit_builder.annotate.frames import iter_frames, local_video, projection_decision
from orbit_builder.annotate.recipe import write_recipe
from orbit_builder.annotate.results import AnnotationRun, CrossValidationResult, SegmentResult, StageClock
from orbit_dataset.errors import SfmError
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
    """What :func:`annotate` made: the output folder, ``report.json``'s content, the segments
    (final poses), the recipe's path and every stage's typed result (``run``)."""

    out: Path
    report: dict
    segments: list
    recipe_path: Path
    run: AnnotationRun


def annotate(video: str, out, config: AnnotateConfig | None = None, *, progress: Progress | None = None,
             depth_fn=None, cache_dir=None, **options) -> AnnotationResult:
    """Annotate a 360° video: rig SfM ground truth, validated, as a recipe.

    Args:
        video: a file path or any URL :func:`orbit_builder.sources.fetch.fetch_source` takes, or
            ``synthetic://...``.
        out: output folder (created; files in it are replaced).
        config: the :class:`~orbit_builder.annotate.config.AnnotateConfig` (default: its
            defaults); ``options``: its fields by name instead (or on top of it), e.g.
            ``annotate(url, out, stride=2, face_size=192)``; a name that is no field is refused.
        progress: ``progress(stage, done, total)``.
        depth_fn: a metric-depth hook for the scale (:func:`.scale.scale_from_depth`; used when
            the config gives neither ``scale_factor`` nor ``camera_height``).
        cache_dir: where a URL's download is kept (default ``out/work/cache``): a cache shared by
            several annotations of one video (``orbit annotate --catalog --cache-dir``) fetches it once.

    Raises:
        InvalidInputError: a bad option (before anything is decoded); AnnotationRefusedError
        subclasses (static, cut, too short, too dark); SfmError when nothing reconstructs.
    """
    cfg = AnnotateConfig.from_options(config, options)
    mask_image = read_mask(cfg.mask) if cfg.mask is not None else None  # refused before any decoding
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    work = out / "work"
    say = progress or (lambda *a: None)
    clock = StageClock()
    with clock.timed("total_before_report"):
        run = _run_stages(video, out, cfg, _Hooks(say, depth_fn, mask_image, cache_dir), clock)
        say("report", 0, 1)
        _write_trajectories(out, run.segments)
    run = replace(run, timings=dict(clock.seconds))
    rep = report.build_report(run)
    atomic_write_text(out / "registered.json", report.dumps(report.registration_record(run.cut, _segments(run))))
    report.write_report(out, rep, run.cut, _segments(run))
    recipe_path = write_recipe(out, run)
    if not cfg.keep_images:
        shutil.rmtree(work / "images", ignore_errors=True)
        shutil.rmtree(work / "crops", ignore_errors=True)
    say("report", 1, 1)
    return AnnotationResult(out, rep, _segments(run), recipe_path, run)


@dataclass(frozen=True)
class _Hooks:
    """What a caller plugs into a run: progress, the depth hook, the read feature mask, the source cache."""

    say: Callable
    depth_fn: Callable | None
    mask_image: np.ndarray | None
    cache_dir: Path | None = None


def _segments(run: AnnotationRun) -> list:
    return [r.segment for r in run.segments]


def _run_stages(video: str, out: Path, cfg: AnnotateConfig, hooks: _Hooks, clock: StageClock) -> AnnotationRun:
    """Every stage up to the cross-validation (the timings go to ``clock``)."""
    work, say = out / "work", hooks.say
    with clock.timed("fetch"):  # a URL's download (or the cached file's check)
        path = local_video(video, Path(hooks.cache_dir) if hooks.cache_dir else work / "cache")
    with clock.timed("source_frames"):  # decoding a few frames: counted with the source's frames
        decision = projection_decision(video, path, cfg.start, cfg.end, cfg.projection)  # refused before any cut
    with clock.timed("cut_faces"):
        for folder in ("images", "crops", "masks"):
            shutil.rmtree(work / folder, ignore_errors=True)
        source = _Timed(iter_frames(video, path, cfg.start, cfg.end, cfg.projection, checked=True))
        cut = cut_faces(source, work / "images", work / "crops", face_size=cfg.face_size,
                        crop_hfov_deg=cfg.crop_hfov_deg, color=hooks.depth_fn is not None,
                        progress=lambda k: say("cut faces", k, None))
        masked = cut_masks(hooks.mask_image, work / "masks", cut) if hooks.mask_image is not None else None
    clock.add("source_frames", source.seconds)  # decoding / rendering the source, apart from the cutting
    clock.add("cut_faces", -source.seconds)
    checks = refusals.check_frames(video, cut.times, cut.brightness, cut.thumbs, cfg.stride)

    def sfm_progress(stage, done, total):
        say(_SFM_STAGES.get(stage, stage), done, total)

    rig_spec = rig.rig_spec(cut, cfg.flip_face)
    sfm = rig.run_rig_sfm_auto(cut, out / "sfm", rig_spec, cfg, progress=sfm_progress)
    for stage, seconds in sfm.timings.items():
        clock.add(stage, seconds)
    if not sfm.result.models:
        raise SfmError(f"{video}: the rig SfM reconstructed nothing from {len(rig.keyframe_names(cut, cfg.stride))} "
                       "keyframes (too little texture or overlap?): try a smaller --stride or a larger --face-size")
    with clock.timed("registration"):
        segs = segments.build_segments(cut, sfm.result, rig_spec, sfm.options, stride=cfg.stride,
                                       progress=sfm_progress)
    if not segs:
        raise SfmError(f"{video}: no reconstruction spans {segments.MIN_SEGMENT_FRAMES} frames; try a smaller --stride")
    with clock.timed("gravity_scale"):
        aligned = []
        for seg in segs:
            say("gravity+scale", seg.index, len(segs))
            aligned.append(_align_and_scale(video, cut, seg, cfg, hooks.depth_fn))
        segs = [replace(seg, world_from_rig=info.pop("world_from_rig")) for seg, info in zip(segs, aligned)]
    with clock.timed("cross_validation"):
        keyframes = set(rig.keyframe_names(cut, cfg.stride))
        results = []
        for seg, info in zip(segs, aligned):
            cv = CrossValidationResult()
            if cfg.cross_validation:
                kf = {cut.names[i]: T for i, T, h in zip(seg.frames, seg.world_from_rig, seg.how)
                      if cut.names[i] in keyframes and h != "interpolated"}
                cv = CrossValidationResult(crossval.cross_validate_faces(
                    cut, sorted(kf), kf, out / "crossval" / f"{seg.index:02d}", sfm.options,
                    progress=lambda k: say("cross-validation", k, 3)), ran=True)
            results.append(SegmentResult(seg, **info, cross_validation=cv))
    return AnnotationRun(video=video, config=cfg, depth_hook=hooks.depth_fn is not None, cut=cut,
                         refusal_checks=checks, sfm=sfm, segments=tuple(results), masked_fraction=masked,
                         timings=dict(clock.seconds), projection=None if decision is None else decision.to_dict())


def _write_trajectories(out: Path, results) -> None:
    """``segments/NN.tum`` of every segment and ``trajectory.tum`` (the largest's), each atomically."""
    (out / "segments").mkdir(exist_ok=True)
    for old in (out / "segments").glob("*.tum"):
        old.unlink()
    for r in results:
        seg = r.segment
        tmp = out / "segments" / f".{seg.index:02d}.tum.tmp"
        write_tum(tmp, Trajectory(seg.times, seg.world_from_rig, name=f"segment {seg.index}"))
        tmp.replace(out / r.tum)
    shutil.copyfile(out / "segments" / "00.tum", out / ".trajectory.tum.tmp")
    (out / ".trajectory.tum.tmp").replace(out / "trajectory.tum")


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


def _align_and_scale(video, cut, seg, cfg: AnnotateConfig, depth_fn) -> dict:
    """The segment rotated/translated so -y is up and scaled: :class:`SegmentResult`'s gravity, scale,
    aligned_from_model and baseline_ratio, and the final ``world_from_rig`` (N, 4, 4) (the segment is
    left as it is)."""
    seen, xyz = scale.visibility(seg.model.path)
    points = np.array(list(xyz.values())) if xyz else np.zeros((0, 3))
    est = np.array([h != "interpolated" for h in seg.how])
    plane = gravity.ground_plane(points, seg.world_from_rig[est], seed=cfg.seed)
    if seg.index == 0:
        baseline = refusals.check_baseline(video, seg.world_from_rig[est][:, :3, 3], points)
    else:
        baseline = None
    model_from_rig = {n: T for n, T in seg.model.world_from_rig.items()}
    if cfg.scale_factor is not None:
        sc = {"method": "factor", "value": float(cfg.scale_factor), "accepted": True, "per_frame": {}}
    elif cfg.camera_height is not None:
        sc = scale.scale_from_camera_height(cfg.camera_height, seg.model.path, model_from_rig, plane["point"],
                                            plane["up"])
    elif depth_fn is not None:
        sc = scale.scale_from_depth(depth_fn, seg.model.path, cut.image_dir)
    else:
        sc = {"method": "none", "value": None, "accepted": False, "per_frame": {}}
    factor = sc["value"] if sc.get("accepted") and sc.get("value") else 1.0
    A = gravity.aligned_from_model(plane["up"], seg.world_from_rig[0])
    return {"gravity": plane, "scale": {**sc, "factor_applied": factor}, "aligned_from_model": A,
            "baseline_ratio": baseline, "world_from_rig": scale.apply_scale(A @ seg.world_from_rig, factor)}
