"""JSON recipes for :func:`orbit_builder.authoring.author.author_release`: the
:class:`Recipe` and :func:`load_recipe`, which spells out sources and clip
requests for the command line (part of :mod:`orbit_builder.authoring.author`, which
re-exports them).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from orbit_builder.authoring.author import author_release
from orbit_builder.authoring.plan import ClipRequest, SourceInput
from orbit_dataset.errors import InvalidInputError, UnscaledGroundTruthError
from orbit_dataset.release.model import Release
from orbit_dataset.release.schema import CHALLENGE_TAGS
from orbit_dataset.synthetic.spec import is_synthetic_url
from orbit_dataset.trajectories.files import read_trajectory


@dataclass(frozen=True)
class Recipe:
    """Everything :func:`author_release` needs, as read from a JSON recipe."""

    name: str
    master_seed: int
    sources: list[SourceInput]
    clips: list[ClipRequest]
    version: str = "1.0.0"
    description: str = ""
    citation: str = ""
    tag_vocabulary: tuple[str, ...] = CHALLENGE_TAGS
    hfov_range: tuple[float, float] | None = None
    provenance: dict = field(default_factory=dict)
    #: source id -> how its GT was brought to metres (one of :data:`SCALE_METHODS`), where the recipe says.
    scale_methods: dict = field(default_factory=dict)

    def unscaled_sources(self) -> list[str]:
        """Ids of the sources whose ground truth is at SfM scale (``scale_method`` "none")."""
        return [sid for sid, method in self.scale_methods.items() if method == "none"]

    def author(self, *, accept_unscaled: bool = False, **kwargs) -> Release:
        """:func:`author_release` of this recipe (``kwargs``: out, cache_dir, progress, ...).

        The release's provenance gets the recipe's ``provenance`` and, per source with a
        ``scale_method``, ``source_scale[<id>] = {"method", "factor"}``; with unscaled sources
        (and ``accept_unscaled``) also ``unscaled_ground_truth: [<ids>]``.

        Raises:
            UnscaledGroundTruthError: a source has ``scale_method`` "none" and ``accept_unscaled`` is False.
        """
        unscaled = self.unscaled_sources()
        if unscaled and not accept_unscaled:
            raise UnscaledGroundTruthError(
                f"recipe {self.name!r}: sources {unscaled} have scale_method \"none\": their ground truth is at "
                "SfM scale, not metres (translation errors would be meaningless); give them a metric scale "
                "(orbit annotate --camera-height M or --scale F), or pass --accept-unscaled (accept_unscaled=True) "
                "to author them as they are (the release records it)")
        record = dict(self.provenance)
        if self.scale_methods:
            factors = {s.id: s.scale_factor for s in self.sources}
            record["source_scale"] = {sid: {"method": m, "factor": float(factors[sid])}
                                      for sid, m in self.scale_methods.items()}
        if unscaled:
            record["unscaled_ground_truth"] = unscaled
        return author_release(self.name, self.sources, self.clips, master_seed=self.master_seed,
                              version=self.version, description=self.description, citation=self.citation,
                              tag_vocabulary=self.tag_vocabulary, hfov_range=self.hfov_range,
                              provenance={**record, **kwargs.pop("provenance", {})}, **kwargs)


#: Values of a source's "scale_method": how its GT trajectory was brought to metres.
#: "none": left at SfM scale (refused unless accepted); "factor": a given factor (--scale);
#: "camera-height": the camera's known height above the ground plane; "depth": a metric-depth model.
SCALE_METHODS = ("none", "factor", "camera-height", "depth")
#: Provenance keys the authoring tool writes itself: a recipe's "provenance" may not set them.
RESERVED_PROVENANCE = ("tool", "master_seed", "hfov_range_deg", "fingerprint_render", "recipe", "source_scale",
                       "unscaled_ground_truth", "derived_from", "force", "expected_bytes", "full_sphere")


_RECIPE_KEYS = {"name", "version", "description", "citation", "master_seed", "tag_vocabulary", "hfov_range",
                "sources", "clips", "provenance"}
_SOURCE_KEYS = {"id", "url", "license", "attribution", "trajectory", "trajectory_format", "fps", "scale_factor",
                "scale_method", "tags", "projection", "video", "sha256", "n_fingerprints"}
_CLIP_KEYS = {f for f in ClipRequest.__dataclass_fields__}


def load_recipe(path) -> Recipe:
    """Read a JSON recipe (docs/release-format.md, "Authoring").

    Layout::
        {"name": "orbit", "version": "1.0.0", "master_seed": 2025, "description": "...", "citation": "...",
         "tag_vocabulary": [...], "hfov_range": [30, 120],                     (both optional)
         "provenance": {"annotation": {...}},      (optional: merged into the release's provenance)
         "sources": [{"id": "...", "url": "https://...", "license": "...", "attribution": "...",
                      "trajectory": "gt/src.txt",   (TUM/KITTI/EuRoC/COLMAP/npz; world_from_rig, metres)
                      "scale_factor": 1.0, "scale_method": "camera-height",   (optional; see SCALE_METHODS)
                      "tags": ["crowd"], "video": "videos/src.mp4"}, ...]
         "clips": [{"id": "...", "source_id": "...", "start_s": 12.0, "n_frames": 300,
                    "failed_faces": ["left"], "mode": null, ...}, ...]}

    A ``synthetic://`` source may omit ``trajectory`` (its GT is exact). Relative paths
    are relative to the recipe's folder. ``scale_method`` "none" (GT at SfM scale) makes
    :meth:`Recipe.author` refuse the recipe unless ``accept_unscaled``; it then needs no
    ``scale_factor`` other than 1. The provenance may not set the keys the tool writes
    (:data:`RESERVED_PROVENANCE`). Neither key changes the release's content fingerprint
    (provenance is outside it).
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"recipe {path}: cannot be read as JSON ({exc})") from exc
    if not isinstance(data, dict):
        raise InvalidInputError(f"recipe {path}: must be a JSON object")
    _keys(data, _RECIPE_KEYS, {"name", "master_seed", "sources", "clips"}, f"recipe {path}")
    base = path.parent
    provenance = data.get("provenance", {})
    if not isinstance(provenance, dict):
        raise InvalidInputError(f"recipe {path}: 'provenance' must be a JSON object; got {type(provenance).__name__}")
    reserved = sorted(set(provenance) & set(RESERVED_PROVENANCE))
    if reserved:
        raise InvalidInputError(f"recipe {path}: 'provenance' may not set {reserved} (the authoring tool records "
                                "them); rename those keys")
    sources, scale_methods = [], {}
    for k, s in enumerate(data["sources"]):
        _keys(s, _SOURCE_KEYS, {"id", "url", "license", "attribution"}, f"recipe {path}: sources[{k}]")
        if "scale_method" in s:
            method = s["scale_method"]
            if method not in SCALE_METHODS:
                raise InvalidInputError(f"recipe {path}: sources[{k}] ({s['id']!r}) has scale_method {method!r}; "
                                        f"use one of {list(SCALE_METHODS)}")
            if method == "none" and s.get("scale_factor", 1.0) != 1.0:
                raise InvalidInputError(f"recipe {path}: sources[{k}] ({s['id']!r}) has scale_method \"none\" but "
                                        f"scale_factor {s['scale_factor']!r}; an unscaled source has factor 1 (or "
                                        "name the method that found the factor)")
            scale_methods[s["id"]] = method
        extra = {key: s[key] for key in ("scale_factor", "projection", "sha256", "n_fingerprints") if key in s}
        if "tags" in s:
            extra["tags"] = tuple(s["tags"])
        if s.get("video"):
            extra["video"] = base / s["video"]
        if "trajectory" in s:
            traj = read_trajectory(base / s["trajectory"], s.get("trajectory_format"), fps=s.get("fps"))
            sources.append(SourceInput(id=s["id"], url=s["url"], license=s["license"], attribution=s["attribution"],
                                       timestamps=traj.timestamps, world_from_rig=traj.poses, **extra))
        elif is_synthetic_url(str(s["url"])):
            sources.append(SourceInput.synthetic(s["id"], s["url"], license=s["license"],
                                                 attribution=s["attribution"], **extra))
        else:
            raise InvalidInputError(f"recipe {path}: sources[{k}] ({s['id']!r}) needs a 'trajectory' file "
                                    "(only synthetic:// sources come with their own ground truth)")
    clips = []
    for k, c in enumerate(data["clips"]):
        _keys(c, _CLIP_KEYS, {"id", "source_id"}, f"recipe {path}: clips[{k}]")
        clips.append(ClipRequest(**{key: tuple(v) if isinstance(v, list) else v for key, v in c.items()}))
    hfov = data.get("hfov_range")
    return Recipe(name=data["name"], master_seed=int(data["master_seed"]), sources=sources, clips=clips,
                  version=data.get("version", "1.0.0"), description=data.get("description", ""),
                  citation=data.get("citation", ""),
                  tag_vocabulary=tuple(data.get("tag_vocabulary", CHALLENGE_TAGS)),
                  hfov_range=tuple(hfov) if hfov else None, provenance={**provenance, "recipe": str(path.name)},
                  scale_methods=scale_methods)


def _keys(obj, allowed: set, required: set, where: str) -> None:
    if not isinstance(obj, dict):
        raise InvalidInputError(f"{where}: must be a JSON object")
    missing, unknown = sorted(required - set(obj)), sorted(set(obj) - allowed)
    if missing or unknown:
        raise InvalidInputError(f"{where}: missing keys {missing}, unknown keys {unknown} (allowed: {sorted(allowed)})")
