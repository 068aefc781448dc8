"""Tiny releases for the build/load tests: synthetic sources, short clips, real fingerprints.

Uses the release dataclasses of ``orbit_dataset.release`` (docs/release-contract.md). Frame
fingerprints are computed the way a release author does: render the clips once with the
pipeline, decode them, fingerprint every frame.
"""

from __future__ import annotations

import atexit
import dataclasses
import functools
import shutil
import tempfile
from pathlib import Path

import numpy as np

from orbit_dataset.media.fingerprint import frame_fingerprint, reference_fingerprint
from orbit_dataset.media.video import VideoReader
from orbit_dataset.release.model import Clip, Release, Source
from orbit_dataset.synthetic import trajectory
from orbit_dataset.synthetic.spec import parse_synthetic_url
from orbit_dataset.synthetic.world import render_frame
from orbit_dataset.views.sampler import sample_clip_spec, synthesize

CITATION = "@article{orbit, title={ORBIT++: Benchmarking SfM in the Wild with 360° Video}, year={2026}}"


def synthetic_source(sid: str, url: str, n_prints: int = 3) -> Source:
    spec = parse_synthetic_url(url)
    idx = np.linspace(0, spec.n_frames - 1, n_prints).round().astype(int)
    return Source(id=sid, url=url, license="CC-BY-4.0", attribution=f"orbit-dataset synthetic world {sid}",
                  projection="equirectangular", width=spec.width, height=spec.height, fps=spec.fps,
                  duration_s=spec.n_frames / spec.fps, fingerprint_times=tuple(float(i / spec.fps) for i in idx),
                  fingerprints=tuple(frame_fingerprint(render_frame(spec, int(i))) for i in idx))


def synthetic_clip(cid: str, source: Source, frames, seed: int, *, tags=(), split="test", **spec_kw) -> Clip:
    """A clip of ``source`` (synthetic) using source frame indices ``frames``; ``spec_kw`` forces
    ClipSpec components (mode, noise, frame_format, hfov_deg)."""
    frames = np.asarray(frames)
    world = parse_synthetic_url(source.url)
    t_all, world_from_rig = trajectory(world)
    spec = sample_clip_spec(seed, len(frames), world.fps, **spec_kw)
    return Clip(id=cid, source_id=source.id, split=split, source_times=t_all[frames],
                world_from_rig=world_from_rig[frames], scale_factor=1.0, rotation=spec.to_dict(),
                trajectory_hash=synthesize(spec).hash, tags=tuple(tags),
                frame_fingerprints=("0" * 16,) * len(frames), fps=world.fps)


def make_release(name: str, sources, clips, version: str = "0.0.1") -> Release:
    from orbit_dataset.release.schema import SCHEMA_VERSION

    return Release(name=name, version=version, schema_version=SCHEMA_VERSION, description=f"test release {name}",
                   citation=CITATION, tag_vocabulary=("speed", "crowd", "ego", "fluid", "light", "texture"),
                   sources={s.id: s for s in sources}, clips=tuple(clips))


def with_fingerprints(release: Release, workdir: Path, cache_dir: Path | None = None) -> Release:
    """``release`` with every clip's ``frame_fingerprints`` measured on a render of it (sources
    fetched into ``cache_dir``, default ``workdir / "cache"``)."""
    from orbit_builder.render.pipeline import ClipJob, render_source
    from orbit_builder.sources.fetch import fetch_source

    workdir = Path(workdir)
    cache_dir = Path(cache_dir) if cache_dir is not None else workdir / "cache"
    clips = []
    for clip in release.clips:
        src = fetch_source(release.sources[clip.source_id], cache_dir, verify=False)
        out = workdir / f"{clip.id}.mp4"
        render_source(src, [ClipJob(out, clip.K, clip.width, clip.height, clip.source_times, clip.rig_from_view(),
                                    fps=clip.fps)])
        with VideoReader(out) as r:
            prints = tuple(reference_fingerprint(f.data) for f in r.frames())
        clips.append(dataclasses.replace(clip, frame_fingerprints=prints))
    return dataclasses.replace(release, clips=tuple(clips))


# --------------------------------------------------------------------------- the shared tiny release

#: Two 256x128 synthetic sources of 30 frames; four clips of 12 frames (one source gives three).
SRC_A = "synthetic://street?seed=3&w=256&h=128&fps=30&frames=30&tags=none"
SRC_B = "synthetic://canal?seed=5&w=256&h=128&fps=30&frames=30&tags=crowd,fluid"


@functools.lru_cache(maxsize=None)
def tiny() -> tuple[Release, Path]:
    """(release "tiny" with measured fingerprints, a work folder whose ``cache`` holds its sources).

    Built once per test process; pass ``cache_dir=work / "cache"`` to builds so that sources
    are not rendered again.
    """
    work = Path(tempfile.mkdtemp(prefix="orbit-tiny-"))
    atexit.register(shutil.rmtree, work, ignore_errors=True)
    a, b = synthetic_source("street-a", SRC_A), synthetic_source("canal-b", SRC_B)
    clips = [
        synthetic_clip("a-crowd", a, range(0, 12), 11, tags=("crowd",), frame_format="16:9-landscape"),
        synthetic_clip("a-light", a, range(10, 22), 12, tags=("light", "texture"), frame_format="4:3-portrait"),
        synthetic_clip("a-plain", a, range(18, 30), 13, tags=(), frame_format="16:9-portrait"),
        synthetic_clip("b-fluid", b, range(5, 17), 14, tags=("crowd", "fluid"), frame_format="4:3-landscape"),
    ]
    rel = with_fingerprints(make_release("tiny", [a, b], clips), work / "authoring", work / "cache")
    return rel, work
