"""The recipe of ``mini``, the release embedded in the package.

Four ``synthetic://`` sources (1024 x 512, 30 fps, 300 frames = 10 s each) whose
tags cover all six challenges, and ten clips of 150-300 frames that cover every
rotation mode, all three noise levels and all four frame formats (table in
docs/release-format.md). Sources are regenerated locally by the builder from
their URLs (exact ground truth, cached), so ``mini`` builds through the same
path as a release of real videos, offline.

Regenerate the shipped copy with::
    orbit release author --recipe mini --out orbit_dataset/releases/mini --overwrite

``mini_recipe(source_frames=24, height=128)`` is the same recipe shrunk in time
and size (clip starts and lengths scaled), for fast determinism tests.

Conventions: :mod:`orbit_dataset.conventions`; frame ``i`` of a source is at
``i / 30`` seconds.
"""

from __future__ import annotations

from pathlib import Path

from orbit_builder.authoring.plan import ClipRequest, SourceInput
from orbit_builder.authoring.recipe import Recipe
from orbit_dataset.release.io import EMBEDDED_RELEASES_DIR
from orbit_dataset.synthetic.spec import SyntheticWorldSpec

NAME = "mini"
VERSION = "1.0.2"  # 1.0.2: re-authored with the CPU-independent renderer (expected bytes recorded)
#: Master seed of every clip's rotation seed (orbit_builder.authoring.author.draw_seed).
MASTER_SEED = 20260401
FPS = 30
SOURCE_FRAMES = 300
HEIGHT = 512

DESCRIPTION = (
    "ORBIT mini: a small release over four synthetic 360° street scenes generated locally with exact "
    "ground truth (orbit_dataset.synthetic), so that the whole benchmark (build, load, evaluate) runs "
    "offline on a fresh machine. Ten clips of 150-300 frames cover every challenge tag, every rotation "
    "mode, all three noise levels and all four frame formats. Its numbers are not comparable to ORBIT's."
)
CITATION = (
    "@article{sabour2026orbit,\n"
    "  title  = {ORBIT++: Benchmarking SfM in the Wild with 360° Video},\n"
    "  author = {Sabour, Sara and Jin, Linyi and Tucker, Richard and Hertz, Amir and Brubaker, Marcus and\n"
    "            Saxena, Saurabh and Hur, Junhwa and Tagliasacchi, Andrea and Sun, Deqing and\n"
    "            Fleet, David J. and Szeliski, Richard and Snavely, Noah},\n"
    "  year   = {2026}\n"
    "}"
)
LICENSE = "CC0-1.0"
ATTRIBUTION = "orbit-dataset synthetic 360° world (procedural; no third-party content)"

#: (source id, world seed, challenge tags).
SOURCES = (
    ("night-crowd", 401, ("crowd", "light")),
    ("drive", 402, ("ego", "speed")),
    ("canal", 403, ("fluid",)),
    ("snowfield", 404, ("texture",)),
)

#: (clip id, source id, first source frame, frames, mode, noise, frame format, failed cube faces).
#: Failed faces are declared (the synthetic world has no SLAM cross-validation): the empty
#: water / snow side (left), a crowd blocking the view back, the car's flank (right); two for
#: drive-cinematic so that the seeded choice between them is exercised. Every cube face is
#: some clip's base face.
CLIPS = (
    ("night-crowd-original", "night-crowd", 0, 300, "original", "none", "16:9-landscape", ()),
    ("night-crowd-waypoints", "night-crowd", 40, 240, "waypoints", "large", "4:3-portrait", ("back",)),
    ("night-crowd-roll", "night-crowd", 100, 180, "roll", "medium", "16:9-portrait", ()),
    ("drive-orbit", "drive", 0, 270, "orbit", "medium", "16:9-landscape", ("right",)),
    ("drive-cinematic", "drive", 120, 180, "cinematic", "none", "4:3-landscape", ("right", "back")),
    ("canal-scan", "canal", 0, 300, "scan", "large", "4:3-landscape", ("left",)),
    ("canal-waypoints", "canal", 90, 210, "waypoints", "medium", "16:9-portrait", ()),
    ("snowfield-cinematic", "snowfield", 0, 240, "cinematic", "large", "4:3-portrait", ("left",)),
    ("snowfield-orbit", "snowfield", 60, 240, "orbit", "none", "16:9-landscape", ()),
    ("snowfield-scan", "snowfield", 150, 150, "scan", "medium", "4:3-landscape", ()),
)


def source_url(source_id: str, seed: int, tags, frames: int = SOURCE_FRAMES, height: int = HEIGHT) -> str:
    """The canonical ``synthetic://`` URL of a mini source."""

    return SyntheticWorldSpec(name=source_id, seed=seed, width=2 * height, height=height, fps=FPS,
                              n_frames=frames, tags=tuple(tags)).to_url()


def mini_recipe(source_frames: int = SOURCE_FRAMES, height: int = HEIGHT) -> Recipe:
    """The ``mini`` recipe; smaller ``source_frames`` / ``height`` shrink it (clips scaled alike).

    Args:
        source_frames: frames per source (300 for the shipped release); clip starts and
            lengths scale by ``source_frames / 300`` (at least 2 frames each).
        height: equirectangular height of the sources (512 for the shipped release).
    """
    scale = source_frames / SOURCE_FRAMES
    sources = [SourceInput.synthetic(sid, source_url(sid, seed, tags, source_frames, height), license=LICENSE,
                                     attribution=ATTRIBUTION)
               for sid, seed, tags in SOURCES]
    clips = []
    for cid, sid, first, n, mode, noise, fmt, failed in CLIPS:
        start = int(round(first * scale))
        count = max(2, min(int(round(n * scale)), source_frames - start))
        clips.append(ClipRequest(id=cid, source_id=sid, start_s=start / FPS, n_frames=count, failed_faces=failed,
                                 mode=mode, noise=noise, frame_format=fmt))
    full = (source_frames, height) == (SOURCE_FRAMES, HEIGHT)
    return Recipe(name=NAME if full else f"{NAME}-s{source_frames}-h{height}", master_seed=MASTER_SEED,
                  sources=sources, clips=clips, version=VERSION, description=DESCRIPTION, citation=CITATION,
                  provenance={"recipe": "orbit_builder.authoring.mini" + ("" if full else
                                                                f"(source_frames={source_frames}, height={height})")})


#: Where the shipped copy lives (inside the installed orbit_dataset package).
SHIPPED: Path = EMBEDDED_RELEASES_DIR / NAME
