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
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.release.model import Release
from orbit_dataset.release.schema import CHALLENGE_TAGS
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

    def author(self, **kwargs) -> Release:
        """:func:`author_release` of this recipe (``kwargs``: out, cache_dir, progress, ...)."""

        return author_release(self.name, self.sources, self.clips, master_seed=self.master_seed,
                              version=self.version, description=self.description, citation=self.citation,
                              tag_vocabulary=self.tag_vocabulary, hfov_range=self.hfov_range,
                              provenance={**self.provenance, **kwargs.pop("provenance", {})}, **kwargs)


_RECIPE_KEYS = {"name", "version", "description", "citation", "master_seed", "tag_vocabulary", "hfov_range",
                "sources", "clips"}
_SOURCE_KEYS = {"id", "url", "license", "attribution", "trajectory", "trajectory_format", "fps", "scale_factor",
                "tags", "projection", "video", "sha256", "n_fingerprints"}
_CLIP_KEYS = {f for f in ClipRequest.__dataclass_fields__}


def load_recipe(path) -> Recipe:
    """Read a JSON recipe (docs/release-format.md, "Authoring").

    Layout::
        {"name": "orbit", "version": "1.0.0", "master_seed": 2025, "description": "...", "citation": "...",
         "tag_vocabulary": [...], "hfov_range": [30, 120],                     (both optional)
         "sources": [{"id": "...", "url": "https://...", "license": "...", "attribution": "...",
                      "trajectory": "gt/src.txt",   (TUM/KITTI/EuRoC/COLMAP/npz; world_from_rig, metres)
                      "scale_factor": 1.0, "tags": ["crowd"], "video": "videos/src.mp4"}, ...]
         "clips": [{"id": "...", "source_id": "...", "start_s": 12.0, "n_frames": 300,
                    "failed_faces": ["left"], "mode": null, ...}, ...]}

    A ``synthetic://`` source may omit ``trajectory`` (its GT is exact). Relative paths
    are relative to the recipe's folder.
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
    sources = []
    for k, s in enumerate(data["sources"]):
        _keys(s, _SOURCE_KEYS, {"id", "url", "license", "attribution"}, f"recipe {path}: sources[{k}]")
        extra = {key: s[key] for key in ("scale_factor", "projection", "sha256", "n_fingerprints") if key in s}
        if "tags" in s:
            extra["tags"] = tuple(s["tags"])
        if s.get("video"):
            extra["video"] = base / s["video"]
        if "trajectory" in s:
            traj = read_trajectory(base / s["trajectory"], s.get("trajectory_format"), fps=s.get("fps"))
            sources.append(SourceInput(id=s["id"], url=s["url"], license=s["license"], attribution=s["attribution"],
                                       timestamps=traj.timestamps, world_from_rig=traj.poses, **extra))
        elif str(s["url"]).startswith("synthetic://"):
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
                  hfov_range=tuple(hfov) if hfov else None, provenance={"recipe": str(path.name)})


def _keys(obj, allowed: set, required: set, where: str) -> None:
    if not isinstance(obj, dict):
        raise InvalidInputError(f"{where}: must be a JSON object")
    missing, unknown = sorted(required - set(obj)), sorted(set(obj) - allowed)
    if missing or unknown:
        raise InvalidInputError(f"{where}: missing keys {missing}, unknown keys {unknown} (allowed: {sorted(allowed)})")
