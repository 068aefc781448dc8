"""Seeded view-trajectory synthesis for ORBIT clips (paper Sec. 3.3 and supplement).

A clip is defined by an integer *rotation seed*. :func:`sample_clip_spec` turns
(seed, n_frames, fps, base face) into a :class:`ClipSpec` holding every resolved
parameter (base angles, HFOV, frame format, noise level, mode and its motion
parameters); :func:`synthesize` turns a spec into per-frame ``rig_from_view``
rotations. (seed, :data:`SAMPLER_VERSION`) gives the same angles on any platform
and NumPy / SciPy release: all randomness comes from :mod:`orbit_dataset.rng`.

Conventions: :mod:`orbit_dataset.conventions` (``rig_from_view = Ry(yaw) Rx(pitch)
Rz(roll)``, degrees, yaw > 0 right, pitch > 0 up, roll > 0 clockwise); times in
seconds, frame i at ``t_i = i / fps``.

Composition ``R_i = N_i L_i B`` (all ``rig_from_view``; matrices, never summed
Euler angles across factors):

* ``B = Ry(psi0) Rx(theta0) Rz(phi0)``: yaw psi0 of the base cube face, pitch
  theta0 from 70% N(0, 5) / 30% N(-15, 12), roll phi0 = 1.5 * t(df=5) (the second
  parameter of N is the standard deviation).
* ``L_i = Ry(y_i) . [Ry(psi0) Rx(p_i) Ry(psi0)^T] . [B Rz(r_i) B^T]``, left-multiplied,
  i.e. about rig axes: pan y_i about the rig vertical, tilt p_i about the base
  heading's horizontal axis, roll r_i about the base optical axis. Hence
  ``L_i B = Ry(psi0 + y_i) Rx(theta0 + p_i) Rz(phi0 + r_i)``: a pan-tilt head.
  (y, p, r) are the mode's offsets (:attr:`Trajectory.motion_deg`).
* ``N_i = (L_i B) E_i (L_i B)^T`` with ``E_i = Ry(ny_i) Rx(np_i) Rz(nr_i)``: hand
  tremor about the camera's own axes, so ``R_i = L_i B E_i``. Each channel is
  white N(0, 1) noise (its own stream ``noise/<axis>``, n + 40 draws) filtered by
  a normalised Gaussian (sigma = 5 frames, radius 20, 'valid' convolution so
  every frame is stationary) and scaled so that its RMS over the clip equals the
  level: none 0, medium 1, large 3 degrees per axis.

Choices where the paper is open (SAMPLER_VERSION 1; ``docs/rotation-synthesis.md``;
T = (n_frames - 1) / fps): the 6 modes (original + 5), the 3 noise levels and the
4 frame formats are each equally likely; HFOV ~ U(30, 120). *cinematic*: one
70/30 draw picks the pitch range of start and end; smoothstep 3s^2 - 2s^3 over
the clip. *scan*: axis yaw/pitch 50/50, ``dir * A * sin(2 pi f t)``, dir = +-1
(starts at the base, mid-sweep). *waypoints*: a start knot at the base, then
3 + k waypoints, k uniform in {0..floor(T / 10 s)}, evenly spaced in time up to T;
pitch range drawn per waypoint; yaw unwrapped so each leg takes the shorter pan;
monotone (PCHIP) cubic Hermite with zero end velocity: C1, no overshoot. *roll*:
U(60, 360) deg, direction +-1, smoothstep over a window of U(0.5, 1) T starting
at U(0, 1) of the remaining time. *orbit*: U(20, 60) deg/s, direction +-1,
constant from the first frame.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import numbers
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .conventions import CUBE_FACES
from .errors import InvalidInputError, SamplerVersionError, TrajectoryMismatchError
from .geometry import MAX_HFOV_DEG, MIN_HFOV_DEG, intrinsics_from_hfov
from .rng import RNG_ALGORITHM, RandomStream, check_seed, stream
from .rotations import check_rotation, rotation_from_ypr, ypr_from_rotation

#: Version of the sampler; (seed, SAMPLER_VERSION) -> identical trajectory. Bump it on any change.
SAMPLER_VERSION = 1
SUPPORTED_SAMPLER_VERSIONS = (1,)

MODES = ("original", "cinematic", "scan", "waypoints", "roll", "orbit")
NOISE_LEVELS_DEG = {"none": 0.0, "medium": 1.0, "large": 3.0}
NOISE_SIGMA_FRAMES = 5.0
#: (width, height) of each frame format.
FRAME_FORMATS = {"16:9-landscape": (640, 360), "16:9-portrait": (360, 640),
                 "4:3-landscape": (512, 384), "4:3-portrait": (384, 512)}
HFOV_RANGE_DEG = (30.0, 120.0)
#: Base pitch mixture: (weight, mean, std) in degrees.
BASE_PITCH_MIXTURE = {"narrow": (0.7, 0.0, 5.0), "wide": (0.3, -15.0, 12.0)}
BASE_ROLL_DF, BASE_ROLL_SCALE_DEG = 5, 1.5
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
class _Motion:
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
class OriginalMotion(_Motion):
    """*original*: the view stays at the base orientation (L_i = I)."""

    mode: ClassVar[str] = "original"

    def offsets(self, t, duration_s):
        return np.zeros((len(t), 3))


@dataclass(frozen=True)
class CinematicMotion(_Motion):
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
class ScanMotion(_Motion):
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
class WaypointsMotion(_Motion):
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
class RollMotion(_Motion):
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
class OrbitMotion(_Motion):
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


def sample_motion(seed: int, mode: str, duration_s: float) -> _Motion:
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


# --------------------------------------------------------------------------- clip spec


@dataclass(frozen=True)
class ClipSpec:
    """Every resolved parameter of one clip's view trajectory and frame format.

    ``to_dict()`` is JSON-able and ``ClipSpec.from_dict(spec.to_dict()) == spec``.
    Only the handheld noise is not spelled out frame by frame: it is drawn in
    :func:`synthesize` from streams ``noise/yaw|pitch|roll`` of ``seed``.
    """

    sampler_version: int
    seed: int
    n_frames: int
    fps: float
    base_face: str
    base_yaw_deg: float
    base_pitch_deg: float
    base_pitch_component: str  # "narrow" = N(0, 5), "wide" = N(-15, 12)
    base_roll_deg: float
    hfov_deg: float
    frame_format: str
    width: int
    height: int
    noise_level: str
    noise_amplitude_deg: float  # RMS per axis
    noise_sigma_frames: float
    motion: _Motion

    def __post_init__(self):
        if self.sampler_version not in SUPPORTED_SAMPLER_VERSIONS:
            raise SamplerVersionError(
                f"clip spec has sampler_version {self.sampler_version!r}; this orbit-dataset implements "
                f"{SUPPORTED_SAMPLER_VERSIONS}. Install the release that wrote the metadata.")
        check_seed(self.seed)
        _check_frames(self.n_frames, self.fps)
        if self.base_face not in CUBE_FACES:
            raise InvalidInputError(f"base_face must be one of {list(CUBE_FACES)}; got {self.base_face!r}")
        if self.frame_format not in FRAME_FORMATS or FRAME_FORMATS[self.frame_format] != (self.width, self.height):
            raise InvalidInputError(f"frame_format {self.frame_format!r} with size {self.width}x{self.height} is not "
                                    f"one of {FRAME_FORMATS}")
        if self.noise_level not in NOISE_LEVELS_DEG:
            raise InvalidInputError(f"noise_level must be one of {list(NOISE_LEVELS_DEG)}; got {self.noise_level!r}")
        if not isinstance(self.motion, _Motion):
            raise InvalidInputError(f"motion must be a motion spec ({', '.join(MODES)}); got {self.motion!r}")

    @property
    def mode(self) -> str:
        return self.motion.mode

    @property
    def duration_s(self) -> float:
        """Time of the last frame, ``(n_frames - 1) / fps``."""
        return (self.n_frames - 1) / self.fps

    @property
    def times_s(self) -> np.ndarray:
        """(n_frames,) frame times ``i / fps``."""
        return np.arange(self.n_frames, dtype=np.float64) / self.fps

    @property
    def K(self) -> np.ndarray:
        """(3, 3) intrinsics of the clip (``geometry.intrinsics_from_hfov``)."""
        return intrinsics_from_hfov(self.width, self.height, self.hfov_deg)

    @property
    def base_rotation(self) -> np.ndarray:
        """(3, 3) ``B`` as rig_from_view."""
        return rotation_from_ypr(self.base_yaw_deg, self.base_pitch_deg, self.base_roll_deg)

    def to_dict(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["motion"] = self.motion.to_dict()
        out["rng"] = RNG_ALGORITHM
        return out

    @classmethod
    def from_dict(cls, data: dict) -> ClipSpec:
        """Inverse of :meth:`to_dict`; raises InvalidInputError naming missing or unknown keys."""
        if not isinstance(data, dict):
            raise InvalidInputError(f"clip spec must be a dict; got {type(data).__name__}")
        data = dict(data)
        if "sampler_version" in data and data["sampler_version"] not in SUPPORTED_SAMPLER_VERSIONS:
            raise SamplerVersionError(f"clip spec has sampler_version {data['sampler_version']!r}; this "
                                      f"orbit-dataset implements {SUPPORTED_SAMPLER_VERSIONS}")
        data.pop("rng", None)
        names = {f.name for f in dataclasses.fields(cls)}
        _check_keys("clip spec", data, names)
        motion = dict(data["motion"]) if isinstance(data["motion"], dict) else {}
        mtype = MOTION_TYPES.get(motion.pop("mode", None))
        if mtype is None:
            raise InvalidInputError(f"clip spec motion must be a dict with 'mode' in {MODES}; got {data['motion']!r}")
        _check_keys(f"{mtype.mode} motion", motion, {f.name for f in dataclasses.fields(mtype)})
        motion = {k: tuple(v) if isinstance(v, list) else v for k, v in motion.items()}
        data["motion"] = mtype(**motion)
        return cls(**data)


def _check_keys(what: str, data: dict, names: set) -> None:
    missing, unknown = names - set(data), set(data) - names
    if missing or unknown:
        raise InvalidInputError(f"{what}: missing keys {sorted(missing)}, unknown keys {sorted(unknown)}")


def _check_frames(n_frames, fps) -> None:
    if isinstance(n_frames, bool) or not isinstance(n_frames, numbers.Integral) or n_frames < 2:
        raise InvalidInputError(f"n_frames must be an integer >= 2; got {n_frames!r}")
    if isinstance(fps, bool) or not isinstance(fps, numbers.Real) or not (math.isfinite(fps) and fps > 0):
        raise InvalidInputError(f"fps must be a positive number; got {fps!r}")


def sample_base(seed: int) -> tuple[float, str, float]:
    """(pitch, mixture component "narrow"/"wide", roll) of the base view, degrees.

    Stream base/pitch: one uniform picks the component (< 0.7: narrow), one normal;
    stream base/roll: one Student-t (df 5, scale 1.5).
    """
    s = stream(seed, "base/pitch")
    component = "narrow" if s.uniform() < BASE_PITCH_MIXTURE["narrow"][0] else "wide"
    pitch = s.normal(*BASE_PITCH_MIXTURE[component][1:])
    return pitch, component, stream(seed, "base/roll").student_t(BASE_ROLL_DF, BASE_ROLL_SCALE_DEG)


def sample_clip_spec(seed: int, n_frames: int, fps: float = 30.0, *, base_face: str = "front",
                     mode: str | None = None, noise: str | None = None, frame_format: str | None = None,
                     hfov_deg: float | None = None) -> ClipSpec:
    """Sample the :class:`ClipSpec` of rotation seed ``seed``.

    Args:
        seed: integer in [0, 2**64).
        n_frames: number of frames (>= 2); fps: frames per second.
        base_face: cube face of the initial view (``conventions.CUBE_FACES``: the face
            where cross-validation SLAM failed, else "front").
        mode, noise, frame_format, hfov_deg: force that component instead of sampling
            it; every other component keeps its value (each has its own stream).

    Returns:
        The resolved spec. Streams: clip/mode, clip/noise, clip/frame_format,
        clip/hfov, base/pitch, base/roll, motion/<mode>.
    """
    seed = check_seed(seed)
    _check_frames(n_frames, fps)
    if base_face not in CUBE_FACES:
        raise InvalidInputError(f"base_face must be one of {list(CUBE_FACES)}; got {base_face!r}")
    if mode is None:
        mode = stream(seed, "clip/mode").choice(MODES)
    if noise is None:
        noise = stream(seed, "clip/noise").choice(list(NOISE_LEVELS_DEG))
    if noise not in NOISE_LEVELS_DEG:
        raise InvalidInputError(f"noise must be one of {list(NOISE_LEVELS_DEG)}; got {noise!r}")
    if frame_format is None:
        frame_format = stream(seed, "clip/frame_format").choice(list(FRAME_FORMATS))
    if frame_format not in FRAME_FORMATS:
        raise InvalidInputError(f"frame_format must be one of {list(FRAME_FORMATS)}; got {frame_format!r}")
    if hfov_deg is None:
        hfov_deg = stream(seed, "clip/hfov").uniform(*HFOV_RANGE_DEG)
    if not (isinstance(hfov_deg, numbers.Real) and MIN_HFOV_DEG <= hfov_deg <= MAX_HFOV_DEG):
        raise InvalidInputError(f"hfov_deg must lie in [{MIN_HFOV_DEG}, {MAX_HFOV_DEG}]; got {hfov_deg!r}")
    pitch, component, roll = sample_base(seed)
    motion = sample_motion(seed, mode, (n_frames - 1) / fps)
    width, height = FRAME_FORMATS[frame_format]
    return ClipSpec(SAMPLER_VERSION, seed, int(n_frames), float(fps), base_face, float(CUBE_FACES[base_face][0]),
                    pitch, component, roll, float(hfov_deg), frame_format, width, height, noise,
                    NOISE_LEVELS_DEG[noise], NOISE_SIGMA_FRAMES, motion)


# --------------------------------------------------------------------------- synthesis


def handheld_noise(seed: int, n_frames: int, amplitude_deg: float,
                   sigma_frames: float = NOISE_SIGMA_FRAMES) -> np.ndarray:
    """(n_frames, 3) smoothed Gaussian jitter (yaw, pitch, roll) in degrees, RMS per axis = amplitude_deg.

    Axis a uses stream ``noise/<a>``: ``n + 2r`` normals (r = ceil(4 sigma)),
    'valid' convolution with ``exp(-k^2 / (2 sigma^2))`` / sum, |k| <= r, then
    scaled to the RMS. amplitude 0 gives zeros and draws nothing.
    """
    if amplitude_deg == 0:
        return np.zeros((n_frames, 3))
    radius = math.ceil(4.0 * sigma_frames)
    k = np.arange(-radius, radius + 1, dtype=np.float64)
    kernel = np.exp(-0.5 * (k / sigma_frames) ** 2)
    kernel /= kernel.sum()
    out = np.empty((n_frames, 3))
    for a, axis in enumerate(("yaw", "pitch", "roll")):
        white = stream(seed, f"noise/{axis}").normal(size=n_frames + 2 * radius)
        smooth = np.convolve(white, kernel, mode="valid")
        out[:, a] = smooth * (amplitude_deg / math.sqrt(float(np.mean(smooth * smooth))))
    return out


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Per-frame view rotations of a clip (n = spec.n_frames).

    Attributes:
        spec: the clip spec it was synthesized from.
        times_s: (n,) frame times.
        rig_from_view: (n, 3, 3) ``R_i = N_i L_i B``.
        yaw_deg, pitch_deg, roll_deg: (n,) ``ypr_from_rotation(R_i)``, yaw and roll
            unwrapped along time (continuous); pitch in [-90, 90] (a view passing over
            a pole jumps here although R_i does not).
        motion_deg: (n, 3) intentional offsets (y, p, r) of ``L_i``.
        noise_deg: (n, 3) jitter (ny, np, nr) of ``E_i``.
    """

    spec: ClipSpec
    times_s: np.ndarray
    rig_from_view: np.ndarray
    yaw_deg: np.ndarray
    pitch_deg: np.ndarray
    roll_deg: np.ndarray
    motion_deg: np.ndarray
    noise_deg: np.ndarray

    @property
    def hash(self) -> str:
        """:func:`trajectory_hash` of ``rig_from_view``."""
        return trajectory_hash(self.rig_from_view)


