"""Release authoring applies the full-sphere rule annotate applies (orbit_dataset.media.full_sphere) to every
non-synthetic source before anything is rendered: a VR180 half or top-bottom stereo video is refused with
what was seen, a recipe's "projection": "equirectangular" declares it instead (the override), and the
decision is recorded in the release's provenance."""

from __future__ import annotations

import json

import numpy as np
import pytest

from orbit_builder.authoring.author import author_release
from orbit_builder.authoring.fingerprints import full_sphere_decision
from orbit_builder.authoring.plan import ClipRequest, SourceInput
from orbit_builder.authoring.recipe import load_recipe
from orbit_dataset.errors import InvalidInputError, NotFullSphereError
from orbit_dataset.media.full_sphere import video_projection
from orbit_dataset.release.io import load_release
from tests.support.storage_media import encode, not_full_sphere, smooth_panorama

FPS, N = 10, 8


@pytest.fixture(scope="module")
def videos(tmp_path_factory):
    d = tmp_path_factory.mktemp("sphere")
    pano = smooth_panorama(512)
    turned = [np.roll(pano, 3 * i, axis=1) for i in range(N)]  # the camera turns 2 deg per frame
    cut = [not_full_sphere(p) for p in turned]  # what a VR180 / stereo camera stores of each
    return {"sphere": encode(d / "sphere.mp4", turned, fps=FPS),
            "vr180": encode(d / "vr180.mp4", [c["vr180"] for c in cut], fps=FPS),
            "top-bottom": encode(d / "tb.mp4", [c["top-bottom"] for c in cut], fps=FPS)}


def _source(video, sid="s0", **kw) -> SourceInput:
    world = np.repeat(np.eye(4)[None], N, axis=0)
    world[:, 0, 3] = 0.05 * np.arange(N)
    return SourceInput(id=sid, url=f"https://example.invalid/{sid}.mp4", license="CC-BY-4.0", attribution="test",
                       timestamps=np.arange(N) / FPS, world_from_rig=world, video=video, **kw)


def _clip(sid="s0") -> ClipRequest:
    return ClipRequest(id=f"{sid}-c0", source_id=sid, start_s=0.0, n_frames=4, frame_format="4:3-landscape",
                       mode="original", noise="none", hfov_deg=60.0)


def test_a_whole_sphere_is_tested_authored_and_its_decision_recorded(videos, tmp_path):
    rel = author_release("sphere", [_source(videos["sphere"])], [_clip()], master_seed=1, out=tmp_path / "rel",
                         cache_dir=tmp_path / "cache")
    got = rel.provenance["full_sphere"]["s0"]
    assert got["status"] == "full-sphere" and got["method"] == "frames" and got["measures"] is not None
    # the rule's own decision on the GT's time range, and it reads back from release.json
    assert got == json.loads(json.dumps(video_projection(videos["sphere"], start=0.0, end=(N - 1) / FPS).to_dict()))
    assert load_release(tmp_path / "rel").provenance["full_sphere"] == rel.provenance["full_sphere"]
    assert rel.sources["s0"].projection == "equirectangular"


@pytest.mark.parametrize("kind, seen", [("vr180", "left and right edges"), ("top-bottom", "top-bottom stereo")])
def test_what_is_not_a_whole_sphere_is_refused_before_any_render(videos, tmp_path, kind, seen):
    with pytest.raises(NotFullSphereError, match=f"source 's0'.*{seen}.*--projection equirectangular") as exc:
        author_release("bad", [_source(videos[kind])], [_clip()], master_seed=1, out=tmp_path / "rel",
                       workdir=tmp_path / "work", cache_dir=tmp_path / "cache")
    assert exc.value.defects  # what was seen, as data
    assert not (tmp_path / "rel").exists() and not (tmp_path / "work" / "renders").exists()


def test_a_declared_projection_is_the_override(videos, tmp_path):
    src = _source(videos["vr180"], projection="equirectangular")
    assert full_sphere_decision(src, videos["vr180"]).method == "override"
    rel = author_release("declared", [src], [_clip()], master_seed=1, cache_dir=tmp_path / "cache")
    assert rel.provenance["full_sphere"]["s0"]["method"] == "override"
    assert len(rel.clips[0].frame_fingerprints) == 4  # it was rendered


def test_a_recipe_projection_field_declares_it(videos, tmp_path):
    traj = tmp_path / "gt.tum"
    src = _source(videos["top-bottom"])
    rows = [f"{t:.6f} {w[0, 3]} {w[1, 3]} {w[2, 3]} 0 0 0 1" for t, w in zip(src.timestamps, src.world_from_rig)]
    traj.write_text("\n".join(rows) + "\n")
    base = {"id": "s0", "url": "https://example.invalid/s0.mp4", "license": "CC-BY-4.0", "attribution": "test",
            "trajectory": "gt.tum", "trajectory_format": "tum", "video": str(videos["top-bottom"])}
    clip = {"id": "s0-c0", "source_id": "s0", "start_s": 0.0, "n_frames": 4, "frame_format": "4:3-landscape",
            "mode": "original", "noise": "none", "hfov_deg": 60.0}

    def recipe(**extra):
        path = tmp_path / "recipe.json"
        path.write_text(json.dumps({"name": "r", "master_seed": 2, "sources": [{**base, **extra}], "clips": [clip]}))
        return load_recipe(path)

    with pytest.raises(NotFullSphereError, match="top-bottom stereo"):
        recipe().author(cache_dir=tmp_path / "cache")
    rel = recipe(projection="equirectangular").author(cache_dir=tmp_path / "cache")
    assert rel.provenance["full_sphere"]["s0"]["method"] == "override"
    with pytest.raises(InvalidInputError, match="projection 'cubemap'"):
        recipe(projection="cubemap")


def test_synthetic_sources_are_not_tested():
    from orbit_builder.authoring.mini import mini_recipe

    src = mini_recipe(source_frames=8, height=64).sources[0]
    assert src.projection is None and full_sphere_decision(src, None) is None
