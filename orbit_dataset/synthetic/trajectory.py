"""Camera paths of the synthetic world: smooth ``world_from_rig`` poses in metres.

The scene is a winding street whose centreline is ``x = road.x(z)`` (sum of two
sinusoids in metres, seeded). The 360 rig travels along it in +z at the
resolved speed (1.4 m/s walking, 12 m/s with the ``speed`` tag) with a gentle
speed variation, a lateral sway, a vertical bob (footsteps, or engine vibration
for a vehicle), and faces along its direction of travel with a smooth
yaw/pitch/roll wobble like a handheld or vehicle-mounted 360 camera.

Conventions: world frame x right, y down (gravity +y), z forward, ground y = 0;
``world_from_rig`` 4x4, ``x_world = R x_rig + t``; rig orientation
``R = Ry(yaw) Rx(pitch) Rz(roll)`` built by :func:`orbit_dataset.geometry.rotations.rotation_from_ypr`
(degrees; yaw > 0 turns right). Frame ``i`` is at ``i / fps`` seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orbit_dataset.geometry.rotations import make_pose, rotation_from_ypr
from orbit_dataset.synthetic._rand import Stream
from orbit_dataset.synthetic.spec import SyntheticWorldSpec


@dataclass(frozen=True)
class Road:
    """Street centreline ``x = sum_k a_k sin(2 pi z / L_k + phi_k)`` (metres)."""

    amplitudes: tuple[float, ...]
    wavelengths: tuple[float, ...]
    phases: tuple[float, ...]

    def x(self, z):
        """Centreline x (metres) at (...) positions z."""
        z = np.asarray(z, dtype=np.float64)
        out = np.zeros_like(z)
        for a, lam, ph in zip(self.amplitudes, self.wavelengths, self.phases):
            out = out + a * np.sin(2.0 * np.pi * z / lam + ph)
        return out

    def dxdz(self, z):
        """Slope of the centreline at (...) positions z."""
        z = np.asarray(z, dtype=np.float64)
        out = np.zeros_like(z)
        for a, lam, ph in zip(self.amplitudes, self.wavelengths, self.phases):
            out = out + a * (2.0 * np.pi / lam) * np.cos(2.0 * np.pi * z / lam + ph)
        return out

    @property
    def max_offset(self) -> float:
        """Bound on |x(z)| for every z (metres)."""
        return float(sum(abs(a) for a in self.amplitudes))


def road(spec: SyntheticWorldSpec) -> Road:
    """The seeded street centreline of ``spec``'s world."""
    rs = Stream(spec.seed, "road")
    return Road(
        amplitudes=(rs.uniform(2.0, 4.0), rs.uniform(0.5, 1.5)),
        wavelengths=(rs.uniform(70.0, 120.0), rs.uniform(25.0, 40.0)),
        phases=(rs.uniform(0.0, 2 * math.pi), rs.uniform(0.0, 2 * math.pi)),
    )


class _Wobble:
    """Smooth zero-mean signal: a seeded sum of three sinusoids with RMS ``amp``."""

    def __init__(self, stream: Stream, amp: float, f_lo: float, f_hi: float):
        self.freqs = stream.uniform(f_lo, f_hi, 3)
        self.phases = stream.uniform(0.0, 2 * math.pi, 3)
        weights = stream.uniform(0.5, 1.0, 3)
        # RMS of sum_k w_k sin(...) is sqrt(sum w_k^2 / 2).
        self.weights = amp * weights / math.sqrt(float(np.sum(weights**2)) / 2.0)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)[..., None]
        return np.sum(self.weights * np.sin(2 * np.pi * self.freqs * t + self.phases), axis=-1)

    def derivative(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)[..., None]
        return np.sum(self.weights * 2 * np.pi * self.freqs * np.cos(2 * np.pi * self.freqs * t + self.phases), axis=-1)


