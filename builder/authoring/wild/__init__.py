"""The recipe of ``wild``: clips of real 360° videos, with rig-SfM ground truth from ``orbit annotate``.

Two real videos with a moving camera (provenance in ``../shared/data/real360/README.md``):

* ``overpass``: a convertible on a freeway passing under overpasses, the camera above the car
  (its bonnet, windscreen frame and passengers in view); 2048 x 1024, 120 frames (4 s).
* ``alcatraz``: a hand-held Ricoh Theta carried at walking pace down the Alcatraz cell-house
  corridor among a tour group (the holder's hand in view); 640 x 322 stored with sample aspect
  161:160, 1202 frames (40 s).

Authoring material, all in this folder: the feature masks (:mod:`.masks`), and per video the
output of ``orbit annotate`` (``annotations/<id>/``: ``report.json``, ``summary.txt``,
``segments/NN.tum``) run with the command in :data:`ANNOTATE_COMMANDS`. Each source's URL is the
pinned URL of the file, with its SHA-256 and size, so ``orbit build wild`` fetches exactly that
file (or takes it from ``--source-dir``, found by its content).

Clips are cut only from faces whose cross-validation crop passed (a face whose crop failed gets
no clip, and a video with no passing face is left out with its reasons, :func:`exclusions`): the
clip's initial view is one of the passing faces, drawn from the master seed. The paper instead
starts a clip from a *failed* face (Sec. 3.3: a hard viewing direction); on real footage a failed
crop may as well mean wrong ground truth in that direction, so ``wild`` keeps to the directions the
ground truth was checked in. The one exception is not a benchmark clip: ``alcatraz-forward``
(:data:`FIXED_VIEWS`, split ``check``) looks along the walk from the front face, whose crop fails
cross-validation on translation; it is the clip on which the independent check (plain pycolmap
against the ground truth's rotations) runs for the walk. Clips are shorter than the paper's 150
frames where a source is (``overpass``: 120 frames).

Regenerate the shipped copy with::
    orbit release author --recipe wild --source-dir ../shared/data/real360 --accept-unscaled \
        --out orbit_dataset/releases/wild --overwrite

Conventions: :mod:`orbit_dataset.conventions`; times on each source's own timeline (seconds).
"""

from __future__ import annotations

import json
import shlex
from dataclasses import dataclass
from pathlib import Path

from orbit_builder.annotate.recheck import MORE_FILE, read_more
from orbit_builder.authoring.plan import CROSS_VALIDATED_FACES, ClipRequest, SourceInput
from orbit_builder.authoring.recipe import Recipe
from orbit_builder.sources.content import sha256_of
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.release.io import EMBEDDED_RELEASES_DIR
from orbit_dataset.rng import stream
from orbit_dataset.trajectories.files import read_trajectory

HERE = Path(__file__).resolve().parent
ANNOTATIONS = HERE / "annotations"
NAME = "wild"
VERSION = "1.1.0"  # 1.1.0: alcatraz-forward, the clip of the walk's independent check
MASTER_SEED = 20261224


@dataclass(frozen=True)
class WildSource:
    """A real video of ``wild`` and how it was annotated."""

    id: str
    url: str
    sha256: str
    size_bytes: int
    license: str
    attribution: str
    #: The file's name in ../shared/data/real360 (authoring and tests only; builds find it by content).
    shared_name: str
    mask: str
    #: orbit annotate --face-size: about the source's own sampling (a 120° face of a W-wide
    #: equirectangular frame holds ~0.55 W pixels across), at most annotate's default 512.
    face_size: int
    #: Metres; why this height (orbit annotate --camera-height).
    camera_height_m: float
    camera_height_why: str
    tags: tuple[str, ...]
    tags_why: str


