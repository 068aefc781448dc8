"""Stage 9 of :mod:`orbit_builder.annotate`: ``DIR/recipe.json`` for ``orbit release author --recipe``.

One source entry per segment (separate reconstructions have unrelated frames and scales): id
``<name>-sNN``, the same video URL, its own trajectory ``segments/NN.tum`` (timestamps on the
source timeline), ``scale_factor`` and ``scale_method`` (``none`` | ``factor`` | ``camera-height`` |
``depth``); one clip request per segment over its frames with the cross-validation's
``failed_faces`` (tags are left for the user). Top-level ``provenance`` records the annotation
(pycolmap version, options, the report's summary numbers).
"""

from __future__ import annotations

import re
from pathlib import Path

from orbit_builder.annotate.report import dumps
from orbit_dataset.files import atomic_write_text
from orbit_dataset.synthetic.spec import is_synthetic_url

#: Recipe master seed (the user may change it).
MASTER_SEED = 2025


def _name(video: str, name: str | None) -> str:
    if name:
        return name
    stem = "synthetic" if is_synthetic_url(video) else Path(str(video).split("?")[0]).stem
    return re.sub(r"[^A-Za-z0-9._-]+", "-", stem).strip("-._").lower()[:48] or "annotated"


def _url(video: str) -> str:
    if "://" in str(video):
        return str(video)
    return Path(video).expanduser().resolve().as_uri()


def write_recipe(out: Path, rep: dict, *, video: str, license: str, attribution: str, name: str | None) -> Path:
    """Write ``out/recipe.json`` from the report; returns its path."""
    base = _name(video, name)
    sources, clips = [], []
    for s in rep["segments"]:
        sid = f"{base}-s{s['index']:02d}"
        sc = s["scale"]
        method = sc["method"] if sc.get("accepted") else "none"
        sources.append({"id": sid, "url": _url(video), "license": license, "attribution": attribution,
                        "trajectory": s["tum"], "trajectory_format": "tum",
                        "scale_factor": float(sc.get("factor_applied", 1.0)), "scale_method": method,
                        # --projection declared the video the whole sphere: authoring honours the same declaration
                        **({"projection": "equirectangular"}
                           if (rep.get("projection") or {}).get("method") == "override" else {})})
        clips.append({"id": f"{sid}-c00", "source_id": sid, "start_s": s["start_s"], "n_frames": s["n_frames"],
                      "failed_faces": s["failed_faces"]})
    recipe = {"name": base, "version": "1.0.0", "master_seed": MASTER_SEED,
              "description": f"Clips of {video} with rig-SfM ground truth from orbit annotate (see provenance).",
              "sources": sources, "clips": clips,
              "provenance": {"annotation_tool": "orbit annotate", "pycolmap_version": rep["pycolmap_version"],
                             "colmap_version": rep["colmap_version"], "options": rep["options"]["arguments"],
                             "sfm_options": rep["options"]["sfm"]["options"],
                             "report": {"registered_fraction": rep["registered_fraction"],
                                        "mean_reprojection_px": rep["mean_reprojection_px"],
                                        "segments": [[s["start_s"], s["end_s"]] for s in rep["segments"]],
                                        "scale": {k: rep["scale"].get(k) for k in
                                                  ("method", "value", "mu", "sigma", "accepted")},
                                        "gravity": rep["gravity"]["method"],
                                        "failed_faces": rep["failed_faces"]}}}
    path = out / "recipe.json"
    atomic_write_text(path, dumps(recipe))
    return path
