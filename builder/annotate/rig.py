"""Stage 3 of :mod:`orbit_builder.annotate`: rig SfM on the keyframes (paper Sec. 3.2).

The four cube faces of a frame are one rigid rig (shared centre, fixed relative rotations from
:func:`orbit_dataset.geometry.camera.cube_faces`), PINHOLE with the known focal, not refined
(``CameraSpec(fixed=True)``), ``ba_refine_sensor_from_rig`` off; SIFT, sequential matching across
time (rig images expanded: every face of a keyframe with every face of the next ones), incremental
(COLMAP, periodic global BA) or global (GLOMAP) mapping, through :func:`orbit_dataset.sfm.reconstruct`.
COLMAP's own initialisation replaces the paper's ORB-SLAM2 bootstrap (docs/annotation.md).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from orbit_builder.annotate import sfm_settings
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
