"""orbit_builder.authoring.author and orbit_builder.authoring.mini: seeds, specs, fingerprints by rendering, determinism, mini."""

from __future__ import annotations

import json

import numpy as np
import pytest

from orbit_builder.authoring.author import author_release, derive_release
from orbit_builder.authoring.mini import CLIPS, MASTER_SEED, SOURCES, mini_recipe
from orbit_builder.authoring.plan import (
    ClipRequest,
    SourceInput,
    choose_base_face,
    draw_hfov,
    draw_seed,
    plan_clip,
)
from orbit_builder.authoring.recipe import load_recipe
from orbit_dataset.errors import InvalidInputError, ReleaseError, UnknownTagError
from orbit_dataset.media.fingerprint import (
    FINGERPRINT_MATCH_BITS,
    fingerprint_distances,
    frame_fingerprint,
    verifiable_fraction,
)
from orbit_dataset.release.io import load_release, release_summary, write_release
from orbit_dataset.release.schema import CHALLENGE_TAGS
from orbit_dataset.synthetic import trajectory
from orbit_dataset.synthetic.spec import parse_synthetic_url
from orbit_dataset.synthetic.world import render_frame
from orbit_dataset.views.motion import MODES
from orbit_dataset.views.sampler import FRAME_FORMATS, NOISE_LEVELS_DEG, sample_clip_spec

#: How closely regenerated ground truth matches the shipped copy (metres; rotation entries).
GT_ATOL = 1e-12

