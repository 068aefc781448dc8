"""The synthetic 360° world's specification and its ``synthetic://`` URL form.

A :class:`SyntheticWorldSpec` fixes every parameter of one synthetic source: the
seed (which fixes the scene layout, textures, trajectory and sensor noise), the
equirectangular frame size, the frame rate, the number of frames, the challenge
tags and optional overrides of the tag-derived physical parameters. Two equal
specs render byte-identical frames on the same machine.

URL form (canonical order, ``to_url`` writes exactly this)::
    synthetic://<name>?seed=<int>&w=<int>&h=<int>&fps=<num>&frames=<int>&tags=<tags>[&<tag>=<severity>...][&<key>=<value>...]

* ``<name>``: a label, 1-64 characters from ``[A-Za-z0-9._-]``; it does not
  change the scene (the seed does).
* ``seed``: integer in [0, 2**63); ``w``/``h``: frame size in pixels with
  ``w == 2 * h`` and ``h >= 32`` (releases use at least 1024x512); ``fps``: frames
  per second, (0, 240]; ``frames``: number of frames, [1, 100000].
* ``tags``: comma-separated challenge tags from :data:`CHALLENGE_TAGS`, written
  sorted; ``none`` (or an empty value) for the plain scene.
* optional severities, written only when set, in this order: ``crowd``, ``ego``,
  ``fluid``, ``light``, ``texture``, each in [0, 1] (``ego``: the share of the
  360° view the car covers, in [0.05, 0.32]); each needs its tag in ``tags``.
  Unset, a tag keeps its original (``legacy``) physics, so URLs written before
  severities existed render the same bytes. The ``speed`` challenge's severity
  is its speed in m/s, the ``speed`` override below. What each level does
  physically: :data:`SEVERITY_DOC` and docs/synthetic-world.md.
* optional overrides, written only when set, in this order: ``speed`` (m/s),
  ``cam_h`` (camera height above the ground, m), ``people`` (number of walking
  pedestrians), ``wobble`` (handheld rotation wobble amplitude, degrees),
  ``gain`` (exposure gain, 1 = normal), ``noise`` (sensor noise standard
  deviation, fraction of full scale). Unset, each follows from the tags
  (:meth:`SyntheticWorldSpec.resolved`).

Integers are written in decimal, floats with Python's shortest round-trip
``repr`` (an integral float as an integer, ``30`` for 30.0), so
``parse_synthetic_url(spec.to_url()) == spec`` for every valid spec and
``parse_synthetic_url(url).to_url() == url`` for every canonical URL.

World frame of the synthetic scenes: the rig frame at rest (x right, y down,
z forward, as :mod:`orbit_dataset.conventions` declares for cameras), so gravity
is +y, the ground is the plane y = 0 and heights above it are negative y;
poses are ``world_from_rig`` in metres.
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, fields
from urllib.parse import unquote

import numpy as np

from orbit_dataset.errors import SyntheticURLError

#: Challenge tags a synthetic world can simulate (each for real; see docs/synthetic-world.md).
CHALLENGE_TAGS = ("crowd", "ego", "fluid", "light", "speed", "texture")

#: URL scheme of synthetic sources.
SCHEME = "synthetic"

_NAME_RE = re.compile(r"^[A-Za-z0-9._-]{1,64}$")

#: Required URL keys, in canonical order, and the spec field each one sets.
_REQUIRED_KEYS = (("seed", "seed"), ("w", "width"), ("h", "height"), ("fps", "fps"), ("frames", "n_frames"))
#: Optional override keys, in canonical order: (URL key, spec field, type, (lo, hi)).
_OVERRIDE_KEYS = (
    ("speed", "speed_mps", float, (0.0, 60.0)),
    ("cam_h", "camera_height_m", float, (0.3, 20.0)),
    ("people", "n_pedestrians", int, (0, 200)),
    ("wobble", "wobble_deg", float, (0.0, 30.0)),
    ("gain", "light_gain", float, (0.01, 4.0)),
    ("noise", "noise_sigma", float, (0.0, 0.5)),
)

#: Severity keys, in canonical order: (URL key = tag, spec field, (lo, hi)). ``speed``'s severity is
#: the ``speed`` override (m/s).
_SEVERITY_KEYS = (
    ("crowd", "crowd_severity", (0.0, 1.0)),
    ("ego", "ego_share", (0.05, 0.32)),
    ("fluid", "fluid_severity", (0.0, 1.0)),
    ("light", "light_severity", (0.0, 1.0)),
    ("texture", "texture_severity", (0.0, 1.0)),
)

#: What each severity level does physically (the laws :meth:`SyntheticWorldSpec.resolved` applies).
SEVERITY_DOC = {
    "crowd": "pedestrian density 0.6 s people per m^2 of the two walkways (0.9-4 m either side of the "
             "camera path), walking at (0.6-1.2) (1 + s) m/s",
    "ego": "the car body covers this share of the full 360° view (solid angle), the body scaled about the "
           "ground point below the camera",
    "fluid": "water from 2 m left of the centreline out to a far bank 4 + 40 s m further (plus 0-12 m), "
             "ripples drifting 2 s times as fast as the legacy water's 1-2 m/s (still water at 0)",
    "light": "exposure gain 1 - 0.88 s away from the street lamps, contrast 1 - 0.4 s, sensor noise "
             "0.04 s of full scale; lamps every 20 m (alternating sides, 5 m up) light pools (70% of full exposure below a lamp, "
             "26% 8 m from it, 8% at 12 m)",
    "texture": "snow ground and overcast sky (as legacy), buildings on both sides whose facades and props "
               "keep 1 - 0.97 s of their texture contrast",
    "speed": "the rig's mean speed in m/s (the speed override; 12 m/s when unset)",
}

MAX_SEED = 2**63
MIN_HEIGHT = 32
MAX_FPS = 240.0
MAX_FRAMES = 100_000


@dataclass(frozen=True)
class ResolvedParams:
    """The physical parameters a spec stands for once tags and overrides are applied."""

    speed_mps: float
    camera_height_m: float
    n_pedestrians: int
    wobble_deg: float
    light_gain: float
    noise_sigma: float
    contrast: float
    #: Severities (None: the tag's legacy physics or the tag is absent).
    crowd_severity: float | None = None
    ego_share: float | None = None
    fluid_severity: float | None = None
    light_severity: float | None = None
    texture_severity: float | None = None


@dataclass(frozen=True)
class SyntheticWorldSpec:
    """Every parameter of one synthetic 360° source (frozen, hashable).

    Attributes:
        name: label of the source (does not affect the scene).
        seed: integer in [0, 2**63) fixing scene, textures, trajectory and noise.
        width, height: equirectangular frame size in pixels, ``width == 2 * height``.
        fps: frames per second; frame ``i`` is at ``i / fps`` seconds.
        n_frames: number of frames.
        tags: challenge tags, a sorted tuple of unique names from :data:`CHALLENGE_TAGS`
            (any iterable is accepted and normalised).
        crowd_severity, ego_share, fluid_severity, light_severity, texture_severity: severities
            (URL keys ``crowd``, ``ego``, ``fluid``, ``light``, ``texture``); ``None`` keeps the
            tag's legacy physics. Each needs its tag in ``tags``.
        speed_mps, camera_height_m, n_pedestrians, wobble_deg, light_gain, noise_sigma:
            overrides; ``None`` means "derived from the tags" (see :meth:`resolved`).

    Conventions: poses are ``world_from_rig`` 4x4 in metres, rig axes x right,
    y down, z forward (:mod:`orbit_dataset.conventions`).
    """

    name: str = "street"
    seed: int = 0
    width: int = 1024
    height: int = 512
    fps: float = 30.0
    n_frames: int = 300
    tags: tuple[str, ...] = ()
    crowd_severity: float | None = None
    ego_share: float | None = None
    fluid_severity: float | None = None
    light_severity: float | None = None
    texture_severity: float | None = None
    speed_mps: float | None = None
    camera_height_m: float | None = None
    n_pedestrians: int | None = None
    wobble_deg: float | None = None
    light_gain: float | None = None
    noise_sigma: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME_RE.match(self.name):
            raise SyntheticURLError(
                f"synthetic world name must be 1-64 characters from [A-Za-z0-9._-]; got {self.name!r}"
            )
        seed = _as_int(self.seed, "seed")
        if not 0 <= seed < MAX_SEED:
            raise SyntheticURLError(f"seed must be an integer in [0, 2**63); got {self.seed!r}")
        width, height = _as_int(self.width, "width"), _as_int(self.height, "height")
        if height < MIN_HEIGHT or width != 2 * height:
            raise SyntheticURLError(
                f"frame size must be W x H with W == 2 * H and H >= {MIN_HEIGHT}; got {self.width}x{self.height} "
                "(releases use 1024x512 or larger)"
            )
        fps = _as_float(self.fps, "fps")
        if not 0.0 < fps <= MAX_FPS:
            raise SyntheticURLError(f"fps must lie in (0, {MAX_FPS:g}]; got {self.fps!r}")
        n_frames = _as_int(self.n_frames, "n_frames")
        if not 1 <= n_frames <= MAX_FRAMES:
            raise SyntheticURLError(f"n_frames must lie in [1, {MAX_FRAMES}]; got {self.n_frames!r}")
        tags = self.tags
        if isinstance(tags, str):
            tags = [t for t in tags.split(",") if t]
        tags = tuple(sorted(set(tags)))
        unknown = [t for t in tags if t not in CHALLENGE_TAGS]
        if unknown:
            raise SyntheticURLError(
                f"unknown challenge tag(s) {unknown}; choose from {list(CHALLENGE_TAGS)}"
            )
        object.__setattr__(self, "seed", seed)
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "height", height)
        object.__setattr__(self, "fps", fps)
        object.__setattr__(self, "n_frames", n_frames)
        object.__setattr__(self, "tags", tags)
        for key, field_name, (lo, hi) in _SEVERITY_KEYS:
            value = getattr(self, field_name)
            if value is None:
                continue
            value = _as_float(value, field_name)
            if not lo <= value <= hi:
                raise SyntheticURLError(
                    f"{field_name} (URL key {key!r}) must lie in [{lo:g}, {hi:g}]; got {value!r}"
                )
            if key not in tags:
                raise SyntheticURLError(
                    f"severity {key}={value:g} is set but tag {key!r} is not in tags {list(tags)}; add it to tags"
                )
            object.__setattr__(self, field_name, value)
        for key, field_name, typ, (lo, hi) in _OVERRIDE_KEYS:
            value = getattr(self, field_name)
            if value is None:
                continue
            value = _as_int(value, field_name) if typ is int else _as_float(value, field_name)
            if not lo <= value <= hi:
                raise SyntheticURLError(
                    f"{field_name} (URL key {key!r}) must lie in [{lo:g}, {hi:g}]; got {value!r}"
                )
            object.__setattr__(self, field_name, value)

    # ------------------------------------------------------------------ derived
    @property
    def duration_s(self) -> float:
        """Length of the clip in seconds (``n_frames / fps``)."""
        return self.n_frames / self.fps

    def has(self, tag: str) -> bool:
        """Whether challenge ``tag`` is simulated."""
        return tag in self.tags

    def resolved(self) -> ResolvedParams:
        """Physical parameters after applying tags, severities, then overrides.

        Legacy defaults (no severity set): walking at 1.4 m/s with the camera 1.6 m above the
        ground and a 3-degree handheld wobble; ``speed`` -> 12 m/s; ``ego`` (vehicle roof mount)
        -> camera 1.9 m high and a 1-degree wobble; ``crowd`` -> 40 pedestrians (else 0);
        ``light`` -> gain 0.22, contrast 0.55 and noise 0.02 (else 1, 1, 0).

        With a severity ``s`` (:data:`SEVERITY_DOC`): ``crowd`` -> pedestrian count from the
        density 0.6 s per m^2 of walkway (:func:`crowd_count`); ``light`` -> gain 1 - 0.88 s,
        contrast 1 - 0.4 s, noise 0.04 s (the street lamps are the scene's). The other
        severities act in the scene and the shader, and are carried through.
        """
        vehicle = self.has("ego")
        speed = 12.0 if self.has("speed") else 1.4
        height = 1.9 if vehicle else 1.6
        people = 40 if self.has("crowd") else 0
        wobble = 1.0 if vehicle else (2.0 if self.has("speed") else 3.0)
        dark = self.has("light")
        gain, noise, contrast = (0.22, 0.02, 0.55) if dark else (1.0, 0.0, 1.0)
        speed = speed if self.speed_mps is None else self.speed_mps
        if self.crowd_severity is not None:
            people = crowd_count(self.crowd_severity, speed * self.duration_s)
        if self.light_severity is not None:
            s = self.light_severity
            gain, noise, contrast = 1.0 - 0.88 * s, 0.04 * s, 1.0 - 0.4 * s
        return ResolvedParams(
            speed_mps=speed,
            camera_height_m=height if self.camera_height_m is None else self.camera_height_m,
            n_pedestrians=people if self.n_pedestrians is None else self.n_pedestrians,
            wobble_deg=wobble if self.wobble_deg is None else self.wobble_deg,
            light_gain=gain if self.light_gain is None else self.light_gain,
            noise_sigma=noise if self.noise_sigma is None else self.noise_sigma,
            contrast=contrast,
            crowd_severity=self.crowd_severity,
            ego_share=self.ego_share,
            fluid_severity=self.fluid_severity,
            light_severity=self.light_severity,
            texture_severity=self.texture_severity,
        )

    # ------------------------------------------------------------ serialisation
    def to_dict(self) -> dict:
        """Plain JSON-able dict of every field (tags as a list)."""
        d = asdict(self)
        d["tags"] = list(self.tags)
        return d

    @classmethod
    def from_dict(cls, data: dict) -> "SyntheticWorldSpec":
        """Inverse of :meth:`to_dict`; unknown keys raise :class:`SyntheticURLError`."""
        if not isinstance(data, dict):
            raise SyntheticURLError(f"a synthetic world spec must be a dict; got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise SyntheticURLError(f"unknown synthetic world spec key(s) {unknown}; known keys: {sorted(known)}")
        kwargs = dict(data)
        if "tags" in kwargs:
            tags = kwargs["tags"]
            kwargs["tags"] = tuple(tags) if not isinstance(tags, str) else tags
        return cls(**kwargs)

    def to_url(self) -> str:
        """Canonical ``synthetic://`` URL of this spec (see the module docstring)."""
        parts = [f"seed={self.seed}", f"w={self.width}", f"h={self.height}", f"fps={_fmt_num(self.fps)}",
                 f"frames={self.n_frames}", f"tags={','.join(self.tags) if self.tags else 'none'}"]
        for key, field_name, _ in _SEVERITY_KEYS:
            value = getattr(self, field_name)
            if value is not None:
                parts.append(f"{key}={_fmt_num(value)}")
        for key, field_name, typ, _ in _OVERRIDE_KEYS:
            value = getattr(self, field_name)
            if value is not None:
                parts.append(f"{key}={value if typ is int else _fmt_num(value)}")
        return f"{SCHEME}://{self.name}?" + "&".join(parts)


def parse_synthetic_url(url: str) -> SyntheticWorldSpec:
    """Parse a ``synthetic://<name>?...`` URL into a :class:`SyntheticWorldSpec`.

    Keys may come in any order; ``seed``, ``w``, ``h``, ``fps`` and ``frames`` are
    required, ``tags`` and the overrides optional (module docstring).

    Raises:
        SyntheticURLError: wrong scheme, bad name, a missing, duplicate, unknown or
            malformed key, or a value out of range (the message names it and the fix).
    """
    if not isinstance(url, str):
        raise SyntheticURLError(f"a synthetic URL must be a string; got {type(url).__name__}")
    prefix = f"{SCHEME}://"
    if not url.startswith(prefix):
        raise SyntheticURLError(f"a synthetic source URL must start with {prefix!r}; got {url!r}")
    rest = url[len(prefix):]
    if "#" in rest:
        raise SyntheticURLError(f"a synthetic URL takes no '#fragment'; got {url!r}")
    name, sep, query = rest.partition("?")
    if not sep or not query:
        raise SyntheticURLError(
            f"synthetic URL {url!r} has no query; write e.g. "
            f"{prefix}{name or 'street'}?seed=0&w=1024&h=512&fps=30&frames=300&tags=none"
        )
    if not _NAME_RE.match(name):
        raise SyntheticURLError(f"synthetic world name must be 1-64 characters from [A-Za-z0-9._-]; got {name!r} in {url!r}")
    values: dict[str, str] = {}
    for item in query.split("&"):
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise SyntheticURLError(f"query item {item!r} of {url!r} is not key=value")
        key, value = unquote(key), unquote(value)
        if key in values:
            raise SyntheticURLError(f"key {key!r} appears twice in {url!r}; give it once")
        values[key] = value
    allowed = ([k for k, _ in _REQUIRED_KEYS] + ["tags"] + [k for k, *_ in _SEVERITY_KEYS]
               + [k for k, *_ in _OVERRIDE_KEYS])
    unknown = [k for k in values if k not in allowed]
    if unknown:
        raise SyntheticURLError(f"unknown key(s) {unknown} in {url!r}; allowed keys: {allowed}")
    missing = [k for k, _ in _REQUIRED_KEYS if k not in values]
    if missing:
        raise SyntheticURLError(f"synthetic URL {url!r} lacks required key(s) {missing}")
    kwargs: dict = {"name": name}
    for key, field_name in _REQUIRED_KEYS:
        kwargs[field_name] = _parse_num(values[key], key, url, float if key == "fps" else int)
    tags = values.get("tags", "none")
    if tags not in ("", "none"):
        tag_list = tags.split(",")
        if any(not t for t in tag_list):
            raise SyntheticURLError(f"tags {tags!r} in {url!r} has an empty entry; separate tags with single commas")
        if len(set(tag_list)) != len(tag_list):
            raise SyntheticURLError(f"tags {tags!r} in {url!r} repeats a tag")
        kwargs["tags"] = tuple(tag_list)
    for key, field_name, _ in _SEVERITY_KEYS:
        if key in values:
            kwargs[field_name] = _parse_num(values[key], key, url, float)
    for key, field_name, typ, _ in _OVERRIDE_KEYS:
        if key in values:
            kwargs[field_name] = _parse_num(values[key], key, url, typ)
    return SyntheticWorldSpec(**kwargs)


def is_synthetic_url(url: str) -> bool:
    """Whether ``url`` uses the ``synthetic://`` scheme (it may still be malformed)."""
    return isinstance(url, str) and url.startswith(f"{SCHEME}://")


#: Walkway bands of the crowd, metres either side of the camera path, and the extra street
#: length (metres) behind and ahead of the camera's travel that people are spread over.
CROWD_LANES_M = (0.9, 4.0)
CROWD_EXTRA_M = 50.0


def crowd_count(severity: float, travel_m: float) -> int:
    """Pedestrians of a ``crowd`` severity: density ``0.6 severity`` per m^2 of the two walkways
    (:data:`CROWD_LANES_M` either side) over the camera's travel plus :data:`CROWD_EXTRA_M`, at most 200."""
    area = 2.0 * (CROWD_LANES_M[1] - CROWD_LANES_M[0]) * (travel_m + CROWD_EXTRA_M)
    return int(min(200, round(0.6 * severity * area)))


# ----------------------------------------------------------------------- helpers
def _fmt_num(x: float) -> str:
    x = float(x)
    if x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def _parse_num(text: str, key: str, url: str, typ):
    try:
        if typ is int:
            if not re.fullmatch(r"[0-9]+", text):
                raise ValueError
            return int(text)
        value = float(text)
        if not math.isfinite(value):
            raise ValueError
        return value
    except ValueError:
        kind = "a non-negative decimal integer" if typ is int else "a finite number"
        raise SyntheticURLError(f"{key}={text!r} in {url!r} must be {kind}") from None


def _as_int(value, name: str) -> int:
    if isinstance(value, (bool, np.bool_)):
        raise SyntheticURLError(f"{name} must be an integer; got {value!r}")
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)) and float(value).is_integer():
        return int(value)
    raise SyntheticURLError(f"{name} must be an integer; got {value!r}")


def _as_float(value, name: str) -> float:
    if isinstance(value, (bool, np.bool_)):
        raise SyntheticURLError(f"{name} must be a number; got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise SyntheticURLError(f"{name} must be a number; got {value!r}") from None
    if not math.isfinite(out):
        raise SyntheticURLError(f"{name} must be finite; got {value!r}")
    return out