def synthesize(spec: ClipSpec) -> Trajectory:
    """Per-frame ``rig_from_view`` rotations of ``spec`` (see the module docstring)."""
    if not isinstance(spec, ClipSpec):
        raise InvalidInputError(f"synthesize needs a ClipSpec (see sample_clip_spec); got {type(spec).__name__}")
    t = spec.times_s
    motion = np.asarray(spec.motion.offsets(t, spec.duration_s), dtype=np.float64)
    zeros = np.zeros(spec.n_frames)
    base = spec.base_rotation
    heading = rotation_from_ypr(spec.base_yaw_deg, 0.0, 0.0)
    pan = rotation_from_ypr(motion[:, 0], zeros, zeros)
    tilt = heading @ rotation_from_ypr(zeros, motion[:, 1], zeros) @ heading.T
    roll = base @ rotation_from_ypr(zeros, zeros, motion[:, 2]) @ base.T
    motion_rot = pan @ tilt @ roll  # L_i
    noise = handheld_noise(spec.seed, spec.n_frames, spec.noise_amplitude_deg, spec.noise_sigma_frames)
    jitter = rotation_from_ypr(noise[:, 0], noise[:, 1], noise[:, 2])  # E_i, camera axes
    rig_from_view = motion_rot @ base @ jitter  # = N_i L_i B
    ypr = ypr_from_rotation(rig_from_view)
    return Trajectory(spec, t, rig_from_view, np.unwrap(ypr[:, 0], period=360.0), ypr[:, 1],
                      np.unwrap(ypr[:, 2], period=360.0), motion, noise)


