"""orbit_builder.authoring.recipe: the "provenance" and per-source "scale_method" keys, and the
refusal of unscaled ground truth by `orbit release author --recipe` unless --accept-unscaled."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from orbit_builder.authoring.mini import source_url
from orbit_builder.authoring.recipe import SCALE_METHODS, load_recipe
from orbit_dataset.cli import main
from orbit_dataset.errors import InvalidInputError, UnscaledGroundTruthError
from orbit_dataset.release.io import load_release


def _recipe(tmp_path: Path, *, methods=("factor", "none"), provenance=None, **source_extra) -> Path:
    sources = []
    for k, method in enumerate(methods):
        s = {"id": f"s{k}", "url": source_url(f"s{k}", 500 + k, (), 8, 64), "license": "CC0-1.0",
             "attribution": "synthetic", **source_extra}
        if method is not None:
            s["scale_method"] = method
        sources.append(s)
    data = {"name": "tiny", "master_seed": 3, "sources": sources,
            "clips": [{"id": f"c{k}", "source_id": f"s{k}", "start_s": 0.0, "n_frames": 6} for k in range(len(methods))]}
    if provenance is not None:
        data["provenance"] = provenance
    path = tmp_path / "recipe.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.slow
def test_unscaled_is_refused_before_any_render_then_accepted_and_recorded(tmp_path, capsys):
    path = _recipe(tmp_path, provenance={"annotation": {"tool": "orbit annotate", "mapper": "incremental"}})
    cache, out = tmp_path / "cache", tmp_path / "rel"
    args = ["release", "author", "--recipe", str(path), "--out", str(out), "--cache", str(cache), "--no-progress"]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "['s1']" in err and 'scale_method "none"' in err and "--accept-unscaled" in err
    assert not out.exists() and not cache.exists()  # refused before anything was rendered
    with pytest.raises(UnscaledGroundTruthError):
        load_recipe(path).author(out=out, cache_dir=cache)
    assert main(args + ["--accept-unscaled"]) == 0
    prov = json.loads((out / "release.json").read_text())["provenance"]
    assert prov["annotation"] == {"tool": "orbit annotate", "mapper": "incremental"}  # the recipe's, merged
    assert prov["source_scale"] == {"s0": {"method": "factor", "factor": 1.0}, "s1": {"method": "none", "factor": 1.0}}
    assert prov["unscaled_ground_truth"] == ["s1"]
    assert prov["recipe"] == "recipe.json" and prov["tool"] == "orbit_builder.authoring.author"
    assert load_release(out).provenance == prov  # and it reads back


def test_scaled_recipe_needs_no_flag(tmp_path):
    recipe = load_recipe(_recipe(tmp_path, methods=("camera-height", "depth")))
    assert recipe.unscaled_sources() == [] and recipe.scale_methods == {"s0": "camera-height", "s1": "depth"}
    assert load_recipe(_recipe(tmp_path, methods=(None,))).scale_methods == {}  # optional key


@pytest.mark.parametrize("kwargs, match", [
    (dict(methods=("metric",)), "scale_method 'metric'"),
    (dict(methods=("none",), scale_factor=2.5), "scale_factor 2.5"),
    (dict(provenance=["not", "a", "dict"]), "'provenance' must be a JSON object"),
    (dict(provenance={"master_seed": 1, "ok": 2}), "may not set \\['master_seed'\\]"),
    (dict(provenance={"source_scale": {}}), "may not set \\['source_scale'\\]"),
])
def test_bad_keys_are_refused(tmp_path, kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        load_recipe(_recipe(tmp_path, **kwargs))


def test_scale_methods_are_the_documented_ones():
    doc = (Path(__file__).resolve().parents[3] / "docs" / "release-format.md").read_text(encoding="utf-8")
    assert SCALE_METHODS == ("none", "factor", "camera-height", "depth")
    assert all(f'"{m}"' in doc for m in SCALE_METHODS) and "--accept-unscaled" in doc
