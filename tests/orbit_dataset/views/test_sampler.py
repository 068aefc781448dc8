"""Seeded view-trajectory synthesis (orbit_dataset.views.sampler).

GOLDEN freezes the sampler: fixed seeds must give these angles and hashes on any
platform and any NumPy/SciPy release. If the sampler changes *on purpose*, bump
SAMPLER_VERSION, then regenerate with ``python tests/test_synthesis.py`` and paste.
"""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest
from scipy import stats

from orbit_dataset import render
from orbit_dataset.errors import InvalidInputError, SamplerVersionError, TrajectoryMismatchError
from orbit_dataset.geometry.rotations import nearest_rotation, rotation_angle, rotation_from_ypr
from orbit_dataset.views import sampler as syn
from orbit_dataset.views.motion import monotone_hermite
from tests.support.paths import shared_file

GOLDEN_FRAMES = (0, 1, 150, 299)
# (seed, overrides, mode, noise, frame format, hfov, [(yaw, pitch, roll) at GOLDEN_FRAMES], trajectory hash);
# n_frames = 300, fps = 30.
GOLDEN = [
    (0, {}, 'scan', 'medium', '4:3-portrait', 93.57624573094105,
     [[0.04368501244262489, -1.429419868518945, 1.0490241573542558], [0.04353182113738531, -1.9491815034181559, 1.0561318323173854], [0.713030275263893, -12.797147006568478, -2.4175792437586523], [0.19049344861576312, -9.180777541451187, -0.465992818832498]],
     '849093c034e106d7d6892ae760369b855659db401e678dfd09cea0ca0f057cf4'),
    (7, {}, 'roll', 'medium', '16:9-landscape', 55.48368376727179,
     [[-1.2047152483807169, -2.493992601379146, -1.3323799570509594], [-1.2005229001441255, -2.781108812577687, -1.3144382999687763], [-0.5638980083234956, -3.79600700688971, -97.04168357398497], [0.1195340198459053, -2.5340685968127015, -206.73289842516678]],
     'ccefd44d079b3cd57491f70718e7c7e67cbee5b24ad171053d360997ec6de99a'),
    (9223372036854788153, {}, 'cinematic', 'large', '4:3-landscape', 113.80109433927757,
     [[7.09909863580658, -3.9021021614236995, 3.4168982662456737], [6.001713895046506, -3.5096491129939347, 3.059940637427382], [22.253059759340616, -4.165445675147461, 0.3012398786254635], [41.66117447832903, -17.26437916091754, 1.2526925192617948]],
     'd8a0088d0ab97a94e058b013a8d3ae332f68e5f3f15c6f53b6a5003b90f21705'),
    (7, {'mode': 'original', 'noise': 'large', 'base_face': 'right'}, 'original', 'large', '16:9-landscape', 55.48368376727179,
     [[86.38261248622999, -4.365192576316512, -2.99881423015721], [86.39422089438571, -5.2265551121826, -2.94517371174074], [83.53326595012386, 0.917468499523842, 0.15497035762174546], [90.90399603650373, 1.2527346329769018, -4.74644547038627]],
     'bc422881f7d3edce90344dff59032b943f192067e22e4f29585570dccdbb7d27'),
    (7, {'mode': 'cinematic', 'noise': 'large', 'base_face': 'right'}, 'cinematic', 'large', '16:9-landscape', 55.48368376727179,
     [[57.414420180116046, -22.410723677941643, -1.7849354631403034], [57.40933502560214, -23.271487072853013, -1.7275460245804475], [87.47880718687394, -7.324950319227269, 1.0936976877388218], [127.25835021425942, 2.6477068963081085, -4.724412831524052]],
     '2dd027dc27bdcaea373aa560f1ffe4ee0d43da99bb4888b663ca8f3b379ccde4'),
    (7, {'mode': 'scan', 'noise': 'large', 'base_face': 'right'}, 'scan', 'large', '16:9-landscape', 55.48368376727179,
     [[86.38261248622999, -4.365192576316512, -2.99881423015721], [86.39129099916437, -5.711949799224523, -2.9144338019112292], [83.5108639755119, 4.8396543934105924, -0.2908496096773329], [90.9153142879461, 9.105164718371269, -4.621352993390017]],
     'e35ee5a6a2280b1c368082b59e42f4985fc6bbb23483c4adbd6ad431d91a8ca3'),
    (7, {'mode': 'waypoints', 'noise': 'large', 'base_face': 'right'}, 'waypoints', 'large', '16:9-landscape', 55.48368376727179,
     [[86.38261248622999, -4.365192576316512, -2.99881423015721], [86.428644337445, -5.223960904239904, -2.945337870015802], [248.60804017504068, 1.588377539027988, 0.07889688193107765], [389.1804582018103, 23.801171047675236, -4.36753801376993]],
     '410178456886ff0a9e7f815df634d973ad05360ab701dc21efd6242ae1f11803'),
    (7, {'mode': 'roll', 'noise': 'large', 'base_face': 'right'}, 'roll', 'large', '16:9-landscape', 55.48368376727179,
     [[86.38261248622999, -4.365192576316512, -2.99881423015721], [86.39422089438571, -5.2265551121826, -2.94517371174074], [88.29253730964747, -8.268901191071976, -96.47808484134278], [90.359857443369, -4.487283962459263, -209.5827163548034]],
     '7a1a75f30438345b26b1399bd6a8697848f79e7fa427d59f0f7554642176bb6a'),
    (7, {'mode': 'orbit', 'noise': 'large', 'base_face': 'right'}, 'orbit', 'large', '16:9-landscape', 55.48368376727179,
     [[86.38261248622999, -4.365192576316512, -2.99881423015721], [87.06464008746808, -5.2265551121826, -2.945173711740734], [184.09614491248132, 0.917468499523842, 0.15497035762174546], [291.35933476813614, 1.2527346329769145, -4.74644547038627]],
     'fa2ac5cea5fdce960a825486e131ee76df3e4b578b124cd5f169114cf6551a5e'),
]

