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
4 frame formats are each equally likely; HFOV ~ U(30, 120). Each mode's own
choices (*cinematic*, *scan*, *waypoints*, *roll*, *orbit*) are documented with
its motion spec and sampler in :mod:`orbit_dataset.views.motion` (this
module re-exports them).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import numbers
from dataclasses import dataclass

import numpy as np

from orbit_dataset.conventions import CUBE_FACES
from orbit_dataset.errors import InvalidInputError, SamplerVersionError, TrajectoryMismatchError
from orbit_dataset.geometry.camera import MAX_HFOV_DEG, MIN_HFOV_DEG, intrinsics_from_hfov
from orbit_dataset.geometry.rotations import check_rotation, rotation_from_ypr, ypr_from_rotation
from orbit_dataset.rng import RNG_ALGORITHM, check_seed, stream
from orbit_dataset.views.motion import (
    MODES,
    MOTION_TYPES,
    Motion,
    sample_motion,
)

#: Version of the sampler; (seed, SAMPLER_VERSION) -> identical trajectory. Bump it on any change.
SAMPLER_VERSION = 1
SUPPORTED_SAMPLER_VERSIONS = (1,)

NOISE_LEVELS_DEG = {"none": 0.0, "medium": 1.0, "large": 3.0}
NOISE_SIGMA_FRAMES = 5.0
#: (width, height) of each frame format.
FRAME_FORMATS = {"16:9-landscape": (640, 360), "16:9-portrait": (360, 640),
                 "4:3-landscape": (512, 384), "4:3-portrait": (384, 512)}
HFOV_RANGE_DEG = (30.0, 120.0)
#: Base pitch mixture: (weight, mean, std) in degrees.
BASE_PITCH_MIXTURE = {"narrow": (0.7, 0.0, 5.0), "wide": (0.3, -15.0, 12.0)}
BASE_ROLL_DF, BASE_ROLL_SCALE_DEG = 5, 1.5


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
    motion: Motion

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
        if not isinstance(self.motion, Motion):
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
