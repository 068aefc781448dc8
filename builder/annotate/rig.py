"""Stage 3 of :mod:`orbit_builder.annotate`: rig SfM on the keyframes (paper Sec. 3.2).

The four cube faces of a frame are one rigid rig (shared centre, fixed relative rotations from
:func:`orbit_dataset.geometry.camera.cube_faces`), PINHOLE with the known focal, not refined
(``CameraSpec(fixed=True)``), ``ba_refine_sensor_from_rig`` off; SIFT, sequential matching across
time (rig images expanded: every face of a keyframe with every face of the next ones), incremental
(COLMAP, periodic global BA) or global (GLOMAP) mapping, through :func:`orbit_dataset.sfm.reconstruct`.
COLMAP's own initialisation replaces the paper's ORB-SLAM2 bootstrap (docs/annotation.md).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, replace
from pathlib import Path

from orbit_builder.annotate import sfm_settings
from orbit_builder.annotate.config import AnnotateConfig
from orbit_builder.annotate.faces import CutFrames
from orbit_dataset.sfm import CameraSpec, RigSpec, SfmOptions, SfmResult, reconstruct

#: Faces at least this large (px) extract SIFT at their own resolution (``first_octave`` 0) unless
#: told otherwise; smaller ones on the 2x-upsampled image (COLMAP's default), which they need.
UPSAMPLE_BELOW_PX = 384
#: With ``upsample=None`` (auto), a rig SfM whose largest model holds fewer keyframes than this
#: fraction is redone on upsampled faces: hard footage (the real overpass clip at 384 px) needs the
#: finer features, and the fast path costs little when it fails.
AUTO_UPSAMPLE_MIN_COVERAGE = 0.8


def sfm_options(*, mapper: str = "incremental", workers: int = 1, face_size: int = 512, seed: int = 0,
                upsample: bool | None = None) -> SfmOptions:
    """The :class:`SfmOptions` of the rig SfM, every option pinned in :mod:`.sfm_settings` (features
    scale with the face area).

    ``upsample``: SIFT on the 2x-upsampled faces (COLMAP's default ``first_octave`` -1: about 4x the
    extraction cost and 2.5x the features, so more matching and mapping too); None = only for faces
    under :data:`UPSAMPLE_BELOW_PX`. On the 512 px synthetic street, without it: 0.0066° instead of
    0.0043° median relative rotation error at a third of the SfM time (docs/benchmarks.md).
    """
    if upsample is None:
        upsample = face_size < UPSAMPLE_BELOW_PX
    return sfm_settings.rig_options(mapper=mapper, num_threads=workers if workers > 0 else -1, face_size=face_size,
                                    seed=seed, first_octave=-1 if upsample else 0)


def rig_spec(cut: CutFrames, flip_face: str | None = None) -> RigSpec:
    """The :class:`RigSpec` of the cube faces; ``flip_face`` declares that face's yaw with the wrong
    sign (a deliberately wrong rig, for tests and checks)."""
    cams = []
    for f, (name, T) in zip(cut.faces, cut.rig_from_camera()):
        if name == flip_face:
            T = T.copy()
            T[:3, :3] = T[:3, :3].T  # a yaw turn inverted = the yaw's sign flipped
        cams.append((name, T))
    return RigSpec(cams)


def keyframe_names(cut: CutFrames, stride: int) -> list[str]:
    return [cut.names[i] for i in range(0, len(cut.names), stride)]


def relocated(result: SfmResult, old: Path, new: Path) -> SfmResult:
    """``result`` with its database and model paths moved from under ``old`` to under ``new`` (after the
    folder was renamed)."""
    def move(p: Path) -> Path:
        return Path(new) / Path(p).relative_to(old)

    models = [replace(m, path=move(m.path)) for m in result.models]
    return replace(result, models=models, database_path=move(result.database_path))


def keyframe_coverage(cut: CutFrames, stride: int, result: SfmResult) -> float:
    """Fraction of the keyframes in the largest model (0 when nothing reconstructed)."""
    if not result.models:
        return 0.0
    return len(result.models[0].world_from_rig) / max(1, len(keyframe_names(cut, stride)))


def run_rig_sfm(cut: CutFrames, work_dir: Path, *, stride: int, options: SfmOptions, rig: RigSpec,
                progress=None) -> SfmResult:
    """:func:`orbit_dataset.sfm.reconstruct` of the rig over the keyframes (every ``stride``-th frame);
    each face keeps its feature mask (``cut.face_masks``)."""
    cameras = [CameraSpec(cut.face_size, cut.face_size, cut.face_K(), fixed=True, mask=cut.face_masks.get(name))
               for name in rig.names]
    return reconstruct(cut.image_dir, cameras, rig=rig, work_dir=work_dir, options=options,
                       frames=keyframe_names(cut, stride), progress=progress,
                       windows=sfm_settings.RIG_WINDOWS if options.mapper == "incremental" else None)


@dataclass(frozen=True)
class UpsampleRetry:
    """Why and how the rig SfM was redone on 2x-upsampled faces (see :func:`run_rig_sfm_auto`).

    Attributes:
        reason: why (the first try's keyframe coverage against :data:`AUTO_UPSAMPLE_MIN_COVERAGE`).
        first_coverage, first_models, first_seconds: the first try's keyframe coverage, number of
            models and stage seconds.
        coverage: the upsampled run's keyframe coverage.
        kept: ``"upsampled"`` or ``"first try"`` (the run that covers more; ties go to upsampled).
    """

    reason: str
    first_coverage: float
    first_models: int
    first_seconds: dict
    coverage: float
    kept: str

    def to_dict(self) -> dict:
        """The report's ``options.arguments.upsample_retry``."""
        return {"reason": self.reason, "first_try": {"keyframe_coverage": self.first_coverage,
                                                     "models": self.first_models, "seconds": self.first_seconds},
                "keyframe_coverage": self.coverage, "kept": self.kept}


@dataclass(frozen=True)
class RigSfm:
    """The rig SfM of a run: its :class:`SfmResult` (models in the work folder), the
    :class:`SfmOptions` it ran with, and the upsample retry when there was one (the stage
    timings then add up both runs)."""

    result: SfmResult
    options: SfmOptions
    retry: UpsampleRetry | None = None

    @property
    def timings(self) -> dict:
        """Seconds of the annotation's SfM stages ``features``, ``matching``, ``mapping``."""
        t = self.result.timings
        return {"features": t.get("extract", 0.0) + t.get("rig", 0.0), "matching": t.get("match", 0.0),
                "mapping": t.get("map", 0.0) + t.get("write", 0.0)}


def options_for(config: AnnotateConfig, upsample: bool | None) -> SfmOptions:
    """:func:`sfm_options` of ``config`` with ``upsample``."""
    return sfm_options(mapper=config.mapper, workers=config.workers, face_size=config.face_size, seed=config.seed,
                       upsample=upsample)


def run_rig_sfm_auto(cut: CutFrames, work_dir: Path, rig: RigSpec, config: AnnotateConfig,
                     progress=None) -> RigSfm:
    """:func:`run_rig_sfm` with ``config``'s options into ``work_dir``; with ``config.upsample``
    None (auto), a fast first try (SIFT at the faces' resolution) whose largest model holds fewer
    than :data:`AUTO_UPSAMPLE_MIN_COVERAGE` of the keyframes is redone on upsampled faces in the
    sibling folder ``<work_dir>-upsampled``; the run that covers more ends in ``work_dir`` (paths
    relocated) and the other folder is removed."""
    work_dir = Path(work_dir)
    options = options_for(config, config.upsample)
    first = run_rig_sfm(cut, work_dir, stride=config.stride, options=options, rig=rig, progress=progress)
    coverage = keyframe_coverage(cut, config.stride, first)
    if config.upsample is not None or options.sift_first_octave != 0 or coverage >= AUTO_UPSAMPLE_MIN_COVERAGE:
        return RigSfm(first, options)
    # the fast path left most of the video out: redo it upsampled
    up_options = options_for(config, True)
    up_dir = work_dir.with_name(work_dir.name + "-upsampled")
    shutil.rmtree(up_dir, ignore_errors=True)
    second = run_rig_sfm(cut, up_dir, stride=config.stride, options=up_options, rig=rig, progress=progress)
    up_coverage = keyframe_coverage(cut, config.stride, second)
    retry = UpsampleRetry(reason=f"the largest model held {coverage:.0%} of the keyframes (< "
                                 f"{AUTO_UPSAMPLE_MIN_COVERAGE:.0%}) with SIFT at the faces' resolution",
                          first_coverage=coverage, first_models=len(first.models),
                          first_seconds={k: float(v) for k, v in first.timings.items()},
                          coverage=up_coverage, kept="upsampled" if up_coverage >= coverage else "first try")
    if retry.kept == "upsampled":  # the better of the two becomes work_dir; the other is removed
        shutil.rmtree(work_dir)
        up_dir.rename(work_dir)
        kept, kept_options = relocated(second, up_dir, work_dir), up_options
    else:
        shutil.rmtree(up_dir)
        kept, kept_options = first, options
    timings = {k: first.timings.get(k, 0.0) + second.timings.get(k, 0.0) for k in set(first.timings) | set(second.timings)}
    return RigSfm(replace(kept, timings=timings), kept_options, retry)