PANORAMA = "pannellum_examplepano.jpg"


def _steps_deg(rotations: np.ndarray) -> np.ndarray:
    """Frame-to-frame rotation angles (degrees) of (n, 3, 3) rig_from_view."""
    return np.degrees(rotation_angle(np.swapaxes(rotations[1:], -1, -2) @ rotations[:-1]))


# ----------------------------------------------------------------------------- golden values


def test_sampler_version():
    assert syn.SAMPLER_VERSION == 1


@pytest.mark.parametrize("case", GOLDEN, ids=[f"{c[0]}-{c[2]}-{c[1].get('base_face', 'front')}" for c in GOLDEN])
def test_golden(case):
    seed, overrides, mode, noise, fmt, hfov, angles, digest = case
    spec, traj = syn.synthesize_clip(seed, 300, 30.0, **overrides)
    assert (spec.mode, spec.noise_level, spec.frame_format) == (mode, noise, fmt)
    assert spec.hfov_deg == pytest.approx(hfov, abs=1e-12)
    got = np.stack([traj.yaw_deg, traj.pitch_deg, traj.roll_deg], axis=-1)[list(GOLDEN_FRAMES)]
    np.testing.assert_allclose(got, angles, rtol=0, atol=1e-9)
    assert traj.hash == digest
    syn.verify_trajectory(spec, digest)


# ----------------------------------------------------------------------------- spec and API


@pytest.mark.parametrize("mode", syn.MODES)
def test_spec_json_round_trip(mode):
    spec = syn.sample_clip_spec(11, 240, 24.0, mode=mode, base_face="back")
    data = json.loads(json.dumps(spec.to_dict()))
    assert data["motion"]["mode"] == mode and data["sampler_version"] == syn.SAMPLER_VERSION
    again = syn.ClipSpec.from_dict(data)
    assert again == spec
    assert syn.synthesize(again).hash == syn.synthesize(spec).hash


def test_from_dict_errors():
    data = syn.sample_clip_spec(1, 100).to_dict()
    with pytest.raises(SamplerVersionError, match="sampler_version 99"):
        syn.ClipSpec.from_dict({**data, "sampler_version": 99})
    with pytest.raises(InvalidInputError, match="missing keys \\['fps'\\]"):
        syn.ClipSpec.from_dict({k: v for k, v in data.items() if k != "fps"})
    with pytest.raises(InvalidInputError, match="unknown keys \\['colour'\\]"):
        syn.ClipSpec.from_dict({**data, "colour": 1})
    with pytest.raises(InvalidInputError, match="mode"):
        syn.ClipSpec.from_dict({**data, "motion": {"mode": "zoom"}})
    with pytest.raises(InvalidInputError, match="frame_format"):
        syn.ClipSpec.from_dict({**data, "width": 100})
    with pytest.raises(InvalidInputError):
        syn.ClipSpec.from_dict([1, 2])


