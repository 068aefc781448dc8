"""Render keys: the hash of everything that decides a clip's pixels, and the manifest-entry check.

A clip is complete when the manifest lists it with its current :func:`clip_key` and its
video still has the recorded size and mtime (or SHA-256, after a copy):
:func:`entry_is_complete`; :func:`clip_problems` says why the others are not. :class:`RenderSettings` are part of the key.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orbit_dataset.canonical import canonical_hash
from orbit_dataset.dataset.layout import ClipRecord, ClipState, Manifest
from orbit_dataset.errors import InvalidInputError, NotABuildError

#: Bump when the render of identical metadata changes on purpose (re-renders every clip).
#: 4: dispatch-independent renderer (basic-ops maps, fixed-point remap, integer blend) and
#: pinned x264 threading options.
RENDER_KEY_VERSION = 4

@dataclass(frozen=True)
class RenderSettings:
    """The render and encode settings of a clip, declared once (part of each clip's key:
    changing one re-renders). ``antialias``: the renderer's supersampled path;
    ``crf``/``preset``/``gop``/``x264_params``: libx264's. The default x264 options: CAVLC
    entropy coding, no sub-macroblock partition search and a fixed pattern of 3 B-frames (no
    adaptive B-frame decision, which runs a low-resolution analysis of every frame) cost a
    third less encoder CPU than plain superfast for the same PSNR and about 8 % more bytes
    (benchmarks/render.py, section 5). ``rc-lookahead=0`` states superfast's own value
    explicitly (a lookahead's decisions must not follow a preset that changes between x264
    versions); the threading options are pinned by the writer itself
    (:data:`orbit_dataset.media.video.X264_PINNED`), the thread count by ``ClipJob.encoder_threads``.
    The render pipeline's ``ClipJob`` takes its defaults from here. Validated when built."""

    crf: int = 20
    preset: str = "superfast"
    gop: int = 30
    antialias: bool = True
    x264_params: str = "cabac=0:partitions=none:b-adapt=0:rc-lookahead=0"

    def __post_init__(self):
        for name, kind in (("crf", int), ("gop", int), ("preset", str), ("x264_params", str), ("antialias", bool)):
            value = getattr(self, name)
            if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
                raise InvalidInputError(f"RenderSettings.{name} must be a {kind.__name__}; got {value!r}")
        if not 0 <= self.crf <= 51:
            raise InvalidInputError(f"RenderSettings.crf must be in 0..51 (libx264); got {self.crf}")
        if self.gop < 1:
            raise InvalidInputError(f"RenderSettings.gop must be >= 1 frame; got {self.gop}")

    def effective(self) -> dict:
        """Every setting by name (what the render key hashes)."""
        return dataclasses.asdict(self)


def clip_key(release, clip, settings: RenderSettings) -> str:
    """Hash of everything that decides a clip's pixels: source identity, source times, view
    trajectory, output frame rate, expected fingerprints, render settings."""
    s = release.sources[clip.source_id]
    return canonical_hash({
        "v": RENDER_KEY_VERSION,
        "source": [s.id, s.url, s.sha256, s.width, s.height, s.fps],
        "clip": [clip.id, np.asarray(clip.source_times, dtype=np.float64), clip.rotation, clip.trajectory_hash,
                 float(clip.fps), list(clip.frame_fingerprints)],
        "settings": settings.effective(),
    }, compact=False)


def entry_is_complete(root: Path, record: ClipRecord | None, key: str, want_frames: bool = False) -> bool:
    """Whether a clip record still describes a complete clip on disk: same render key, and a
    video with the recorded size and mtime or (after a copy that changed mtimes) the recorded
    SHA-256; with ``want_frames`` also its image folder. Reads, never writes."""
    if record is None or record.key != key:
        return False
    if record.state(root) not in (ClipState.COMPLETE, ClipState.MOVED):
        return False
    return record.has_frames(root) if want_frames else True


def clip_problems(root, release, clips, format: str = "video",
                  settings: RenderSettings | None = None) -> dict[str, str]:
    """Clip id -> why a build of ``root`` would still have to render it, for ``clips`` (of the
    :class:`~orbit_dataset.release.Release` ``release``) that are not complete: ``"not-built"``,
    ``"stale"`` (built from other metadata or settings), a :class:`ClipState` (``"missing"``:
    its video is gone, ``"damaged"``: it changed since its build) or ``"no-frames"`` (read-only,
    no lock)."""
    settings = settings or RenderSettings()
    root = Path(root)
    try:
        cfg = Manifest.load(root).configs.get(release.name)
    except NotABuildError:
        cfg = None
    if cfg is None:
        return {c.id: "not-built" for c in clips}
    out = {}
    for c in clips:
        rec = cfg.clips.get(c.id)
        if rec is None:
            out[c.id] = "not-built"
        elif rec.key != clip_key(release, c, settings):
            out[c.id] = "stale"
        elif (state := rec.state(root)) not in (ClipState.COMPLETE, ClipState.MOVED):
            out[c.id] = str(state)
        elif format == "frames" and not rec.has_frames(root):
            out[c.id] = "no-frames"
    if not out and cfg.release_fingerprint != release.fingerprint():
        return {c.id: "stale" for c in clips}  # same clips, other metadata: the rows must be rewritten
    return out


def missing_clips(root, release, clips, format: str = "video", settings: RenderSettings | None = None) -> list[str]:
    """Ids of ``clips`` that a build of ``root`` would still have to render (:func:`clip_problems`)."""
    problems = clip_problems(root, release, clips, format, settings)
    return [c.id for c in clips if c.id in problems]
