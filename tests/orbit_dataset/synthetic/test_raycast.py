"""Ray caster of the synthetic world: exact hits, and culling windows that never cut anything off."""

from __future__ import annotations

import numpy as np
import pytest

from orbit_dataset.geometry.rotations import make_pose, random_rotations
from orbit_dataset.synthetic.raycast import (
    EGO,
    FIRST_OBJECT,
    GROUND,
    SKY,
    EquirectGrid,
    box_windows,
    cast,
    intersect_ego,
)
from orbit_dataset.synthetic.scene import EGO_ELLIPSOIDS_RIG
from orbit_dataset.synthetic.spec import SyntheticWorldSpec
from orbit_dataset.synthetic.world import get_world


def _brute_box_mask(grid, pose, lo, hi):
    """(H, W) pixels whose ray hits the box, computed without any window."""
    hits = cast(grid, pose, lo[None], hi[None], np.zeros((0, 3)), np.zeros((0, 3)), cull=False)
    return hits.prim == FIRST_OBJECT


def _window_mask(grid, windows):
    m = np.zeros((grid.height, grid.width), bool)
    for r0, r1, c0, c1 in windows:
        m[r0:r1, c0:c1] = True
    return m


def test_box_windows_contain_every_hit_pixel_random_boxes():
    """Random boxes around a randomly rotated rig, across the 180-degree seam and over the poles."""
    grid = EquirectGrid(256, 128)
    rng = np.random.default_rng(0)
    rots = random_rotations(40, seed=1)
    tested = 0
    for k in range(40):
        origin = np.array([0.0, -1.6, 0.0])
        pose = make_pose(rots[k], origin)
        centre = origin + rng.normal(0, 4.0, 3)
        half = rng.uniform(0.1, 3.0, 3)
        lo, hi = centre - half, centre + half
        if np.all((origin > lo) & (origin < hi)):
            continue
        want = _brute_box_mask(grid, pose, lo, hi)
        got = _window_mask(grid, box_windows(grid, pose[:3, :3].T, origin, lo[None], hi[None])[0])
        assert not np.any(want & ~got), f"box {k}: window misses {np.sum(want & ~got)} hit pixels"
        tested += want.any()
    assert tested >= 25


def test_box_over_the_pole_and_across_the_seam():
    grid = EquirectGrid(256, 128)
    pose = np.eye(4)
    above = box_windows(grid, np.eye(3), np.zeros(3), np.array([[-1.0, -5.0, -1.0]]), np.array([[1.0, -4.0, 1.0]]))[0]
    assert above == [(0, above[0][1], 0, 256)]  # north pole: every column, from the top row
    want = _brute_box_mask(grid, pose, np.array([-1.0, -5.0, -1.0]), np.array([1.0, -4.0, 1.0]))
    assert not np.any(want & ~_window_mask(grid, above))
    behind = box_windows(grid, np.eye(3), np.zeros(3), np.array([[-0.5, -0.5, -6.0]]), np.array([[0.5, 0.5, -5.0]]))[0]
    cols = sorted((c0, c1) for _, _, c0, c1 in behind)
    assert len(behind) == 2 and cols[0][0] == 0 and cols[1][1] == 256  # split at the seam
    assert sum(c1 - c0 for c0, c1 in cols) < 64  # and narrow
    want = _brute_box_mask(grid, pose, np.array([-0.5, -0.5, -6.0]), np.array([0.5, 0.5, -5.0]))
    assert want[:, 0].any() and want[:, -1].any()
    assert not np.any(want & ~_window_mask(grid, behind))


@pytest.mark.parametrize("tags", [(), ("crowd", "ego", "fluid"), ("speed", "crowd")])
def test_culling_gives_exactly_the_brute_force_result(tags):
    spec = SyntheticWorldSpec(seed=5, width=256, height=128, n_frames=90, tags=tags)
    world = get_world(spec)
    for i in (0, 44, 89):
        a, b = world.hits(i, cull=True), world.hits(i, cull=False)
        np.testing.assert_array_equal(a.prim, b.prim)
        np.testing.assert_array_equal(a.t, b.t)


def test_hit_points_lie_on_their_primitives():
    spec = SyntheticWorldSpec(seed=6, width=512, height=256, n_frames=30, tags=("crowd",))
    world = get_world(spec)
    hits = world.hits(15)
    p = hits.points()
    ground = hits.prim == GROUND
    assert ground.mean() > 0.2
    assert np.abs(p[ground][:, 1]).max() < 1e-4
    assert np.all(np.isnan(p[hits.prim == SKY]))
    boxes = world.scene.boxes
    nb = len(boxes)
    sel = (hits.prim >= FIRST_OBJECT) & (hits.prim < FIRST_OBJECT + nb)
    k = hits.prim[sel] - FIRST_OBJECT
    q = p[sel]
    lo, hi = boxes.lo[k], boxes.hi[k]
    assert np.all(q >= lo - 1e-3) and np.all(q <= hi + 1e-3)
    on_face = np.minimum(np.abs(q - lo), np.abs(q - hi)).min(axis=1)
    assert on_face.max() < 1e-3
    ell = world.ellipsoids(15)
    sel = hits.prim >= FIRST_OBJECT + nb
    assert sel.sum() > 100  # pedestrians are visible
    e = hits.prim[sel] - FIRST_OBJECT - nb
    f = np.sum(((p[sel] - ell.centre[e]) / ell.radii[e]) ** 2, axis=1)
    # float32 ray casting: ~1e-5 typically, up to ~1e-2 (about a millimetre) at grazing silhouettes.
    assert np.median(np.abs(f - 1)) < 1e-4 and np.abs(f - 1).max() < 3e-2
    # The nearest hit wins: distances are positive and finite except for the sky.
    assert np.all(hits.t[hits.prim != SKY] > 0) and np.all(np.isinf(hits.t[hits.prim == SKY]))


def test_ego_body_is_hit_in_the_rig_frame():
    grid = EquirectGrid(256, 128)
    t = intersect_ego(grid.rays, EGO_ELLIPSOIDS_RIG)
    hit = np.isfinite(t)
    assert 0.1 < hit.mean() < 0.45
    assert not hit[: grid.height // 2].any()  # below the horizon only
    p = (grid.rays * t)[:, hit]
    resid = [np.abs(np.sum(((p - np.array(c)[:, None]) / np.array(r)[:, None]) ** 2, axis=0) - 1)
             for c, r in EGO_ELLIPSOIDS_RIG]
    assert np.minimum(*resid).max() < 1e-3
    spec = SyntheticWorldSpec(seed=6, width=256, height=128, n_frames=10, tags=("ego",))
    hits = get_world(spec).hits(3)
    np.testing.assert_array_equal(hits.prim == EGO, hit)
