"""Release authoring: from sources, ground truth and challenge labels to a validated release.

This is how the benchmark maintainers produce an ORBIT release, and how users
derive variants of one (new rotation seeds, other field-of-view ranges):

1. every clip gets a rotation seed drawn from a *master seed*
   (:func:`draw_seed`: stream ``author/clip-seed/<clip id>`` of
   :mod:`orbit_dataset.rng`, so adding or removing a clip never changes
   another clip's seed), unless the request fixes one;
2. its base cube face follows the paper (Sec. 3.3): the face where the GT
   cross-validation of SLAM failed (``ClipRequest.failed_faces``; one drawn by
   :func:`choose_base_face` if several failed), else the front;
3. :func:`orbit_dataset.views.sampler.sample_clip_spec` resolves its mode, noise,
   frame format and HFOV (each forced where the request says so);
4. the clip's frames are GT frames of its source, matched by *timestamp*;
5. every clip is rendered ONCE with :func:`orbit_builder.render.pipeline.render_source`
   (one decode pass per source, H.264 at the builder's default settings,
   :func:`render_settings`) into a
   temporary folder, decoded, and every RGB frame fingerprinted
   (:func:`orbit_dataset.media.fingerprint.reference_fingerprint`: frames too flat to
   verify are stored as ``FLAT_FINGERPRINT``); a few source frames are
   fingerprinted too (:func:`~orbit_dataset.media.fingerprint.frame_fingerprint`), to
   verify downloads;
6. the :class:`~orbit_dataset.release.Release` is built (which validates it)
   and, if asked, written.

Inputs: :class:`SourceInput` (URL, licence, GT ``world_from_rig`` in metres at
source timestamps, challenge tags, a local copy of the video or a URL the
builder can fetch) and :class:`ClipRequest` (id, source, first GT time and frame
count or explicit times, failed cube faces, forced components). A JSON recipe
(:func:`load_recipe`) spells the same out for the command line.

Conventions: :mod:`orbit_dataset.conventions`: poses ``world_from_rig`` 4x4 in
metres, times in seconds on the source timeline, angles in degrees.

Where the parts live (all importable from here): the inputs and the per-clip
plan (steps 1-4) in :mod:`orbit_builder.authoring.plan`, the fingerprinting renders
and source measurements (step 5) in :mod:`orbit_builder.authoring.fingerprints`,
the JSON recipe in :mod:`orbit_builder.authoring.recipe`; this module assembles the
release (step 6) and derives variants of one.
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from orbit_builder.authoring.fingerprints import (
    ProgressFactory,
    fingerprint_clips,
    fingerprint_source,
    full_sphere_decision,
    render_settings,
    source_format,
    source_video,
)
from orbit_builder.authoring.plan import (
    ClipRequest,
    SourceInput,
    plan_clip,
)
from orbit_dataset.conventions import EQUIRECTANGULAR
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.media.video import encoder_versions
from orbit_dataset.release.expected import expected_bytes_record
from orbit_dataset.release.io import write_release
from orbit_dataset.release.model import Clip, Release, Source
from orbit_dataset.release.schema import CHALLENGE_TAGS, SCHEMA_VERSION
from orbit_dataset.synthetic.spec import is_synthetic_url


def source_size(src: SourceInput, video: Path) -> int | None:
    """The byte size the release records for a source (``Source.size_bytes``): that of the file
    authored from; None for a ``synthetic://`` source (rendered locally, never downloaded)."""
    return None if is_synthetic_url(src.url) else int(Path(video).stat().st_size)