FILES = ("sources.parquet", "clips.parquet", "release.json", "SUMMARY.md")
SMALL = dict(source_frames=24, height=128)  # the mini recipe, shrunk: 6 sources x 24 frames at 256 x 128


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The shrunk mini recipe authored once: (release, folder, cache)."""
    root = tmp_path_factory.mktemp("author")
    rel = mini_recipe(**SMALL).author(out=root / "a", cache_dir=root / "cache-a")
    return rel, root / "a", root / "cache-a"


# ----------------------------------------------------------------------------- seeds and specs


def test_seeds_are_keyed_by_master_seed_and_clip_id():
    a = draw_seed(7, "clip-a")
    assert a == draw_seed(7, "clip-a") and 0 <= a < 2**63
    assert a != draw_seed(8, "clip-a") and a != draw_seed(7, "clip-b")
    assert draw_seed(7, "clip-a") == 7595192158407566282  # pinned: a drift would re-seed every release


def test_base_face_follows_cross_validation():
    assert choose_base_face(1, "c") == "front"
    assert choose_base_face(1, "c", ["left"]) == "left"
    picks = {choose_base_face(1, f"c{k}", ["right", "back"]) for k in range(40)}
    assert picks == {"right", "back"}
    assert choose_base_face(1, "c5", ["back", "right"]) == choose_base_face(1, "c5", ["right", "back"])
    with pytest.raises(InvalidInputError, match="cube faces"):
        ClipRequest("c", "s", n_frames=10, failed_faces=("top",))


def test_hfov_range():
    values = [draw_hfov(s, (60.0, 90.0)) for s in range(50)]
    assert min(values) >= 60 and max(values) < 90 and np.std(values) > 5
    with pytest.raises(InvalidInputError):
        draw_hfov(1, (100, 50))


URL = "synthetic://plan?seed=2&w=256&h=128&fps=30&frames=60&tags=crowd"


def test_plan_matches_frames_by_timestamp():
    src = SourceInput.synthetic("plan", URL)
    t, w = trajectory(URL)
    assert src.tags == ("crowd",)
    p = plan_clip(ClipRequest("c", "plan", start_s=0.5, n_frames=10, stride=2), src, master_seed=3)
    np.testing.assert_array_equal(p.source_times, t[15:35:2])
    np.testing.assert_array_equal(p.world_from_rig, w[15:35:2])
    assert p.fps == 15.0 and p.spec.fps == p.fps and p.spec.n_frames == 10  # exactly: the GT rate is snapped
    assert p.spec.seed == draw_seed(3, "c") and p.spec.base_face == "front"
    p = plan_clip(ClipRequest("c", "plan", frame_times=(t[3], t[9], t[20]), fps=10.0, mode="orbit", noise="large",
                              frame_format="4:3-portrait", hfov_deg=44.0, seed=5, failed_faces=("back",)),
                  src, master_seed=3)
    np.testing.assert_array_equal(p.source_times, t[[3, 9, 20]])
    assert (p.spec.mode, p.spec.noise_level, p.spec.frame_format, p.spec.hfov_deg, p.spec.seed, p.spec.base_face) \
        == ("orbit", "large", "4:3-portrait", 44.0, 5, "back")
    assert p.spec == sample_clip_spec(5, 3, 10.0, base_face="back", mode="orbit", noise="large",
                                      frame_format="4:3-portrait", hfov_deg=44.0)
    with pytest.raises(InvalidInputError, match="has 60 GT frames"):
        plan_clip(ClipRequest("c", "plan", start_s=1.5, n_frames=20), src, 3)
    with pytest.raises(InvalidInputError, match="is not a GT timestamp"):
        plan_clip(ClipRequest("c", "plan", frame_times=(0.01, 0.5)), src, 3)


def test_gt_rates_are_snapped_to_nominal_rates():
    """1 / median step of float timestamps i / 30 is 30.000000000000107: it is stored as 30, and an
    NTSC rate as 30000 / 1001; a rate that is no simple fraction stays as measured."""
    from orbit_builder.authoring.plan import snap_rate

    assert 1.0 / float(np.median(np.diff(np.arange(300) / 30))) != 30.0
    assert snap_rate(1.0 / float(np.median(np.diff(np.arange(300) / 30)))) == 30.0
    assert snap_rate(1.0 / float(np.median(np.diff(np.arange(300) * 1001 / 30000)))) == 30000 / 1001
    assert snap_rate(29.97) == 29.97 and snap_rate(12.3456789) == 12.3456789


def test_author_rejects_bad_requests(tmp_path):
    src = SourceInput.synthetic("plan", URL)
    with pytest.raises(InvalidInputError, match="not among the sources"):
        author_release("r", [src], [ClipRequest("c", "nope", n_frames=5)], master_seed=1, workdir=tmp_path)
    with pytest.raises(InvalidInputError, match="two clip requests"):
        author_release("r", [src], [ClipRequest("c", "plan", n_frames=5)] * 2, master_seed=1, workdir=tmp_path)
    with pytest.raises(UnknownTagError, match="'night'"):  # the assembled release is validated
        author_release("r", [src], [ClipRequest("c", "plan", n_frames=4, tags=("night",))], master_seed=1,
                       cache_dir=tmp_path / "cache")


def test_progress_bars_are_fed(tmp_path):
    bars = []

    class Bar:
        def __init__(self, total, desc, unit):
            self.total, self.desc, self.unit, self.n, self.closed = total, desc, unit, 0, False
            bars.append(self)

        def update(self, n):
            self.n += n

        def close(self):
            self.closed = True

    src = SourceInput.synthetic("plan", URL)
    rel = author_release("r", [src], [ClipRequest("c", "plan", n_frames=6), ClipRequest("d", "plan", n_frames=4)],
                         master_seed=1, cache_dir=tmp_path / "cache", progress=Bar)
    assert rel.n_frames == 10
    assert [(b.desc, b.unit, b.total, b.n, b.closed) for b in bars] == [
        ("sources", "source", 1, 1, True), ("render plan", "frame", 10, 10, True)]


# ----------------------------------------------------------------------------- authoring


def test_small_mini_covers_everything(small):
    rel, folder, _ = small
    assert load_release(folder).fingerprint() == rel.fingerprint()
    s = release_summary(rel)
    assert s["sources"] == len(SOURCES) and s["clips"] == len(CLIPS)
    assert all(s["per_tag"][t] > 0 for t in CHALLENGE_TAGS)
    assert all(s["per_mode"][m] > 0 for m in MODES)
    assert all(s["per_noise"][n] > 0 for n in NOISE_LEVELS_DEG)
    assert all(s["per_format"][f] > 0 for f in FRAME_FORMATS)
    assert rel.provenance["master_seed"] == MASTER_SEED and rel.provenance["tool"] == "orbit_builder.authoring.author"
    assert {c.base_face for c in rel.clips} >= {"front", "left", "back"}


def test_clip_fingerprints_match_an_independent_render(small):
    """Each stored fingerprint matches the same clip rendered again, losslessly (FFV1), and decoded."""
    from orbit_builder.render.pipeline import ClipJob, render_source
    from orbit_builder.sources.fetch import fetch_source
    from orbit_dataset.media.video import VideoReader

    rel, folder, cache = small
    for clip in rel.clips[:4]:
        video = fetch_source(rel.sources[clip.source_id], cache)  # also verifies the source fingerprints
        out = folder.parent / f"check-{clip.id}.mkv"
        render_source(video, [ClipJob(out, clip.K, clip.width, clip.height, clip.source_times, clip.rig_from_view(),
                                      fps=clip.fps, lossless=True)])
        with VideoReader(out) as r:
            prints = [frame_fingerprint(f.data) for f in r.frames()]
        d = fingerprint_distances(clip.frame_fingerprints, prints)
        assert d.max() <= FINGERPRINT_MATCH_BITS, (clip.id, d)
        # ... and a render of another clip's view does not (judged on frames that can be verified).
        other = next(c for c in rel.clips[::-1] if c.source_id != clip.source_id
                     and verifiable_fraction(c.frame_fingerprints) == 1.0)
        n = min(other.n_frames, clip.n_frames)
        assert np.median(fingerprint_distances(other.frame_fingerprints[:n], prints[:n])) > FINGERPRINT_MATCH_BITS


def test_source_fingerprints_match_the_world(small):
    rel, _, _ = small
    for src in rel.sources.values():
        spec = parse_synthetic_url(src.url)
        assert len(src.fingerprints) == 5 and src.fingerprint_times[0] == 0.0
        for t, fp in zip(src.fingerprint_times, src.fingerprints):
            direct = frame_fingerprint(render_frame(spec, int(round(t * spec.fps))))
            assert fingerprint_distances([fp], [direct])[0] <= FINGERPRINT_MATCH_BITS


def test_authoring_is_deterministic(small, tmp_path):
    """Regenerated from scratch (fresh source cache), the release is byte-identical."""
    _, first, _ = small
    again = mini_recipe(**SMALL).author(out=tmp_path / "b", cache_dir=tmp_path / "cache-b")
    for name in FILES:
        assert (first / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    assert again.fingerprint() == load_release(first).fingerprint()


def test_derive_a_variant(small, tmp_path):
    rel, _, cache = small
    var = derive_release(rel, master_seed=99, hfov_range=(60.0, 70.0), force={"noise": "none"}, cache_dir=cache,
                         out=tmp_path / "var")
    assert var.name == f"{rel.name}-seed99" and len(var.clips) == len(rel.clips)
    assert var.provenance["derived_from"]["content_fingerprint"] == rel.fingerprint()
    for a, b in zip(rel.clips, var.clips):
        assert a.id == b.id and a.tags == b.tags and a.base_face == b.base_face
        np.testing.assert_array_equal(a.source_times, b.source_times)
        np.testing.assert_array_equal(a.world_from_rig, b.world_from_rig)
        assert b.seed == draw_seed(99, b.id) != a.seed
        assert 60.0 <= b.hfov_deg < 70.0 and b.noise == "none"
    assert load_release(tmp_path / "var").fingerprint() == var.fingerprint()


def test_recipe_json(tmp_path):
    from orbit_dataset.trajectories.container import Trajectory
    from orbit_dataset.trajectories.files import write_tum

    t, w = trajectory(URL)
    write_tum(tmp_path / "gt.txt", Trajectory(t, w))
    recipe = {"name": "from-json", "master_seed": 5, "hfov_range": [40, 50],
              "sources": [{"id": "street", "url": "https://example.org/street.mp4", "license": "CC-BY-4.0",
                           "attribution": "someone", "trajectory": "gt.txt", "tags": ["crowd"],
                           "video": "street.mp4"},
                          {"id": "synth", "url": URL, "license": "CC0-1.0", "attribution": "orbit"}],
              "clips": [{"id": "a", "source_id": "street", "start_s": 0.2, "n_frames": 12,
                         "failed_faces": ["left"], "mode": "scan"},
                        {"id": "b", "source_id": "synth", "n_frames": 8}]}
    (tmp_path / "r.json").write_text(json.dumps(recipe))
    r = load_recipe(tmp_path / "r.json")
    assert r.name == "from-json" and r.hfov_range == (40, 50) and r.clips[0].failed_faces == ("left",)
    np.testing.assert_allclose(r.sources[0].world_from_rig, w, atol=1e-9)  # TUM keeps ~9 digits
    assert r.sources[0].video == tmp_path / "street.mp4" and r.sources[1].tags == ("crowd",)
    recipe["clips"][0]["colour"] = "red"
    (tmp_path / "r.json").write_text(json.dumps(recipe))
    with pytest.raises(InvalidInputError, match=r"unknown keys \['colour'\]"):
        load_recipe(tmp_path / "r.json")


# ----------------------------------------------------------------------------- the shipped mini


def test_shipped_mini_is_valid_and_covers_everything():
    from orbit_builder.authoring.mini import SHIPPED

    rel = load_release("mini", verify_trajectories=True)
    assert rel.name == "mini" and 6 <= len(rel.sources) <= 8 and 8 <= len(rel.clips) <= 16
    assert all(150 <= c.n_frames <= 300 for c in rel.clips)
    s = release_summary(rel)
    for key, names in (("per_tag", CHALLENGE_TAGS), ("per_mode", MODES), ("per_noise", NOISE_LEVELS_DEG),
                       ("per_format", FRAME_FORMATS)):
        assert all(s[key][n] > 0 for n in names), (key, s[key])
    assert all(src.url.startswith("synthetic://") for src in rel.sources.values())
    assert all(c.world_from_rig.dtype == np.float64 for c in rel.clips)
    size = sum(p.stat().st_size for p in SHIPPED.iterdir())
    assert size < 400_000, size


def test_shipped_mini_has_each_challenge_alone_at_a_severity():
    """mini 2.0 (issue 26): each tag alone on its own source, its severity in the URL; at most two
    combined sources; the clip ids outside checks use are kept."""
    rel = load_release("mini")
    specs = [parse_synthetic_url(src.url) for src in rel.sources.values()]
    alone = {spec.tags[0]: spec for spec in specs if len(spec.tags) == 1}
    assert set(alone) == set(CHALLENGE_TAGS)
    assert sum(len(spec.tags) > 1 for spec in specs) <= 2
    for tag, spec in alone.items():
        field = {"ego": "ego_share", "speed": "speed_mps"}.get(tag, f"{tag}_severity")
        assert getattr(spec, field) is not None and f"&{tag}=" in spec.to_url(), tag
    assert {"snowfield-orbit", "drive-orbit"} <= {c.id for c in rel.clips}
    assert 900 <= sum(spec.n_frames for spec in specs) <= 1600  # about mini 1.0.2's 1200 source frames (build time)


def test_shipped_mini_equals_its_recipe():
    """Everything but the rendered fingerprints, re-derived from the recipe without rendering."""
    rel = load_release("mini")
    recipe = mini_recipe()
    assert rel.provenance["master_seed"] == recipe.master_seed and rel.description == recipe.description
    sources = {s.id: s for s in recipe.sources}
    assert list(rel.sources) == list(sources)
    for req, clip in zip(recipe.clips, rel.clips, strict=True):
        plan = plan_clip(req, sources[req.source_id], recipe.master_seed)
        assert clip.id == req.id and clip.rotation == json.loads(json.dumps(plan.spec.to_dict()))
        assert clip.fps == plan.fps == 30.0
        assert clip.trajectory_hash == plan.trajectory.hash and clip.tags == plan.tags
        np.testing.assert_array_equal(clip.source_times, plan.source_times)
        # The promise is metres/rotation entries to 1e-12, not bits: NumPy's vectorised trig may round
        # the last bit differently on another CPU (docs/conventions.md, what is bit-identical).
        np.testing.assert_allclose(clip.world_from_rig, plan.world_from_rig, rtol=0, atol=GT_ATOL)
    for sid, src in rel.sources.items():
        assert src.url == sources[sid].url


@pytest.mark.slow
def test_regenerated_mini_matches_the_shipped_one(tmp_path):
    """The full recipe (about 2 minutes): identical metadata; fingerprints within the match threshold
    (bytes are identical on the machine that wrote it; another CPU may round a pixel differently)."""
    shipped = load_release("mini")
    again = mini_recipe().author(out=tmp_path / "mini", cache_dir=tmp_path / "cache")
    assert [c.id for c in again.clips] == [c.id for c in shipped.clips]
    for a, b in zip(shipped.clips, again.clips):
        assert a.rotation == b.rotation and a.trajectory_hash == b.trajectory_hash
        d = fingerprint_distances(a.frame_fingerprints, b.frame_fingerprints)
        assert np.mean(d <= FINGERPRINT_MATCH_BITS) == 1.0, (a.id, d.max())
    for sid, src in shipped.sources.items():
        d = fingerprint_distances(src.fingerprints, again.sources[sid].fingerprints)
        assert d.max() <= FINGERPRINT_MATCH_BITS


def test_write_release_of_authored_release_round_trips(small, tmp_path):
    rel, _, _ = small
    write_release(rel, tmp_path / "copy")
    assert load_release(tmp_path / "copy").fingerprint() == rel.fingerprint()
    with pytest.raises(ReleaseError):
        load_release(tmp_path / "copy" / "SUMMARY.md")