SOURCES = (
    WildSource(
        id="overpass",
        url="https://raw.githubusercontent.com/flimshaw/Valiant360/79f1b528886ab580e1624ef3b5857dbd541d62c4/"
            "build/overpass-clip.mp4",
        sha256="f90c37f0b28640bf17ec49b43310c4692082db0c97d6ad1050ff9abf61f18543", size_bytes=3998850,
        license="MIT",
        attribution="flimshaw/Valiant360, build/overpass-clip.mp4 @ 79f1b528 (MIT is the repository licence; "
                    "the footage credit is not stated)",
        shared_name="valiant360_overpass-clip.mp4", mask="valiant360_overpass.png", face_size=512,
        camera_height_m=1.6,
        camera_height_why="the camera rides on a pole above the windscreen of a convertible: a car's roofline "
                          "is ~1.3 m, and the camera sees the top of the windscreen frame just below it",
        tags=("speed", "ego"),
        tags_why="speed: a car at freeway speed (the overpass pillars pass within a second); ego: the car's "
                 "bonnet, windscreen frame and passengers move rigidly with the camera and fill the lower views"),
    WildSource(
        id="alcatraz",
        url="https://raw.githubusercontent.com/googlearchive/vrview/610e20c825f65f9a266da399b154d18e7c31de3f/"
            "examples/adaptive/dash/richoh1_0_3.mp4",
        sha256="0539aab55ddf13765f1c52388a86579500b1c0b3bb7417930d47938ace4a99ba", size_bytes=2754273,
        license="Apache-2.0",
        attribution="googlearchive/vrview, examples/adaptive/dash/richoh1_0_3.mp4 @ 610e20c8 (Apache-2.0 is the "
                    "repository licence; the footage credit is not stated)",
        shared_name="vrview_alcatraz-walk.mp4", mask="vrview_alcatraz.png", face_size=256,
        camera_height_m=1.3,
        camera_height_why="a Ricoh Theta held out in front at chest height by a walking adult (the hand and "
                          "thumb fill the bottom of the frame, so the arm is bent, not raised)",
        tags=("crowd", "ego"),
        tags_why="crowd: a tour group walks around and ahead of the camera, people within a metre; ego: the "
                 "holder's hand covers the bottom of the sphere and moves with the camera"),
)

#: How each annotation was made (run from the repository root; ``--mask`` is this folder's image).
ANNOTATE_COMMANDS = {
    s.id: (f"orbit annotate ../shared/data/real360/{s.shared_name} --out builder/authoring/wild/annotations/{s.id} "
           f"--mask builder/authoring/wild/{s.mask} --camera-height {s.camera_height_m} --face-size {s.face_size} "
           f"--license {shlex.quote(s.license)} --attribution {shlex.quote(s.attribution)} --name {s.id}")
    for s in SOURCES}

#: (clip id, source id, first source frame, frames, mode, noise, frame format): the paper's rotation
#: modes, noise levels and formats, spread over the two sources; HFOVs from the sampler's U(30, 120).
CLIPS = (
    ("overpass-orbit", "overpass", 0, 120, "orbit", "medium", "16:9-landscape"),
    ("overpass-cinematic", "overpass", 0, 120, "cinematic", "none", "4:3-portrait"),
    ("alcatraz-original", "alcatraz", 0, 300, "original", "none", "16:9-landscape"),
    ("alcatraz-scan", "alcatraz", 300, 300, "scan", "medium", "4:3-landscape"),
    ("alcatraz-waypoints", "alcatraz", 600, 300, "waypoints", "large", "16:9-portrait"),
    ("alcatraz-roll", "alcatraz", 900, 300, "roll", "medium", "4:3-portrait"),
    ("alcatraz-forward", "alcatraz", 600, 300, "original", "none", "16:9-landscape"),
)

#: Source id -> the clip the independent check of its ground truth runs on (plain pycolmap, K fixed,
#: against the clip's ground truth; issue 23 item 5; tests/orbit_dataset/evaluation/test_independent_gt.py).
INDEPENDENT_CHECK_CLIPS = {"overpass": "overpass-orbit", "alcatraz": "alcatraz-forward"}

