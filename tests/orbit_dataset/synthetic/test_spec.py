"""SyntheticWorldSpec and the synthetic:// URL form: round trips and typed errors."""

from __future__ import annotations

import pytest

from orbit_dataset.errors import InvalidInputError, OrbitError, SyntheticURLError
from orbit_dataset.synthetic.spec import (
    CHALLENGE_TAGS,
    SyntheticWorldSpec,
    is_synthetic_url,
    parse_synthetic_url,
)

CANONICAL = [
    "synthetic://street?seed=0&w=1024&h=512&fps=30&frames=300&tags=none",
    "synthetic://mini-crowd_01?seed=7&w=1024&h=512&fps=30&frames=150&tags=crowd,ego",
    "synthetic://x?seed=12345678901&w=2048&h=1024&fps=29.97&frames=1&tags=crowd,ego,fluid,light,speed,texture",
    "synthetic://a.b?seed=3&w=512&h=256&fps=60&frames=10&tags=speed&speed=9.5&cam_h=2&people=12&wobble=0.5"
    "&gain=0.3&noise=0.01",
]


@pytest.mark.parametrize("url", CANONICAL)
def test_canonical_urls_round_trip_exactly(url):
    spec = parse_synthetic_url(url)
    assert spec.to_url() == url
    assert parse_synthetic_url(spec.to_url()) == spec
    assert SyntheticWorldSpec.from_dict(spec.to_dict()) == spec


def test_spec_round_trips_with_awkward_floats_and_tag_order():
    spec = SyntheticWorldSpec(name="w", seed=2**63 - 1, fps=1 / 3, tags=["texture", "crowd", "crowd"],
                              speed_mps=0.1 + 0.2, light_gain=1e-2)
    assert spec.tags == ("crowd", "texture")
    again = parse_synthetic_url(spec.to_url())
    assert again == spec and again.fps == 1 / 3 and again.speed_mps == 0.1 + 0.2
    assert hash(again) == hash(spec)


def test_keys_in_any_order_and_defaults():
    spec = parse_synthetic_url("synthetic://s?frames=5&tags=light&fps=24&h=128&w=256&seed=1")
    assert (spec.width, spec.height, spec.fps, spec.n_frames, spec.tags) == (256, 128, 24.0, 5, ("light",))
    assert spec.to_url() == "synthetic://s?seed=1&w=256&h=128&fps=24&frames=5&tags=light"
    assert parse_synthetic_url("synthetic://s?seed=1&w=256&h=128&fps=24&frames=5").tags == ()
    assert parse_synthetic_url("synthetic://s?seed=1&w=256&h=128&fps=24&frames=5&tags=").tags == ()


def test_resolved_parameters_follow_tags_then_overrides():
    plain = SyntheticWorldSpec().resolved()
    fast = SyntheticWorldSpec(tags=("speed",)).resolved()
    assert plain.speed_mps == pytest.approx(1.4) and fast.speed_mps >= 8.0
    assert SyntheticWorldSpec(tags=("crowd",)).resolved().n_pedestrians >= 20
    dark = SyntheticWorldSpec(tags=("light",)).resolved()
    assert dark.light_gain < 0.5 and dark.noise_sigma > 0 and dark.contrast < 1
    assert SyntheticWorldSpec(tags=("speed",), speed_mps=20.0).resolved().speed_mps == 20.0
    assert set(CHALLENGE_TAGS) == {"crowd", "fluid", "texture", "light", "speed", "ego"}


@pytest.mark.parametrize(
    "url, fragment",
    [
        ("http://street?seed=0&w=1024&h=512&fps=30&frames=3", "must start with 'synthetic://'"),
        ("synthetic://street", "has no query"),
        ("synthetic://bad name?seed=0&w=1024&h=512&fps=30&frames=3", "name"),
        ("synthetic://s?seed=0&w=1024&h=512&fps=30", "lacks required key(s) ['frames']"),
        ("synthetic://s?seed=0&w=1024&h=512&fps=30&frames=3&colour=red", "unknown key(s) ['colour']"),
        ("synthetic://s?seed=0&seed=1&w=1024&h=512&fps=30&frames=3", "appears twice"),
        ("synthetic://s?seed=-1&w=1024&h=512&fps=30&frames=3", "seed='-1'"),
        ("synthetic://s?seed=0&w=1024&h=500&fps=30&frames=3", "W == 2 * H"),
        ("synthetic://s?seed=0&w=1024&h=512&fps=nan&frames=3", "fps='nan'"),
        ("synthetic://s?seed=0&w=1024&h=512&fps=0&frames=3", "fps must lie in"),
        ("synthetic://s?seed=0&w=1024&h=512&fps=30&frames=0", "n_frames must lie in"),
        ("synthetic://s?seed=0&w=1024&h=512&fps=30&frames=3&tags=rain", "unknown challenge tag(s) ['rain']"),
        ("synthetic://s?seed=0&w=1024&h=512&fps=30&frames=3&tags=crowd,,ego", "empty entry"),
        ("synthetic://s?seed=0&w=1024&h=512&fps=30&frames=3&tags=ego,ego", "repeats a tag"),
        ("synthetic://s?seed=0&w=1024&h=512&fps=30&frames=3&speed=100", "speed_mps (URL key 'speed')"),
        ("synthetic://s?seed=0&w=1024&h=512&fps=30&frames=3&people=1.5", "people='1.5'"),
        ("synthetic://s?seed=0&w=1024&h=512&fps=30&frames=3&x", "is not key=value"),
        ("synthetic://s?seed=0&w=1024&h=512&fps=30&frames=3#frag", "fragment"),
    ],
)
def test_bad_urls_raise_typed_errors_naming_the_problem(url, fragment):
    with pytest.raises(SyntheticURLError) as info:
        parse_synthetic_url(url)
    assert fragment in str(info.value)
    assert isinstance(info.value, (OrbitError, ValueError, InvalidInputError))


def test_bad_spec_fields_raise():
    with pytest.raises(SyntheticURLError, match="must be an integer"):
        SyntheticWorldSpec(seed=1.5)
    with pytest.raises(SyntheticURLError, match="must be an integer"):
        SyntheticWorldSpec(width=True, height=1)
    with pytest.raises(SyntheticURLError, match="unknown synthetic world spec key"):
        SyntheticWorldSpec.from_dict({"seed": 1, "colour": "red"})
    with pytest.raises(SyntheticURLError, match="must be a string"):
        parse_synthetic_url(42)
    assert is_synthetic_url("synthetic://x?") and not is_synthetic_url("https://youtu.be/x")
