"""The recipe of ``mini``, the release embedded in the package.

``mini`` 2.0: six ``synthetic://`` sources (1024 x 512, 30 fps, 200 frames = 6.7 s each), one
challenge tag each at a severity calibrated against the paper's COLMAP column of Table 2
(:data:`SEVERITIES`; docs/benchmarks.md, "Calibrating mini"), and twelve clips of 150-200 frames,
two per source, that cover every rotation mode, all three noise levels and all four frame formats
(table in docs/release-format.md). Sources are regenerated locally by the builder from their URLs
(exact ground truth, cached), so ``mini`` builds through the same path as a release of real
videos, offline. ``mini`` 1.0.2 (four sources, tags without severities) still rebuilds the same
bytes: a tag without a severity keeps its legacy physics (orbit_dataset.synthetic.spec).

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
VERSION = "2.0.0"  # 2.0.0: one challenge per source at calibrated severities (issue 26); 1.0.2: CPU-independent renderer
#: Master seed of every clip's rotation seed (orbit_builder.authoring.author.draw_seed).
MASTER_SEED = 20260401
FPS = 30
SOURCE_FRAMES = 200
HEIGHT = 512

DESCRIPTION = (
    "ORBIT mini: a small release over six synthetic 360° street scenes generated locally with exact "
    "ground truth (orbit_dataset.synthetic), so that the whole benchmark (build, load, evaluate) runs "
    "offline on a fresh machine. Each scene carries one challenge tag at a severity calibrated against "
    "the paper's COLMAP results; twelve clips of 150-200 frames, two per scene, cover every rotation "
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

#: Severity of each challenge in ``mini`` (orbit_dataset.synthetic.spec.SEVERITY_DOC says what each
#: level does; ``speed`` in m/s, ``ego`` the share of the view the car covers). Set from wild's
#: real clips and calibrated with benchmarks/calibrate_mini.py (docs/benchmarks.md).
SEVERITIES = {"crowd": 1.0, "ego": 0.25, "fluid": 0.1, "light": 0.75, "speed": 12.0, "texture": 0.6}

#: (source id, world seed, challenge tags).
SOURCES = (
    ("plaza", 405, ("crowd",)),
    ("drive", 402, ("ego",)),
    ("canal", 403, ("fluid",)),
    ("night", 401, ("light",)),
    ("cyclist", 406, ("speed",)),
    ("snowfield", 404, ("texture",)),
)

#: (clip id, source id, first source frame, frames, mode, noise, frame format, failed cube faces).
#: Failed faces are declared (the synthetic world has no SLAM cross-validation), and a clip starts
#: from one of them: the crowd blocking the view back or left, the snowfield's left, the car's flank (right; two for
#: drive-scan so that the seeded choice between them is exercised). Every cube face is some
#: clip's base face.
CLIPS = (
    ("plaza-waypoints", "plaza", 0, 200, "waypoints", "large", "4:3-portrait", ("back",)),
    ("plaza-roll", "plaza", 50, 150, "roll", "medium", "16:9-portrait", ("left",)),
    ("drive-orbit", "drive", 0, 180, "orbit", "medium", "16:9-landscape", ("right",)),
    ("drive-scan", "drive", 50, 150, "scan", "none", "4:3-landscape", ("right", "back")),
    ("canal-orbit", "canal", 0, 200, "orbit", "large", "4:3-landscape", ()),
    ("canal-waypoints", "canal", 50, 150, "waypoints", "medium", "16:9-portrait", ()),
    ("night-original", "night", 0, 200, "original", "none", "16:9-landscape", ()),
    ("night-roll", "night", 50, 150, "roll", "large", "4:3-portrait", ()),
    ("cyclist-cinematic", "cyclist", 0, 150, "cinematic", "large", "4:3-portrait", ()),
    ("cyclist-roll", "cyclist", 50, 150, "roll", "medium", "4:3-landscape", ()),
    ("snowfield-orbit", "snowfield", 0, 200, "orbit", "none", "16:9-landscape", ()),
    ("snowfield-cinematic", "snowfield", 50, 150, "cinematic", "medium", "16:9-portrait", ("left",)),
)


#: Spec field of each tag's severity (``speed``'s is the speed override, m/s).
_SEVERITY_FIELDS = {"crowd": "crowd_severity", "ego": "ego_share", "fluid": "fluid_severity",
                    "light": "light_severity", "speed": "speed_mps", "texture": "texture_severity"}


def source_url(source_id: str, seed: int, tags, frames: int = SOURCE_FRAMES, height: int = HEIGHT,
               severities: dict | None = None) -> str:
    """The canonical ``synthetic://`` URL of a mini source, each tag at its severity
    (``severities``, default :data:`SEVERITIES`)."""
    sev = SEVERITIES if severities is None else severities
    kw = {_SEVERITY_FIELDS[t]: sev[t] for t in tags if t in sev}
    return SyntheticWorldSpec(name=source_id, seed=seed, width=2 * height, height=height, fps=FPS,
                              n_frames=frames, tags=tuple(tags), **kw).to_url()


def mini_recipe(source_frames: int = SOURCE_FRAMES, height: int = HEIGHT, severities: dict | None = None) -> Recipe:
    """The ``mini`` recipe; smaller ``source_frames`` / ``height`` shrink it (clips scaled alike).

    Args:
        source_frames: frames per source (300 for the shipped release); clip starts and
            lengths scale by ``source_frames / 300`` (at least 2 frames each).
        height: equirectangular height of the sources (512 for the shipped release).
        severities: tag -> severity (default :data:`SEVERITIES`; calibration runs try others).
    """
    scale = source_frames / SOURCE_FRAMES
    sources = [SourceInput.synthetic(sid, source_url(sid, seed, tags, source_frames, height, severities), license=LICENSE,
                                     attribution=ATTRIBUTION)
               for sid, seed, tags in SOURCES]
    clips = []
    for cid, sid, first, n, mode, noise, fmt, failed in CLIPS:
        start = int(round(first * scale))
        count = max(2, min(int(round(n * scale)), source_frames - start))
        clips.append(ClipRequest(id=cid, source_id=sid, start_s=start / FPS, n_frames=count, failed_faces=failed,
                                 mode=mode, noise=noise, frame_format=fmt))
    full = (source_frames, height) == (SOURCE_FRAMES, HEIGHT) and severities in (None, SEVERITIES)
    return Recipe(name=NAME if full else f"{NAME}-s{source_frames}-h{height}", master_seed=MASTER_SEED,
                  sources=sources, clips=clips, version=VERSION, description=DESCRIPTION, citation=CITATION,
                  provenance={"recipe": "orbit_builder.authoring.mini" + ("" if full else
                                                                f"(source_frames={source_frames}, height={height}"
                                                                + ("" if severities is None else f", severities={severities}")
                                                                + ")")})


#: Where the shipped copy lives (inside the installed orbit_dataset package).
SHIPPED: Path = EMBEDDED_RELEASES_DIR / NAME