#: Clips whose view is set, not drawn: clip id -> base face, HFOV (degrees), split and why.
#: ``alcatraz-forward`` is the clip the independent check of the walk's ground truth runs on (issue 23
#: item 5, tests/orbit_dataset/evaluation/test_independent_gt.py); it is not a benchmark clip (split
#: ``check``). Plain COLMAP on one perspective view of the walk gets the rotations right only looking
#: *along* it: there the camera's translation flows radially from the focus of expansion, unlike any
#: rotation, while in the side views (right, left: the faces that passed cross-validation) translation
#: past the near cell walls flows like a yaw and is confused with it (the bas-relief ambiguity).
#: Measured with fixed OpenCV crops of the source, plain pycolmap, 150 frames of 300 (docs/benchmarks.md):
#: the views along the walk pass the check on 7 of 8 quarters, the side views on none. Looking along the
#: walk is also where single-view SfM is weak on *translation* (its scale drifts): the front crop fails the
#: paper's cross-validation on ATE while its rotations agree (:data:`MORE_CROPS`), so no benchmark clip
#: starts there. A relative-rotation angle is the same for every view fixed on the rig, so this clip checks
#: the very rotations the walk's benchmark clips inherit.
FIXED_VIEWS = {
    "alcatraz-forward": {"base_face": "front", "hfov_deg": 100.0, "split": "check",
                         "why": "the independent check's clip of alcatraz, not a benchmark clip: a view along the "
                                "walk, where plain COLMAP's rotations are best conditioned; the front crop fails "
                                "cross-validation on translation (ATE), not on rotation (see "
                                "orbit_builder.authoring.wild.FIXED_VIEWS and docs/wild.md)"},
}

#: Each clip's challenge tags, set by looking at its rendered frames (docs/wild.md shows them), and why.
CLIP_TAGS = {
    "overpass-orbit": (("speed", "ego", "texture"),
                       "speed: freeway speed, overpass pillars cross the view within a second; ego: the car's "
                       "bonnet and windscreen frame enter the bottom of the view; texture: when the view turns up, "
                       "half of it is burnt-out white sky"),
    "overpass-cinematic": (("speed", "ego", "texture"),
                           "speed: the overpasses sweep overhead within a second; ego: the car's red rear deck fills "
                           "the lower third of the view, moving with the camera; texture: burnt-out white sky fills "
                           "half of the view in the first and last seconds"),
    "alcatraz-original": (("light", "crowd"),
                          "light: the cell-house interior is dim and low in contrast (brown, blurred cell bars); "
                          "crowd: tour-group members walk into the view in the second half"),
    "alcatraz-scan": (("crowd", "ego"),
                      "crowd: a visitor walks beside the camera, within a metre, through most of the clip; ego: "
                      "the holder's hand sweeps into the bottom of the view"),
    "alcatraz-waypoints": (("crowd", "ego"),
                           "crowd: visitors ahead and a man filling half the view next to the camera; ego: the "
                           "holder's hand and thumb cover the bottom of the view at the end"),
    "alcatraz-roll": (("light",),
                      "light: a dim, low-contrast view of the cell walls and upper tiers (one person passes at the "
                      "end, not a crowd; no hand in view)"),
    "alcatraz-forward": (("crowd",),
                         "crowd: the tour group walks ahead down the corridor in the middle of the view through the "
                         "whole clip, moving with the camera (the holder's blurred thumb only touches the lower-left "
                         "corner at times: too little for ego; the corridor is lit by its skylights: not light)"),
}

DESCRIPTION = (
    "ORBIT wild: clips of two real 360° videos with a moving camera (a car on a freeway, a hand-held walk "
    "among a tour group), with ground truth from rig SfM on the whole 360° video (orbit annotate), "
    "cross-validated per face with the paper's thresholds; benchmark clips (split test) only from faces that "
    "passed; split check holds the view along the walk on which plain COLMAP confirms the walk's rotations."
)


