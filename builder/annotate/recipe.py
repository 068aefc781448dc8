"""Stage 9 of :mod:`orbit_builder.annotate`: ``DIR/recipe.json`` for ``orbit release author --recipe``.

One source entry per segment (separate reconstructions have unrelated frames and scales): id
``<name>-sNN``, the same video URL, its own trajectory ``segments/NN.tum`` (timestamps on the
source timeline), ``scale_factor`` and ``scale_method`` (``none`` | ``factor`` | ``camera-height`` |
``depth``); one clip request per segment over its frames with the cross-validation's
``failed_faces`` (tags are left for the user). Top-level ``provenance`` records the annotation
(pycolmap version, options, the report's summary numbers). Written from the run's typed stage
results (:class:`~orbit_builder.annotate.results.AnnotationRun`), as the report is.
"""

from __future__ import annotations

import re
from pathlib import Path

from orbit_builder.annotate.report import colmap_versions, dumps
from orbit_builder.annotate.results import AnnotationRun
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


def recipe(run: AnnotationRun) -> dict:
    """The recipe of an annotation, from its typed stage results (see the module docstring)."""
    cfg, video = run.config, run.video
    base = _name(video, cfg.name)
    sources, clips = [], []
    for s in run.segments:
        sid = f"{base}-s{s.index:02d}"
        sources.append({"id": sid, "url": _url(video), "license": cfg.license, "attribution": cfg.attribution,
                        "trajectory": s.tum, "trajectory_format": "tum",
                        "scale_factor": float(s.scale.get("factor_applied", 1.0)), "scale_method": s.scale_method,
                        **declared_projection(run.projection)})
        clips.append({"id": f"{sid}-c00", "source_id": sid, "start_s": s.start_s, "n_frames": s.n_frames,
                      "failed_faces": s.failed_faces})
    best = run.best
    return {"name": base, "version": "1.0.0", "master_seed": MASTER_SEED,
            "description": f"Clips of {video} with rig-SfM ground truth from orbit annotate (see provenance).",
            "sources": sources, "clips": clips,
            "provenance": {"annotation_tool": "orbit annotate", **colmap_versions(), "options": run.arguments(),
                           "sfm_options": run.sfm.result.options["options"],
                           "report": {"registered_fraction": run.registered_fraction,
                                      "mean_reprojection_px": best.segment.model.mean_reprojection_error,
                                      "segments": [[s.start_s, s.end_s] for s in run.segments],
                                      "scale": {k: best.scale.get(k) for k in
                                                ("method", "value", "mu", "sigma", "accepted")},
                                      "gravity": best.gravity["method"],
                                      "failed_faces": best.failed_faces}}}


def declared_projection(decision: dict | None) -> dict:
    """``{"projection": "equirectangular"}`` when ``--projection`` declared the video the whole sphere (the
    decision's method is ``override``): release authoring then honours the same declaration instead of
    testing the frames again; else ``{}``."""
    return {"projection": "equirectangular"} if (decision or {}).get("method") == "override" else {}


def write_recipe(out: Path, run: AnnotationRun) -> Path:
    """Write ``out/recipe.json`` (:func:`recipe`); returns its path."""
    path = out / "recipe.json"
    atomic_write_text(path, dumps(recipe(run)))
    return path