def test_spec_fields_and_intrinsics():
    spec = syn.sample_clip_spec(3, 151, 30.0, frame_format="16:9-portrait", hfov_deg=60.0, base_face="left")
    assert (spec.width, spec.height) == (360, 640) and spec.base_yaw_deg == 270.0
    assert spec.duration_s == pytest.approx(5.0) and spec.times_s.shape == (151,)
    assert spec.K[0, 0] == pytest.approx(180.0 / math.tan(math.radians(30.0)))
    np.testing.assert_allclose(spec.base_rotation, rotation_from_ypr(270.0, spec.base_pitch_deg, spec.base_roll_deg))
    traj = syn.synthesize(spec)
    assert traj.rig_from_view.shape == (151, 3, 3) and traj.yaw_deg.shape == (151,)
    assert traj.motion_deg.shape == (151, 3) and traj.noise_deg.shape == (151, 3)


def test_forcing_one_component_keeps_the_others():
    free = syn.sample_clip_spec(21, 300)
    for kwargs in ({"mode": "orbit"}, {"noise": "none"}, {"frame_format": "4:3-portrait"}, {"hfov_deg": 42.0}):
        forced = syn.sample_clip_spec(21, 300, **kwargs)
        for field in ("base_pitch_deg", "base_roll_deg", "mode", "noise_level", "frame_format", "hfov_deg"):
            name = {"mode": "mode", "noise": "noise_level", "frame_format": "frame_format",
                    "hfov_deg": "hfov_deg"}[next(iter(kwargs))]
            if field != name:
                assert getattr(forced, field) == getattr(free, field), (kwargs, field)
    # the motion draws of a mode do not depend on the clip length, only its times scale
    a = syn.sample_motion(5, "roll", 10.0)
    b = syn.sample_motion(5, "roll", 20.0)
    assert a.angle_deg == b.angle_deg and b.duration_s == pytest.approx(2 * a.duration_s)