def annotation(source_id: str, root: Path = ANNOTATIONS) -> dict:
    """The ``report.json`` of a source's annotation."""
    path = Path(root) / source_id / "report.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InvalidInputError(f"wild: no annotation of {source_id!r} at {path}: run "
                                f"`{ANNOTATE_COMMANDS[source_id]}` first") from exc


#: Faces whose crop passed in the committed annotation but failed when the same annotation was run again
#: (two threads: COLMAP's mapping is not repeatable): treated as failed, so no clip relies on them.
UNSTABLE_FACES = {
    "overpass": {"left": "a rerun of the same command (benchmarks/annotate_real.py, 2026-12-24 02:34 UTC) failed "
                         "this crop: its single-camera SfM posed 2 of the rig's keyframes (< 5)"},
}


#: Crops cross-validated after the annotation, on its committed ground truth (``orbit annotate --more-crops``,
#: orbit_builder.annotate.recheck; the verdicts in ``annotations/<id>/cross_validation_more.json``). The
#: paper leaves the front out because its ORB-SLAM2 bootstrap starts there; annotate has no such bootstrap.
MORE_CROPS = {"alcatraz": ("front",)}
MORE_COMMANDS = {
    sid: (f"orbit annotate ../shared/data/real360/{s.shared_name} --out builder/authoring/wild/annotations/{sid} "
          f"--mask builder/authoring/wild/{s.mask} --more-crops {' '.join(faces)}")
    for sid, faces in MORE_CROPS.items() for s in SOURCES if s.id == sid}


def more_cross_validation(source_id: str, root: Path = ANNOTATIONS) -> dict:
    """Face -> verdict of the crops in :data:`MORE_CROPS` for ``source_id`` (segment 0); {} when none."""
    if source_id not in MORE_CROPS:
        return {}
    more = read_more(Path(root) / source_id)
    segs = [s for s in more.get("segments", []) if s["index"] == 0]
    got = segs[0]["cross_validation"] if segs else {}
    missing = [f for f in MORE_CROPS[source_id] if f not in got]
    if missing:
        raise InvalidInputError(f"wild: no verdict of the crop(s) {missing} of {source_id!r} in "
                                f"{Path(root) / source_id / MORE_FILE}: run `{MORE_COMMANDS[source_id]}`")
    return {f: got[f] for f in MORE_CROPS[source_id]}


def passing_faces(segment: dict, source_id: str | None = None, more: dict | None = None) -> list[str]:
    """The cross-validated faces whose crop passed in a report segment (less :data:`UNSTABLE_FACES`), then
    those of ``more`` (:func:`more_cross_validation`) that passed."""
    cv = segment.get("cross_validation") or {}
    unstable = UNSTABLE_FACES.get(source_id, {})
    paper = [f for f in CROSS_VALIDATED_FACES if (cv.get(f) or {}).get("passed") and f not in unstable]
    return paper + [f for f, e in (more or {}).items() if e.get("passed") and f not in unstable]


def failed_faces(segment: dict, source_id: str | None = None, more: dict | None = None) -> list[str]:
    """Every checked face (the paper's three and ``more``'s) that did not pass (or is unstable)."""
    ok = set(passing_faces(segment, source_id, more))
    return [f for f in (*CROSS_VALIDATED_FACES, *(more or {})) if f not in ok]


def exclusions(root: Path = ANNOTATIONS) -> dict[str, list[str]]:
    """Source id -> reasons it gives no clip (every face failed), from the annotations."""
    out = {}
    for s in SOURCES:
        seg = annotation(s.id, root)["segments"][0]
        if not passing_faces(seg, s.id, more_cross_validation(s.id, root)):
            out[s.id] = [f"{f}: {(seg.get('cross_validation') or {}).get(f, {}).get('error') or 'failed'}"
                         for f in CROSS_VALIDATED_FACES]
    return out


