"""Per-mode motion of a seeded view trajectory: the motion spec of each mode
(its parameters, JSON round trip and per-frame (yaw, pitch, roll) offsets of
``L_i``) and :func:`sample_motion`, which draws them from stream
``motion/<mode>`` (part of :mod:`orbit_dataset.views.sampler`, which composes them
with the base view and the handheld noise).

Choices where the paper is open (SAMPLER_VERSION 1; ``docs/rotation-synthesis.md``;
T = (n_frames - 1) / fps). *cinematic*: one
70/30 draw picks the pitch range of start and end; smoothstep 3s^2 - 2s^3 over
the clip. *scan*: axis yaw/pitch 50/50, ``dir * A * sin(2 pi f t)``, dir = +-1
(starts at the base, mid-sweep). *waypoints*: a start knot at the base, then
3 + k waypoints, k uniform in {0..floor(T / 10 s)}, evenly spaced in time up to T;
pitch range drawn per waypoint; yaw unwrapped so each leg takes the shorter pan;
monotone (PCHIP) cubic Hermite with zero end velocity: C1, no overshoot. *roll*:
U(60, 360) deg, direction +-1, smoothstep over a window of U(0.5, 1) T starting
at U(0, 1) of the remaining time. *orbit*: U(20, 60) deg/s, direction +-1,
constant from the first frame.

Any change to the draws here changes trajectories: bump
:data:`orbit_dataset.views.sampler.SAMPLER_VERSION`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.rng import RandomStream, stream

MODES = ("original", "cinematic", "scan", "waypoints", "roll", "orbit")
PITCH_RANGES_DEG = {False: (-30.0, 30.0), True: (-60.0, 60.0)}  # keyed by "wide"
PITCH_WIDE_PROBABILITY = 0.3
CINEMATIC_YAW_START_DEG, CINEMATIC_YAW_END_DEG = (-30.0, 30.0), (-60.0, 60.0)
SCAN_AXES = ("yaw", "pitch")
SCAN_AMPLITUDE_DEG, SCAN_FREQUENCY_HZ = (10.0, 40.0), (0.05, 0.3)
#: Waypoints: 3 + k, k uniform in {0, ..., floor(duration / WAYPOINT_EXTRA_EVERY_S)}.
WAYPOINT_MIN_COUNT, WAYPOINT_EXTRA_EVERY_S = 3, 10.0
WAYPOINT_YAW_DEG = (-180.0, 180.0)
ROLL_ANGLE_DEG, ROLL_DURATION_FRACTION = (60.0, 360.0), (0.5, 1.0)
ORBIT_SPEED_DEG_S = (20.0, 60.0)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _wrap180(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


def monotone_hermite(t: np.ndarray, knot_t, knot_y) -> np.ndarray:
    """Monotone cubic Hermite interpolation with zero slope at both end knots.

    Interior slopes are Fritsch-Butland/PCHIP: 0 where the secants change sign,
    else the weighted harmonic mean ``(w1 + w2) / (w1/m0 + w2/m1)`` with
    ``w1 = 2 h1 + h0``, ``w2 = h1 + 2 h0``. The curve is C1, passes through the
    knots, and stays between neighbouring knot values. ``t`` outside the knots is
    clamped. Args: t (n,) times; knot_t (k,) increasing times, k >= 2; knot_y (k,).
    Returns (n,) values.
    """
    kt, ky = np.asarray(knot_t, dtype=np.float64), np.asarray(knot_y, dtype=np.float64)
    if kt.ndim != 1 or kt.shape != ky.shape or kt.size < 2 or np.any(np.diff(kt) <= 0):
        raise InvalidInputError(f"knots need >= 2 strictly increasing times and matching values; got {kt}, {ky}")
    h, m = np.diff(kt), np.diff(ky) / np.diff(kt)
    d = np.zeros_like(ky)
    for k in range(1, kt.size - 1):
        if m[k - 1] * m[k] > 0:
            w1, w2 = 2 * h[k] + h[k - 1], h[k] + 2 * h[k - 1]
            d[k] = (w1 + w2) / (w1 / m[k - 1] + w2 / m[k])
    t = np.clip(np.asarray(t, dtype=np.float64), kt[0], kt[-1])
    j = np.clip(np.searchsorted(kt, t, side="right") - 1, 0, kt.size - 2)
    s = (t - kt[j]) / h[j]
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * ky[j] + (s3 - 2 * s2 + s) * h[j] * d[j]
            + (3 * s2 - 2 * s3) * ky[j + 1] + (s3 - s2) * h[j] * d[j + 1])


# --------------------------------------------------------------------------- motion modes


@dataclass(frozen=True)
class Motion:
    """Base of the per-mode motion specs: JSON round trip and offsets (n, 3)."""

    mode: ClassVar[str] = ""

    def to_dict(self) -> dict:
        out = {"mode": self.mode}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    def offsets(self, t: np.ndarray, duration_s: float) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


@dataclass(frozen=True)
class OriginalMotion(Motion):
    """*original*: the view stays at the base orientation (L_i = I)."""

    mode: ClassVar[str] = "original"

    def offsets(self, t, duration_s):
        return np.zeros((len(t), 3))


@dataclass(frozen=True)
class CinematicMotion(Motion):
    """*cinematic*: smoothstep pan/tilt from (yaw_start, pitch_start) to (yaw_end, pitch_end) over the clip."""

    mode: ClassVar[str] = "cinematic"
    yaw_start_deg: float
    yaw_end_deg: float
    pitch_start_deg: float
    pitch_end_deg: float
    pitch_wide: bool  # pitch drawn from U(-60, 60) (else U(-30, 30))

    def offsets(self, t, duration_s):
        s = _smoothstep(np.asarray(t) / duration_s)
        yaw = self.yaw_start_deg + (self.yaw_end_deg - self.yaw_start_deg) * s
        pitch = self.pitch_start_deg + (self.pitch_end_deg - self.pitch_start_deg) * s
        return np.stack([yaw, pitch, np.zeros_like(s)], axis=-1)


@dataclass(frozen=True)
class ScanMotion(Motion):
    """*scan*: ``direction * amplitude * sin(2 pi frequency t)`` on one axis (yaw or pitch)."""

    mode: ClassVar[str] = "scan"
    axis: str
    amplitude_deg: float
    frequency_hz: float
    direction: int

    def offsets(self, t, duration_s):
        out = np.zeros((len(t), 3))
        out[:, SCAN_AXES.index(self.axis)] = (
            self.direction * self.amplitude_deg * np.sin(2.0 * np.pi * self.frequency_hz * np.asarray(t)))
        return out


@dataclass(frozen=True)
class WaypointsMotion(Motion):
    """*waypoints*: monotone cubic Hermite pan/tilt through knots (first knot = base, (0, 0) at t = 0).

    ``yaw_deg`` holds the knot yaws as followed (unwrapped: consecutive knots differ by
    at most 180); the sampled waypoint yaws are these wrapped to [-180, 180).
    """

    mode: ClassVar[str] = "waypoints"
    times_s: tuple
    yaw_deg: tuple
    pitch_deg: tuple
    pitch_wide: tuple  # one flag per waypoint (knots 1..)

    def offsets(self, t, duration_s):
        yaw = monotone_hermite(t, self.times_s, self.yaw_deg)
        pitch = monotone_hermite(t, self.times_s, self.pitch_deg)
        return np.stack([yaw, pitch, np.zeros_like(yaw)], axis=-1)


@dataclass(frozen=True)
class RollMotion(Motion):
    """*roll*: barrel roll by ``direction * angle_deg`` about the optical axis, smoothstep in [start, start + duration]."""

    mode: ClassVar[str] = "roll"
    angle_deg: float
    direction: int
    start_s: float
    duration_s: float

    def offsets(self, t, duration_s):
        out = np.zeros((len(t), 3))
        out[:, 2] = self.direction * self.angle_deg * _smoothstep((np.asarray(t) - self.start_s) / self.duration_s)
        return out


@dataclass(frozen=True)
class OrbitMotion(Motion):
    """*orbit*: constant-speed spin ``direction * speed * t`` about the rig vertical."""

    mode: ClassVar[str] = "orbit"
    speed_deg_s: float
    direction: int

    def offsets(self, t, duration_s):
        out = np.zeros((len(t), 3))
        out[:, 0] = self.direction * self.speed_deg_s * np.asarray(t)
        return out


MOTION_TYPES = {cls.mode: cls for cls in
                (OriginalMotion, CinematicMotion, ScanMotion, WaypointsMotion, RollMotion, OrbitMotion)}


def _pitch(s: RandomStream) -> tuple[float, bool]:
    wide = s.uniform() < PITCH_WIDE_PROBABILITY
    return s.uniform(*PITCH_RANGES_DEG[wide]), wide


def sample_motion(seed: int, mode: str, duration_s: float) -> Motion:
    """Sample the motion parameters of ``mode`` from stream ``motion/<mode>`` of ``seed``.

    ``duration_s = (n_frames - 1) / fps`` scales the times (waypoint knots, roll
    window) and bounds the waypoint count; the other draws do not depend on it.
    """
    if mode not in MODES:
        raise InvalidInputError(f"mode must be one of {', '.join(MODES)}; got {mode!r}")
    if not (isinstance(duration_s, numbers.Real) and math.isfinite(duration_s) and duration_s > 0):
        raise InvalidInputError(f"duration_s must be a positive number of seconds; got {duration_s!r}")
    s = stream(seed, f"motion/{mode}")
    if mode == "original":
        return OriginalMotion()
    if mode == "cinematic":
        ys, ye = s.uniform(*CINEMATIC_YAW_START_DEG), s.uniform(*CINEMATIC_YAW_END_DEG)
        wide = s.uniform() < PITCH_WIDE_PROBABILITY
        lo, hi = PITCH_RANGES_DEG[wide]
        return CinematicMotion(ys, ye, s.uniform(lo, hi), s.uniform(lo, hi), wide)
    if mode == "scan":
        return ScanMotion(s.choice(SCAN_AXES), s.uniform(*SCAN_AMPLITUDE_DEG), s.uniform(*SCAN_FREQUENCY_HZ), s.sign())
    if mode == "waypoints":
        count = WAYPOINT_MIN_COUNT + s.integers(0, 1 + math.floor(duration_s / WAYPOINT_EXTRA_EVERY_S))
        yaws, pitches, wides = [0.0], [0.0], []
        for _ in range(count):
            raw_yaw = s.uniform(*WAYPOINT_YAW_DEG)
            yaws.append(yaws[-1] + _wrap180(raw_yaw - yaws[-1]))  # shorter pan; wraps back to raw_yaw
            pitch, wide = _pitch(s)
            pitches.append(pitch)
            wides.append(wide)
        times = tuple(duration_s * k / count for k in range(count + 1))
        return WaypointsMotion(times, tuple(yaws), tuple(pitches), tuple(wides))
    if mode == "roll":
        angle, direction = s.uniform(*ROLL_ANGLE_DEG), s.sign()
        duration = duration_s * s.uniform(*ROLL_DURATION_FRACTION)
        return RollMotion(angle, direction, s.uniform() * (duration_s - duration), duration)
    return OrbitMotion(s.uniform(*ORBIT_SPEED_DEG_S), s.sign())
