"""The recipe of ``controls``, a second embedded release: tag-free control clips for ``mini``.

Every ``mini`` clip carries a challenge tag, so a classic method's "plain" numbers need clips
without one: ``controls`` is one ``synthetic://`` street source with no challenge (walking pace,
no crowd, daylight, textured) and three clips in the rotation modes of ``mini``'s challenge
clips (orbit, cinematic, waypoints), same size and frame rate. Built and scored like ``mini``
(``orbit build controls``); docs/benchmarks.md compares the two with ``orbit baseline``.

Regenerate the shipped copy with::
    orbit release author --recipe controls --out orbit_dataset/releases/controls --overwrite

Conventions: :mod:`orbit_dataset.conventions`; frame ``i`` of the source is at ``i / 30`` seconds.
"""

from __future__ import annotations

from pathlib import Path

from orbit_builder.authoring.mini import ATTRIBUTION, CITATION, FPS, HEIGHT, LICENSE, SOURCE_FRAMES, source_url
from orbit_builder.authoring.plan import ClipRequest, SourceInput
from orbit_builder.authoring.recipe import Recipe
from orbit_dataset.release.io import EMBEDDED_RELEASES_DIR

NAME = "controls"
VERSION = "1.0.0"
MASTER_SEED = 20260402
#: (source id, world seed, challenge tags): no tag.
SOURCE = ("street", 405, ())
#: (clip id, first source frame, frames, mode, noise, frame format), modes of mini's challenge clips.
CLIPS = (
    ("street-orbit", 0, 240, "orbit", "medium", "16:9-landscape"),
    ("street-cinematic", 60, 180, "cinematic", "none", "4:3-landscape"),
    ("street-waypoints", 120, 180, "waypoints", "medium", "16:9-portrait"),
)
DESCRIPTION = (
    "ORBIT controls: three tag-free control clips (a plain synthetic 360° street, no challenge) in the "
    "rotation modes of mini's clips, so that a method's numbers on mini's challenge clips can be compared "
    "with plain footage. Generated locally with exact ground truth (orbit_dataset.synthetic)."
)


def controls_recipe(source_frames: int = SOURCE_FRAMES, height: int = HEIGHT) -> Recipe:
    """The ``controls`` recipe; smaller ``source_frames`` / ``height`` shrink it (clips scaled alike)."""
    sid, seed, tags = SOURCE
    scale = source_frames / SOURCE_FRAMES
    sources = [SourceInput.synthetic(sid, source_url(sid, seed, tags, source_frames, height), license=LICENSE,
                                     attribution=ATTRIBUTION)]
    clips = []
    for cid, first, n, mode, noise, fmt in CLIPS:
        start = int(round(first * scale))
        count = max(2, min(int(round(n * scale)), source_frames - start))
        clips.append(ClipRequest(id=cid, source_id=sid, start_s=start / FPS, n_frames=count, mode=mode,
                                 noise=noise, frame_format=fmt))
    full = (source_frames, height) == (SOURCE_FRAMES, HEIGHT)
    return Recipe(name=NAME if full else f"{NAME}-s{source_frames}-h{height}", master_seed=MASTER_SEED,
                  sources=sources, clips=clips, version=VERSION, description=DESCRIPTION, citation=CITATION,
                  provenance={"recipe": "orbit_builder.authoring.controls" + ("" if full else
                                                                    f"(source_frames={source_frames}, height={height})")})


#: Where the shipped copy lives (inside the installed orbit_dataset package).
SHIPPED: Path = EMBEDDED_RELEASES_DIR / NAME