@dataclass(frozen=True)
class CameraPath:
    """Continuous-time camera path of one spec; evaluate with :meth:`poses`."""

    road: Road
    speed_mps: float
    height_m: float
    speed_var: float
    speed_period_s: float
    speed_phase: float
    sway: _Wobble
    bob: _Wobble
    yaw: _Wobble
    pitch: _Wobble
    roll: _Wobble

    def z(self, t):
        """Distance travelled along +z (metres) at times t (s); z(0) = 0, dz/dt > 0."""
        t = np.asarray(t, dtype=np.float64)
        w = 2 * np.pi / self.speed_period_s
        return self.speed_mps * (t + self.speed_var / w * (np.sin(w * t + self.speed_phase) - np.sin(self.speed_phase)))

    def dzdt(self, t):
        t = np.asarray(t, dtype=np.float64)
        w = 2 * np.pi / self.speed_period_s
        return self.speed_mps * (1.0 + self.speed_var * np.cos(w * t + self.speed_phase))

    def positions(self, t) -> np.ndarray:
        """(..., 3) rig centres in the world (metres) at times t (s)."""
        t = np.asarray(t, dtype=np.float64)
        z = self.z(t)
        x = self.road.x(z) + self.sway(t)
        y = -(self.height_m + self.bob(t))
        return np.stack([x, np.broadcast_to(y, z.shape), z], axis=-1)

    def ypr_deg(self, t) -> np.ndarray:
        """(..., 3) rig (yaw, pitch, roll) in degrees at times t: heading of travel plus wobble."""
        t = np.asarray(t, dtype=np.float64)
        dz = self.dzdt(t)
        dx = self.road.dxdz(self.z(t)) * dz + self.sway.derivative(t)
        heading = np.degrees(np.arctan2(dx, dz))
        return np.stack([heading + self.yaw(t), self.pitch(t), self.roll(t)], axis=-1)

    def poses(self, t) -> np.ndarray:
        """(..., 4, 4) ``world_from_rig`` at times t (s)."""
        ypr = self.ypr_deg(t)
        return make_pose(rotation_from_ypr(ypr[..., 0], ypr[..., 1], ypr[..., 2]), self.positions(t))


def camera_path(spec: SyntheticWorldSpec) -> CameraPath:
    """The seeded continuous camera path of ``spec`` (see the module docstring)."""
    p = spec.resolved()
    vehicle = spec.has("ego") or spec.has("speed")
    s = Stream(spec.seed, "camera")
    amp = p.wobble_deg
    hz = (0.1, 0.6) if vehicle else (0.15, 0.9)
    return CameraPath(
        road=road(spec),
        speed_mps=p.speed_mps,
        height_m=p.camera_height_m,
        speed_var=s.uniform(0.05, 0.15),
        speed_period_s=s.uniform(5.0, 9.0),
        speed_phase=s.uniform(0.0, 2 * math.pi),
        sway=_Wobble(Stream(spec.seed, "camera/sway"), 0.08 if vehicle else 0.2, 0.05, 0.2),
        bob=_Wobble(Stream(spec.seed, "camera/bob"), 0.008 if vehicle else 0.02, 1.6, 2.2),
        yaw=_Wobble(Stream(spec.seed, "camera/yaw"), 1.3 * amp, *hz),
        pitch=_Wobble(Stream(spec.seed, "camera/pitch"), 0.7 * amp, *hz),
        roll=_Wobble(Stream(spec.seed, "camera/roll"), 0.7 * amp, *hz),
    )


def timestamps(spec: SyntheticWorldSpec) -> np.ndarray:
    """(N,) frame times in seconds, ``i / fps``."""
    return np.arange(spec.n_frames, dtype=np.float64) / spec.fps


def trajectory(spec: SyntheticWorldSpec) -> tuple[np.ndarray, np.ndarray]:
    """Exact ground truth of every frame.

    Returns:
        (timestamps (N,) seconds, world_from_rig (N, 4, 4) metres), N = ``spec.n_frames``.
    """
    t = timestamps(spec)
    return t, camera_path(spec).poses(t)