def author_release(name: str, sources: Sequence[SourceInput], clips: Sequence[ClipRequest], *, master_seed: int,
                   version: str = "1.0.0", description: str = "", citation: str = "",
                   tag_vocabulary: Sequence[str] = CHALLENGE_TAGS, hfov_range: tuple[float, float] | None = None,
                   cache_dir=None, local_dir=None, workdir=None, out=None, overwrite: bool = False,
                   provenance: dict | None = None, progress: ProgressFactory | None = None) -> Release:
    """Author a release: seeds and specs per clip, fingerprints by rendering, validation, and (if ``out``) writing.

    Args:
        name, version, description, citation, tag_vocabulary: the release's metadata.
        sources: the :class:`SourceInput` s (GT, tags, URL).
        clips: the :class:`ClipRequest` s, in release order.
        master_seed: integer in [0, 2**64); fixes every clip's rotation seed (and base face choice).
        hfov_range: draw HFOVs from U(low, high) degrees instead of the sampler's U(30, 120).
        cache_dir: where sources are fetched / rendered (default: a folder in ``workdir``).
        local_dir: folder of hand-downloaded sources (``<source id>.mp4``), for non-synthetic URLs.
        workdir: scratch folder for the fingerprinting renders (default: a temporary folder).
        out: write the release there (atomically; ``overwrite`` replaces an existing release).
        provenance: extra entries for release.json's ``provenance`` (the tool, master seed,
            HFOV range and render settings are recorded anyway).
        progress: progress-bar factory (e.g. ``tqdm.tqdm``), called once per source.

    Returns:
        The validated :class:`~orbit_dataset.release.Release`.

    Raises:
        InvalidInputError: a request names an unknown source, asks for frames the GT
            does not have, or duplicates an id.
        ReleaseError: the assembled release breaks a rule (e.g. a tag not in the vocabulary).
    """
    by_id = {}
    for s in sources:
        if s.id in by_id:
            raise InvalidInputError(f"two sources have id {s.id!r}; give each its own id")
        by_id[s.id] = s
    seen: set[str] = set()
    for c in clips:
        if c.id in seen:
            raise InvalidInputError(f"two clip requests have id {c.id!r}; give each its own id")
        seen.add(c.id)
        if c.source_id not in by_id:
            raise InvalidInputError(f"clip {c.id!r} names source {c.source_id!r}, which is not among the sources "
                                    f"{sorted(by_id)}")
    plans = [plan_clip(c, by_id[c.source_id], master_seed, hfov_range) for c in clips]

    with tempfile.TemporaryDirectory(prefix="orbit-author-") as tmp:
        scratch = Path(workdir) if workdir is not None else Path(tmp)
        scratch.mkdir(parents=True, exist_ok=True)
        cache = Path(cache_dir) if cache_dir is not None else scratch / "cache"
        release_sources, prints_of, expected_of = [], {}, {}
        # every source is fetched and must be the whole sphere before anything is rendered
        videos = {src.id: source_video(src, cache, local_dir) for src in sources}
        decisions = {src.id: full_sphere_decision(src, videos[src.id]) for src in sources}
        stage = progress(total=len(sources), desc="sources", unit="source") if progress else None
        for src in sources:
            mine = [p for p in plans if p.request.source_id == src.id]
            if hasattr(stage, "set_description"):
                stage.set_description(f"source {src.id}")
            video = videos[src.id]
            width, height, fps, duration = source_format(src, video)
            times, prints = fingerprint_source(src, video, fps)
            release_sources.append(Source(id=src.id, url=src.url, license=src.license, attribution=src.attribution,
                                          projection=EQUIRECTANGULAR, width=width, height=height, fps=fps,
                                          duration_s=duration, fingerprint_times=times, fingerprints=prints,
                                          sha256=src.sha256, size_bytes=source_size(src, video)))
            if mine:
                render_dir = scratch / "renders" / src.id
                render_dir.mkdir(parents=True, exist_ok=True)
                for plan, (fp, exp) in zip(mine, fingerprint_clips(video, mine, render_dir, progress,
                                                                   f"render {src.id}")):
                    prints_of[plan.request.id], expected_of[plan.request.id] = fp, exp
            if stage is not None:
                stage.update(1)
        if stage is not None:
            stage.close()

    release_clips = [
        Clip(id=p.request.id, source_id=p.request.source_id, split=p.request.split, source_times=p.source_times,
             world_from_rig=p.world_from_rig, scale_factor=by_id[p.request.source_id].scale_factor,
             rotation=p.spec.to_dict(), trajectory_hash=p.trajectory.hash, tags=p.tags,
             frame_fingerprints=prints_of[p.request.id], fps=p.fps)
        for p in plans]
    record = {"tool": "orbit_builder.authoring.author", "master_seed": int(master_seed),
              "hfov_range_deg": list(hfov_range) if hfov_range else None,
              "fingerprint_render": render_settings(), **(provenance or {}),
              **({"full_sphere": {k: d.to_dict() for k, d in decisions.items() if d is not None}}
                 if any(d is not None for d in decisions.values()) else {}),
              "expected_bytes": expected_bytes_record(encoder_versions(), expected_of)}
    release = Release(name=name, version=version, schema_version=SCHEMA_VERSION, description=description,
                      citation=citation, tag_vocabulary=tuple(tag_vocabulary), sources=release_sources,
                      clips=tuple(release_clips), provenance=record)
    if out is not None:
        write_release(release, out, overwrite=overwrite)
    return release