def synthesize_clip(seed: int, n_frames: int, fps: float = 30.0, **kwargs) -> tuple[ClipSpec, Trajectory]:
    """``sample_clip_spec(seed, n_frames, fps, **kwargs)`` and its :func:`synthesize`."""
    spec = sample_clip_spec(seed, n_frames, fps, **kwargs)
    return spec, synthesize(spec)


#: Quantum of the rotation-matrix entries hashed by :func:`trajectory_hash`.
HASH_QUANTUM = 1e-6
_HASH_TAG = b"orbit-dataset/trajectory/v1\x00"


def trajectory_hash(rotations: np.ndarray) -> str:
    """SHA-256 (hex) of (n, 3, 3) rotations quantised to ``HASH_QUANTUM``.

    Hashes ``tag, n, int64(round(R / 1e-6))`` (little-endian, row-major). 1e-6 in a
    matrix entry is ~6e-5 degrees (~1e-3 px at 640 px and 30 deg HFOV), far below
    anything visible, yet far above the ~1e-15 by which platforms' last float bits
    differ: such noise flips the hash only if an entry sits within ~1e-15 of a
    rounding boundary (odds ~1e-5 per 1000-frame clip), and any real drift changes it.
    """
    r = check_rotation(rotations, "rotations")
    if r.ndim != 3:
        raise InvalidInputError(f"rotations must have shape (n, 3, 3); got {r.shape}")
    q = np.rint(r / HASH_QUANTUM).astype("<i8")
    return hashlib.sha256(_HASH_TAG + str(r.shape[0]).encode() + b"\x00" + q.tobytes()).hexdigest()


def verify_trajectory(spec: ClipSpec, expected_hash: str) -> Trajectory:
    """Synthesize ``spec`` and check it against the hash stored with the clip.

    Returns:
        The trajectory, if its :func:`trajectory_hash` equals ``expected_hash``.

    Raises:
        TrajectoryMismatchError: the hashes differ; do not render this clip.
    """
    traj = synthesize(spec)
    actual = traj.hash
    if actual != str(expected_hash).strip().lower():
        raise TrajectoryMismatchError(
            f"view trajectory of clip seed {spec.seed} (mode {spec.mode}, sampler_version {spec.sampler_version}) "
            f"hashes to {actual}, but the metadata expects {expected_hash}: the sampler or NumPy/SciPy drifted. "
            "Refusing to render it; report this with `orbit --version` and your NumPy/SciPy versions.")
    return traj