@pytest.mark.parametrize("kwargs, match", [
    ({"mode": "zoom"}, "mode"), ({"noise": "tiny"}, "noise"), ({"frame_format": "1:1"}, "frame_format"),
    ({"hfov_deg": 200.0}, "hfov"), ({"base_face": "top"}, "base_face"),
])
def test_bad_overrides(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        syn.sample_clip_spec(0, 100, **kwargs)


@pytest.mark.parametrize("args, match", [((-1, 100), "seed"), ((0, 1), "n_frames"), ((0, 10.0), "n_frames"),
                                         ((0, 100, 0.0), "fps"), ((0, 100, float("inf")), "fps")])
def test_bad_arguments(args, match):
    with pytest.raises(InvalidInputError, match=match):
        syn.sample_clip_spec(*args)


def test_synthesize_rejects_non_spec():
    with pytest.raises(InvalidInputError, match="ClipSpec"):
        syn.synthesize({"seed": 1})


def test_no_numpy_generator_or_global_state(monkeypatch):
    np.random.seed(0)
    expected = np.random.random()
    np.random.seed(0)

    def forbidden(*args, **kwargs):
        raise AssertionError("the sampler must not use numpy Generator methods")

    monkeypatch.setattr(np.random, "default_rng", forbidden)
    monkeypatch.setattr(np.random, "Generator", forbidden)
    seed, overrides, *_, digest = GOLDEN[1]
    assert syn.synthesize_clip(seed, 300, 30.0, **overrides)[1].hash == digest
    assert np.random.random() == expected


# ----------------------------------------------------------------------------- composition and modes


@pytest.mark.parametrize("mode", syn.MODES)
def test_composition_is_pan_tilt_head_times_body_jitter(mode):
    spec, traj = syn.synthesize_clip(4, 200, 30.0, mode=mode, noise="large", base_face="right")
    m, n = traj.motion_deg, traj.noise_deg
    head = rotation_from_ypr(spec.base_yaw_deg + m[:, 0], spec.base_pitch_deg + m[:, 1], spec.base_roll_deg + m[:, 2])
    np.testing.assert_allclose(traj.rig_from_view, head @ rotation_from_ypr(n[:, 0], n[:, 1], n[:, 2]), atol=1e-12)
    # R_i = N_i L_i B with N_i = (L_i B) E_i (L_i B)^T, a proper rotation
    L = head @ spec.base_rotation.T
    N = traj.rig_from_view @ np.swapaxes(head, -1, -2)
    np.testing.assert_allclose(N @ L @ spec.base_rotation, traj.rig_from_view, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(N), 1.0, atol=1e-12)


def test_mode_geometry():
    spec, traj = syn.synthesize_clip(8, 150, 30.0, mode="orbit", noise="none", base_face="back")
    B = spec.base_rotation
    pan = rotation_from_ypr(traj.motion_deg[:, 0], 0.0, 0.0)  # L_i = Ry(y_i): spin about the rig vertical
    np.testing.assert_allclose(traj.rig_from_view, pan @ B, atol=1e-12)
    steps = _steps_deg(traj.rig_from_view)
    # constant angular speed about the vertical; a tilted view turns by less than the pan angle
    assert np.ptp(steps) < 1e-5 and steps.max() <= spec.motion.speed_deg_s / spec.fps + 1e-6
    spec, traj = syn.synthesize_clip(8, 150, 30.0, mode="roll", noise="none")
    np.testing.assert_allclose(traj.rig_from_view[:, :, 2], np.broadcast_to(spec.base_rotation[:, 2], (150, 3)),
                               atol=1e-12)  # barrel roll: the optical axis stays put
    assert abs(traj.roll_deg[-1] - traj.roll_deg[0]) <= spec.motion.angle_deg + 1e-9
    spec = syn.sample_clip_spec(8, 150, 30.0, mode="original", noise="none")
    np.testing.assert_allclose(syn.synthesize(spec).rig_from_view, np.broadcast_to(spec.base_rotation, (150, 3, 3)),
                               atol=1e-15)


def _speed_bound_deg_s(spec) -> float:
    """Upper bound of the intentional angular speed of a clip's mode."""
    mo, T = spec.motion, spec.duration_s
    if mo.mode == "original":
        return 0.0
    if mo.mode == "orbit":
        return mo.speed_deg_s
    if mo.mode == "scan":
        return 2 * math.pi * mo.frequency_hz * mo.amplitude_deg
    if mo.mode == "roll":
        return 1.5 * mo.angle_deg / mo.duration_s
    if mo.mode == "cinematic":
        return 1.5 * (abs(mo.yaw_end_deg - mo.yaw_start_deg) + abs(mo.pitch_end_deg - mo.pitch_start_deg)) / T
    secant = lambda y: np.abs(np.diff(y) / np.diff(mo.times_s)).max()  # noqa: E731
    return 3.0 * (secant(mo.yaw_deg) + secant(mo.pitch_deg))  # monotone Hermite: |y'| <= 3 |secant|


@pytest.mark.parametrize("mode", syn.MODES)
def test_continuity_no_jumps(mode):
    for seed in range(12):
        for n_frames, noise in ((150, "none"), (400, "large")):
            spec, traj = syn.synthesize_clip(seed, n_frames, 30.0, mode=mode, noise=noise)
            steps = _steps_deg(traj.rig_from_view)
            bound = _speed_bound_deg_s(spec) / spec.fps
            if noise == "none":
                assert steps.max() <= bound * 1.001 + 1e-5, (seed, spec.motion)
            else:  # smoothed jitter: per-axis frame step RMS ~ 0.14 * level; allow 6 x on 3 axes
                assert steps.max() <= bound * 1.001 + 6 * 0.15 * 3.0 * math.sqrt(3), (seed, spec.motion)


@pytest.mark.parametrize("mode", ["cinematic", "waypoints"])
def test_smooth_first_derivative(mode):
    for seed in range(20):
        spec = syn.sample_clip_spec(seed, 300, 30.0, mode=mode, noise="none")
        mo, T = spec.motion, spec.duration_s
        knots = mo.times_s if mode == "waypoints" else (0.0, T)
        eps = 1e-6
        for tk in knots:  # one-sided derivatives agree at every knot; zero at the ends
            left = (mo.offsets(np.array([tk]), T) - mo.offsets(np.array([tk - eps]), T))[0] / eps
            right = (mo.offsets(np.array([tk + eps]), T) - mo.offsets(np.array([tk]), T))[0] / eps
            if tk in (knots[0], knots[-1]):
                assert np.abs(left).max() < 1e-3 and np.abs(right).max() < 1e-3
            else:
                np.testing.assert_allclose(left, right, atol=1e-2)
        # frame level: the velocity changes gradually (second difference << first difference peak)
        m = syn.synthesize(spec).motion_deg[:, :2]
        d1, d2 = np.abs(np.diff(m, axis=0)).max(), np.abs(np.diff(m, 2, axis=0)).max()
        assert d2 <= 0.1 * d1 + 1e-9, (seed, d1, d2)


def test_monotone_hermite():
    kt, ky = [0.0, 1.0, 2.5, 3.0, 5.0], [0.0, 10.0, 4.0, 4.0, -20.0]
    t = np.linspace(-1.0, 6.0, 3001)
    y = monotone_hermite(t, kt, ky)
    np.testing.assert_allclose(monotone_hermite(np.array(kt), kt, ky), ky, atol=1e-12)
    for a, b, ya, yb in zip(kt[:-1], kt[1:], ky[:-1], ky[1:]):  # no overshoot between knots
        seg = y[(t >= a) & (t <= b)]
        assert seg.min() >= min(ya, yb) - 1e-9 and seg.max() <= max(ya, yb) + 1e-9
    assert y[0] == 0.0 and y[-1] == -20.0  # clamped outside
    with pytest.raises(InvalidInputError, match="increasing"):
        monotone_hermite(t, [0.0, 0.0], [1.0, 2.0])


# ----------------------------------------------------------------------------- handheld noise


def test_noise_amplitude_and_smoothness():
    lag1, step_rms, cross = [], [], []
    for seed in range(60):
        for level, amp in syn.NOISE_LEVELS_DEG.items():
            n = syn.handheld_noise(seed, 300, amp)
            rms = np.sqrt(np.mean(n * n, axis=0))
            np.testing.assert_allclose(rms, amp, rtol=1e-12, atol=0)
            if amp:
                c = n - n.mean(axis=0)
                lag1.extend(np.sum(c[1:] * c[:-1], axis=0) / np.sum(c * c, axis=0))
                step_rms.extend(np.sqrt(np.mean(np.diff(n, axis=0) ** 2, axis=0)) / amp)
                cross.append(np.corrcoef(n.T)[np.triu_indices(3, 1)])
    # Gaussian smoothing with sigma = 5 frames: autocorrelation exp(-1 / (4 sigma^2)) = 0.990
    assert np.median(lag1) == pytest.approx(math.exp(-1 / 100), abs=0.004)
    assert np.median(step_rms) == pytest.approx(math.sqrt(2 * (1 - math.exp(-1 / 100))), rel=0.15)
    # independent channels (a 300-frame clip holds only ~17 independent samples: average over clips)
    assert np.abs(np.mean(cross, axis=0)).max() < 0.1
    assert not np.any(syn.handheld_noise(1, 50, 0.0))


def test_noise_level_of_synthesized_clips():
    for level, amp in syn.NOISE_LEVELS_DEG.items():
        spec, traj = syn.synthesize_clip(2, 300, 30.0, mode="original", noise=level)
        assert spec.noise_amplitude_deg == amp
        # deviation of R_i from the intended L_i B: about sqrt(3) x level RMS (small angles)
        dev = np.degrees(rotation_angle(np.swapaxes(traj.rig_from_view, -1, -2) @ spec.base_rotation))
        assert np.sqrt(np.mean(dev**2)) == pytest.approx(amp * math.sqrt(3), rel=0.02, abs=1e-6)


# ----------------------------------------------------------------------------- statistics over many seeds


def test_base_pitch_mixture_and_roll_t():
    seeds = range(4000)
    base = [syn.sample_base(s) for s in seeds]
    pitch = np.array([b[0] for b in base])
    wide = np.array([b[1] == "wide" for b in base])
    roll = np.array([b[2] for b in base])
    assert abs(wide.mean() - 0.3) < 4 * math.sqrt(0.3 * 0.7 / 4000)

    def mixture_cdf(x):
        return 0.7 * stats.norm.cdf(x, 0.0, 5.0) + 0.3 * stats.norm.cdf(x, -15.0, 12.0)

    assert stats.kstest(pitch, mixture_cdf).pvalue > 1e-3
    assert stats.kstest(pitch[~wide], stats.norm(0.0, 5.0).cdf).pvalue > 1e-3
    assert stats.kstest(pitch[wide], stats.norm(-15.0, 12.0).cdf).pvalue > 1e-3
    assert pitch.mean() == pytest.approx(0.3 * -15.0, abs=0.4)
    assert stats.kstest(roll, stats.t(df=5, scale=1.5).cdf).pvalue > 1e-3
    assert np.median(np.abs(roll)) == pytest.approx(stats.t(df=5, scale=1.5).ppf(0.75), rel=0.06)


def test_clip_level_frequencies_and_hfov():
    specs = [syn.sample_clip_spec(s, 300, 30.0) for s in range(2400)]
    n = len(specs)

    def check(values, options):
        for opt in options:
            p = 1 / len(options)
            assert abs(values.count(opt) / n - p) < 4 * math.sqrt(p * (1 - p) / n), (opt, values.count(opt))

    check([s.mode for s in specs], syn.MODES)
    check([s.noise_level for s in specs], list(syn.NOISE_LEVELS_DEG))
    check([s.frame_format for s in specs], list(syn.FRAME_FORMATS))
    hfov = np.array([s.hfov_deg for s in specs])
    assert hfov.min() >= 30.0 and hfov.max() < 120.0
    assert stats.kstest(hfov, stats.uniform(30.0, 90.0).cdf).pvalue > 1e-3
    assert {(s.width, s.height) for s in specs} == {(640, 360), (360, 640), (512, 384), (384, 512)}


def test_mode_parameters_stay_in_range():
    seeds, T = range(1500), 9.9
    cin = [syn.sample_motion(s, "cinematic", T) for s in seeds]
    assert all(-30 <= c.yaw_start_deg < 30 and -60 <= c.yaw_end_deg < 60 for c in cin)
    assert all(max(abs(c.pitch_start_deg), abs(c.pitch_end_deg)) < (60 if c.pitch_wide else 30) for c in cin)
    assert np.mean([c.pitch_wide for c in cin]) == pytest.approx(0.3, abs=0.05)
    assert max(abs(c.pitch_start_deg) for c in cin) > 55 and max(c.yaw_end_deg for c in cin) > 58
    scan = [syn.sample_motion(s, "scan", T) for s in seeds]
    assert all(10 <= c.amplitude_deg < 40 and 0.05 <= c.frequency_hz < 0.3 for c in scan)
    assert {c.axis for c in scan} == {"yaw", "pitch"} and {c.direction for c in scan} == {-1, 1}
    assert np.mean([c.axis == "yaw" for c in scan]) == pytest.approx(0.5, abs=0.05)
    for duration, counts in ((4.9, {3}), (33.3, {3, 4, 5, 6})):
        way = [syn.sample_motion(s, "waypoints", duration) for s in seeds]
        assert {len(w.times_s) - 1 for w in way} == counts
        for w in way:
            assert w.times_s[0] == 0.0 and w.times_s[-1] == pytest.approx(duration)
            assert w.yaw_deg[0] == 0.0 and w.pitch_deg[0] == 0.0 and len(w.pitch_wide) == len(w.times_s) - 1
            assert np.all(np.abs(np.diff(w.yaw_deg)) <= 180.0)  # shorter pan between waypoints
            wrapped = (np.array(w.yaw_deg[1:]) + 180.0) % 360.0 - 180.0
            assert np.all((wrapped >= -180.0) & (wrapped < 180.0))
            limits = np.where(w.pitch_wide, 60.0, 30.0)
            assert np.all(np.abs(w.pitch_deg[1:]) < limits)
    wide = np.concatenate([w.pitch_wide for w in way])
    assert wide.mean() == pytest.approx(0.3, abs=0.03)
    roll = [syn.sample_motion(s, "roll", T) for s in seeds]
    assert all(60 <= r.angle_deg < 360 and 0.5 * T <= r.duration_s < T for r in roll)
    assert all(0 <= r.start_s and r.start_s + r.duration_s <= T + 1e-12 for r in roll)
    assert {r.direction for r in roll} == {-1, 1}
    orbit = [syn.sample_motion(s, "orbit", T) for s in seeds]
    assert all(20 <= o.speed_deg_s < 60 for o in orbit) and {o.direction for o in orbit} == {-1, 1}
    with pytest.raises(InvalidInputError, match="duration_s"):
        syn.sample_motion(0, "scan", 0.0)


# ----------------------------------------------------------------------------- hashing


def test_trajectory_hash_tolerates_float_noise_but_not_drift():
    spec, traj = syn.synthesize_clip(5, 300, 30.0)
    r = traj.rig_from_view
    h = syn.trajectory_hash(r)
    assert len(h) == 64 and h == traj.hash
    assert syn.trajectory_hash(r * (1 + 1e-14)) == h
    drifted = r.copy()
    drifted[100] = rotation_from_ypr(1e-3, 0.0, 0.0) @ drifted[100]  # 1e-3 degree on one frame
    assert syn.trajectory_hash(drifted) != h
    assert syn.trajectory_hash(r[:-1]) != h
    with pytest.raises(InvalidInputError, match="\\(n, 3, 3\\)"):
        syn.trajectory_hash(r[0])
    with pytest.raises(InvalidInputError, match="not a rotation"):
        syn.trajectory_hash(2 * r)


def test_verify_trajectory():
    spec, traj = syn.synthesize_clip(5, 120, 30.0)
    assert syn.verify_trajectory(spec, traj.hash.upper()).hash == traj.hash
    with pytest.raises(TrajectoryMismatchError, match="Refusing to render") as info:
        syn.verify_trajectory(spec, "0" * 64)
    assert isinstance(info.value, ValueError) and "seed 5" in str(info.value)
    other = syn.ClipSpec.from_dict({**spec.to_dict(), "base_roll_deg": spec.base_roll_deg + 1e-3})
    with pytest.raises(TrajectoryMismatchError):
        syn.verify_trajectory(other, traj.hash)


# ----------------------------------------------------------------------------- rendered video


def test_rendered_frames_follow_the_synthesized_rotation():
    """Render consecutive frames of real panorama; homographies recover the synthesized relative rotations."""
    image = cv2.imread(str(shared_file("real360", PANORAMA)), cv2.IMREAD_COLOR)
    equirect = np.ascontiguousarray(cv2.resize(image, (2048, 1024), interpolation=cv2.INTER_AREA)[:, :, ::-1])
    sift = cv2.SIFT_create(nfeatures=1500)
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    for mode, noise in (("waypoints", "medium"), ("roll", "large"), ("orbit", "large")):
        spec, traj = syn.synthesize_clip(3, 120, 30.0, mode=mode, noise=noise, frame_format="16:9-landscape",
                                         hfov_deg=75.0)
        K = spec.K
        frames = range(40, 43)
        feats = []
        for i in frames:
            img = render.render_perspective(equirect, traj.rig_from_view[i], K, spec.width, spec.height)
            assert img.shape == (spec.height, spec.width, 3) and img.dtype == np.uint8
            feats.append(sift.detectAndCompute(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY), None))
        for (k1, d1), (k2, d2), i in zip(feats[:-1], feats[1:], frames):
            good = [a for a, b in matcher.knnMatch(d1, d2, k=2) if a.distance < 0.75 * b.distance]
            assert len(good) > 100, (mode, i, len(good))
            p1 = np.float32([k1[a.queryIdx].pt for a in good])
            p2 = np.float32([k2[a.trainIdx].pt for a in good])
            H, _ = cv2.findHomography(p1, p2, cv2.RANSAC, 1.0)
            # pure rotation: x2 ~ K view2_from_view1 K^-1 x1, view2_from_view1 = rig_from_view2^T rig_from_view1
            M = np.linalg.inv(K) @ H @ K
            estimated = nearest_rotation(M / np.cbrt(np.linalg.det(M)))
            expected = traj.rig_from_view[i + 1].T @ traj.rig_from_view[i]
            assert np.degrees(rotation_angle(expected)) > 0.3  # the views really move
            error = np.degrees(rotation_angle(estimated.T @ expected))
            assert error < 0.1, (mode, i, error)


def _print_golden() -> None:  # pragma: no cover - run by hand after an intentional SAMPLER_VERSION bump
    for seed, overrides, *_ in GOLDEN:
        spec, traj = syn.synthesize_clip(seed, 300, 30.0, **overrides)
        ang = np.stack([traj.yaw_deg, traj.pitch_deg, traj.roll_deg], axis=-1)[list(GOLDEN_FRAMES)].tolist()
        print(f"    ({seed}, {overrides!r}, {spec.mode!r}, {spec.noise_level!r}, {spec.frame_format!r}, "
              f"{spec.hfov_deg!r},\n     {ang!r},\n     {traj.hash!r}),")


if __name__ == "__main__":  # pragma: no cover
    _print_golden()