# ----------------------------------------------------------------------------- variants


def inputs_from_release(release: Release, *, videos: dict[str, Path] | None = None,
                        keep_seeds: bool = False) -> tuple[list[SourceInput], list[ClipRequest]]:
    """Turn a release back into authoring inputs (to derive a variant of it).

    Each source's GT is the union of its clips' frames (times and poses); each clip
    request keeps the clip's id, frame times, fps, split, tags and base face, and
    (unless ``keep_seeds``) leaves the seed, mode, noise, format and HFOV to be drawn again.

    Args:
        videos: source id -> local video (default: fetched from the URL).
        keep_seeds: keep every clip's seed (then a variant changes only what you force).
    """
    videos = videos or {}
    sources = []
    for src in release.sources.values():
        mine = [c for c in release.clips if c.source_id == src.id]
        if not mine:
            continue
        times = np.concatenate([c.source_times for c in mine])
        poses = np.concatenate([c.world_from_rig for c in mine])
        times, first = np.unique(times, return_index=True)
        sources.append(SourceInput(id=src.id, url=src.url, license=src.license, attribution=src.attribution,
                                   timestamps=times, world_from_rig=poses[first],
                                   scale_factor=mine[0].scale_factor, tags=(), projection=src.projection,
                                   video=videos.get(src.id), sha256=src.sha256,
                                   n_fingerprints=len(src.fingerprint_times)))
    clips = [ClipRequest(id=c.id, source_id=c.source_id, frame_times=tuple(c.source_times.tolist()), fps=c.fps,
                         split=c.split, tags=c.tags, base_face=c.base_face, seed=c.seed if keep_seeds else None)
             for c in release.clips]
    return sources, clips


def derive_release(release: Release, *, master_seed: int, name: str | None = None, version: str | None = None,
                   hfov_range: tuple[float, float] | None = None, force: dict | None = None,
                   videos: dict[str, Path] | None = None, **kwargs) -> Release:
    """A variant of ``release``: same sources, GT, clips and tags; new seeds from ``master_seed``.

    Args:
        master_seed: the variant's master seed.
        name, version: of the variant (default ``<name>-seed<master_seed>`` and the same version).
        hfov_range: draw HFOVs from this range (degrees).
        force: components to force on every clip (``{"mode": "orbit"}``, ``{"noise": "none"}``, ...).
        videos: source id -> local video file.
        kwargs: passed to :func:`author_release` (``out``, ``cache_dir``, ``local_dir``, ``progress``, ...).
    """
    sources, clips = inputs_from_release(release, videos=videos)
    if force:
        allowed = {"mode", "noise", "frame_format", "hfov_deg"}
        if set(force) - allowed:
            raise InvalidInputError(f"force may set {sorted(allowed)}; got {sorted(force)}")
        clips = [replace(c, **force) for c in clips]
    derived = name or f"{release.name}-seed{int(master_seed)}"
    provenance = {"derived_from": {"name": release.name, "version": release.version,
                                   "content_fingerprint": release.fingerprint()}, "force": force or {}}
    provenance.update(kwargs.pop("provenance", {}) or {})
    return author_release(derived, sources, clips, master_seed=master_seed, version=version or release.version,
                          description=release.description, citation=release.citation,
                          tag_vocabulary=release.tag_vocabulary, hfov_range=hfov_range, provenance=provenance,
                          **kwargs)
