"""Each challenge tag is simulated for real (not just named), alone and combined."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from orbit_dataset.synthetic import trajectory
from orbit_dataset.synthetic.raycast import EGO, FIRST_OBJECT, GROUND
from orbit_dataset.synthetic.spec import SyntheticWorldSpec
from orbit_dataset.synthetic.world import get_world

W, H = 512, 256


def _spec(*tags, **kw):
    return SyntheticWorldSpec(name="challenge", seed=21, width=W, height=H, n_frames=90, tags=tags, **kw)


def _gray(frame):
    return cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY).astype(np.float32)


def _flat_fraction(frame, win=9, tol=1.5):
    """Fraction of pixels whose win x win neighbourhood has a grey-level std below ``tol``."""
    g = _gray(frame)
    mean = cv2.blur(g, (win, win))
    var = cv2.blur(g * g, (win, win)) - mean * mean
    return float(np.mean(np.sqrt(np.maximum(var, 0)) < tol))


def test_crowd_many_independently_moving_people():
    world = get_world(_spec("crowd"))
    peds = world.scene.pedestrians
    assert len(peds) >= 20
    assert (peds.velocity > 0).any() and (peds.velocity < 0).any()  # both directions
    assert np.unique(np.round(peds.velocity, 3)).size == len(peds)  # each its own speed
    t0, t1 = world.timestamps[0], world.timestamps[60]
    moved = peds.at(t1).centre - peds.at(t0).centre
    speed = np.linalg.norm(moved[1::3], axis=1) / (t1 - t0)  # torso centres
    assert np.all(speed > 0.5)
    # Many of them are in view, as separate objects.
    nb = len(world.scene.boxes)
    prim = world.hits(30).prim
    people = np.unique((prim[prim >= FIRST_OBJECT + nb] - FIRST_OBJECT - nb) // 3)
    assert people.size >= 10
    assert len(get_world(_spec()).scene.pedestrians) == 0


def test_fluid_large_water_animated_independently_of_the_camera():
    world = get_world(_spec("fluid"))
    hits = world.hits(10)
    p = hits.points()
    water = (hits.prim == GROUND) & world.scene.is_water(p[..., 0], p[..., 2])
    assert water.mean() > 0.06  # most of the lower left quarter of the sphere
    # Same camera pose, later time: the water changes, everything else stays put.
    ell = world.ellipsoids(10)
    a = world.shader.shade(hits, ell, float(world.timestamps[10]))
    b = world.shader.shade(hits, ell, float(world.timestamps[10]) + 0.5)
    diff = np.abs(a - b).max(axis=0).reshape(H, W)
    assert diff[~water].max() == 0
    assert np.mean(diff[water] > 0.02) > 0.3


def test_texture_large_texture_poor_regions_but_trackable_somewhere():
    plain = get_world(_spec()).render(30)
    snowy = get_world(_spec("texture")).render(30)
    assert _flat_fraction(snowy) > 0.5
    assert _flat_fraction(plain) < 0.3
    # Some real texture remains in the 360 view (the building row on one side).
    orb = cv2.ORB_create(2000)
    assert len(orb.detect(_gray(snowy).astype(np.uint8), None)) > 300


def test_light_dark_low_contrast_noisy_per_frame():
    plain = get_world(_spec()).render(30)
    dark_world = get_world(_spec("light"))
    dark = dark_world.render(30)
    assert _gray(plain).mean() > 90 and _gray(dark).mean() < 45
    assert _gray(dark).std() < 0.35 * _gray(plain).std()
    clean_world = get_world(_spec("light", noise_sigma=0.0))
    resid = [dark_world.render(i).astype(float) - clean_world.render(i).astype(float) for i in (30, 31)]
    sigma = dark_world.params.noise_sigma * 255
    assert all(abs(r.std() - sigma) < 0.25 * sigma for r in resid)
    assert abs(np.corrcoef(resid[0].ravel(), resid[1].ravel())[0, 1]) < 0.05  # fresh noise every frame
    np.testing.assert_array_equal(dark_world.render(30), dark)  # but deterministic


def test_speed_fast_camera_motion():
    _, walk = trajectory(_spec())
    _, fast = trajectory(_spec("speed"))
    v = lambda p: np.linalg.norm(np.diff(p[:, :3, 3], axis=0), axis=1).mean() * 30  # noqa: E731
    assert v(walk) < 2.0 and v(fast) > 8.0
    # The image changes much more between consecutive frames.
    wf, ff = get_world(_spec()), get_world(_spec("speed"))
    d_walk = np.abs(_gray(wf.render(40)) - _gray(wf.render(41))).mean()
    d_fast = np.abs(_gray(ff.render(40)) - _gray(ff.render(41))).mean()
    assert d_fast > 1.5 * d_walk


def test_ego_object_rigidly_attached_to_the_camera():
    world = get_world(_spec("ego"))
    f0, h0 = world.render(0, return_hits=True)
    f1, h1 = world.render(60, return_hits=True)
    ego = h0.prim == EGO
    np.testing.assert_array_equal(ego, h1.prim == EGO)
    assert 0.1 < ego.mean() < 0.45 and not ego[: H // 2].any()  # below the horizon
    np.testing.assert_array_equal(f0[ego], f1[ego])  # fixed in the rig frame, pixel for pixel
    assert np.abs(f0[~ego].astype(int) - f1[~ego]).mean() > 5  # while the world moves
    # Its hit points move with the rig: constant in rig coordinates.
    _, poses = trajectory(world.spec)
    rig = [(np.linalg.inv(poses[i]) @ np.c_[h.points()[ego], np.ones(ego.sum())].T)[:3] for i, h in ((0, h0), (60, h1))]
    assert np.abs(rig[0] - rig[1]).max() < 1e-3


@pytest.mark.parametrize("tags", [("crowd", "ego", "fluid", "light", "speed", "texture")])
def test_tags_combine(tags):
    world = get_world(_spec(*tags))
    frame, hits = world.render(45, return_hits=True)
    nb = len(world.scene.boxes)
    assert (hits.prim == EGO).any() and (hits.prim >= FIRST_OBJECT + nb).any()
    assert world.scene.water_offset is not None and world.scene.snow and world.scene.flat_sky
    assert _gray(frame).mean() < 45
    _, poses = trajectory(world.spec)
    assert np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1).mean() * 30 > 8