def wild_recipe(root: Path = ANNOTATIONS) -> Recipe:
    """The ``wild`` recipe from the annotations in ``root`` (the largest segment of each video)."""
    sources, clips, scale_methods, excluded = [], [], {}, {}
    for s in SOURCES:
        rep = annotation(s.id, root)
        seg = rep["segments"][0]
        more = more_cross_validation(s.id, root)
        faces = passing_faces(seg, s.id, more)
        if not faces:
            excluded[s.id] = "no face passed cross-validation"
            continue
        traj = read_trajectory(Path(root) / s.id / "segments" / "00.tum", "tum")
        sc = seg["scale"]
        scale_methods[s.id] = sc["method"] if sc.get("accepted") else "none"
        sources.append(SourceInput(id=s.id, url=s.url, license=s.license, attribution=s.attribution,
                                   timestamps=traj.timestamps, world_from_rig=traj.poses,
                                   scale_factor=float(sc.get("factor_applied", 1.0)), tags=s.tags, sha256=s.sha256))
        for cid, sid, first, n, mode, noise, fmt in CLIPS:
            if sid != s.id:
                continue
            if first >= len(traj.timestamps) - 1:
                excluded[cid] = f"the ground truth of {sid} ends before frame {first}"
                continue
            start = float(traj.timestamps[first])  # the GT frame `first` of the annotated segment
            count = min(n, len(traj.timestamps) - first)
            fixed = FIXED_VIEWS.get(cid, {})
            split = fixed.get("split", "test")
            base = fixed.get("base_face") or (
                stream(MASTER_SEED, f"wild/base-face/{cid}").choice(faces) if len(faces) > 1 else faces[0])
            if base not in faces and split == "test":
                raise InvalidInputError(f"wild: benchmark clip {cid!r} starts from the {base} face of {sid!r}, whose "
                                        f"crop did not pass cross-validation (passing: {faces}): choose one of "
                                        "those, or put the clip in another split than 'test'")
            clips.append(ClipRequest(id=cid, source_id=sid, start_s=start, n_frames=count, mode=mode, noise=noise,
                                     frame_format=fmt, base_face=base, hfov_deg=fixed.get("hfov_deg"),
                                     tags=CLIP_TAGS[cid][0], split=split,
                                     failed_faces=tuple(failed_faces(seg, s.id, more))))
    provenance = {"recipe": "orbit_builder.authoring.wild",
                  "annotations": {s.id: {"command": ANNOTATE_COMMANDS[s.id],
                                         "camera_height_m": s.camera_height_m, "why": s.camera_height_why,
                                         "tags": list(s.tags), "tags_why": s.tags_why, "mask": s.mask,
                                         "mask_sha256": sha256_of(HERE / s.mask),
                                         "more_crops_command": MORE_COMMANDS.get(s.id),
                                         "more_cross_validation": {
                                             f: {k: e.get(k) for k in ("passed", "ate", "rpe_r", "rpe_t", "tau",
                                                                       "thresholds", "checks", "error")}
                                             for f, e in more_cross_validation(s.id, root).items()}}
                                  for s in SOURCES},
                  "clip_tags": {cid: {"tags": list(t), "why": why} for cid, (t, why) in CLIP_TAGS.items()},
                  "unstable_faces": UNSTABLE_FACES,
                  "excluded_sources": excluded,
                  "clip_base_faces": "a passing face (cross-validated), drawn from the master seed, except the "
                                     "clips of fixed_views; see orbit_builder.authoring.wild",
                  "fixed_views": FIXED_VIEWS,
                  "independent_check_clips": INDEPENDENT_CHECK_CLIPS}
    return Recipe(name=NAME, master_seed=MASTER_SEED, sources=sources, clips=clips, version=VERSION,
                  description=DESCRIPTION, provenance=provenance, scale_methods=scale_methods)


#: Where the shipped copy lives (inside the installed orbit_dataset package).
SHIPPED: Path = EMBEDDED_RELEASES_DIR / NAME
