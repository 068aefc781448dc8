"""Geometric truth of the synthetic world.

Known scene points (marker-disc centres, world metres) are projected with the
stored trajectory and the projection core (world -> rig by inverse(world_from_rig),
then ``equirect_pixels_from_rays``), and found where the renderer put them:

* in the rendered image: the intensity centroid of the white marker disc (the
  image is the independent evidence), to well under half a pixel;
* in the renderer's own hit-point buffer: the sub-pixel location where the
  interpolated ray hits equal the point, and the hit point at the projected pixel.
"""

from __future__ import annotations

import numpy as np
import pytest

from orbit_dataset.geometry.camera import equirect_pixels_from_rays, pixel_grid, rays_from_equirect_pixels
from orbit_dataset.geometry.rotations import invert_pose
from orbit_dataset.synthetic import trajectory
from orbit_dataset.synthetic.spec import SyntheticWorldSpec
from orbit_dataset.synthetic.world import get_world, locate_scene_points, scene_points

SPEC = SyntheticWorldSpec(name="geom", seed=3, width=1024, height=512, n_frames=60)
FRAMES = (0, 29, 59)


def _project(spec, i, points):
    """(M, 2) pixels and (M, 3) rig-frame points from the stored trajectory and the projection core."""
    _, world_from_rig = trajectory(spec)
    rig_from_world = invert_pose(world_from_rig[i])
    rig = points @ rig_from_world[:3, :3].T + rig_from_world[:3, 3]
    return equirect_pixels_from_rays(rig, spec.width, spec.height), rig


def _disc_centroid(gray, rays, direction, radius_angle):
    """Intensity centroid (u, v) of the pixels within ``radius_angle`` of ``direction`` (rig frame)."""
    h, w = gray.shape
    cos = np.einsum("hwk,k->hw", rays, direction)
    mask = cos > np.cos(radius_angle)
    v, u = np.nonzero(mask)
    # Unwrap columns across the seam relative to the first one.
    u = np.where(u - u[0] > w / 2, u - w, np.where(u[0] - u > w / 2, u + w, u)).astype(float)
    wgt = gray[mask].astype(float)
    return np.array([np.sum(wgt * u) / wgt.sum(), np.sum(wgt * v) / wgt.sum()])


@pytest.fixture(scope="module")
def rendered():
    world = get_world(SPEC)
    return {i: world.render(i, return_hits=True) for i in FRAMES}


def test_marker_discs_are_rendered_at_the_projected_pixel(rendered):
    world = get_world(SPEC)
    points = scene_points(SPEC)
    radii = world.scene.marker_radii
    assert points.shape[1] == 3 and len(points) >= 20
    rays = rays_from_equirect_pixels(pixel_grid(SPEC.width, SPEC.height), SPEC.width, SPEC.height)
    pix_angle = np.pi / SPEC.height
    _, world_from_rig = trajectory(SPEC)
    checked, errors = 0, []
    for i in FRAMES:
        frame, _ = rendered[i]
        gray = frame.astype(float).mean(axis=2)
        uv, rig = _project(SPEC, i, points)
        located = locate_scene_points(SPEC, i, points)
        dist = np.linalg.norm(rig, axis=1)
        # Facing the camera (the marker walls are x = const) and at least 3 px in radius.
        view = (points - world_from_rig[i][:3, 3]) / dist[:, None]
        good = located.visible & (np.abs(view[:, 0]) > 0.8) & (radii / dist / pix_angle > 3.0)
        for k in np.flatnonzero(good):
            c = _disc_centroid(gray, rays, rig[k] / dist[k], 1.3 * radii[k] / dist[k])
            err = c - uv[k]
            err[0] = (err[0] + SPEC.width / 2) % SPEC.width - SPEC.width / 2
            errors.append(np.hypot(*err))
            checked += 1
    assert checked >= 5, "too few markers facing the camera"
    assert max(errors) < 0.3, errors
    assert np.median(errors) < 0.1, errors


def test_hit_buffer_finds_known_points_where_the_projection_puts_them(rendered):
    points = scene_points(SPEC)
    boxes = get_world(SPEC).scene.boxes
    owner = np.flatnonzero(boxes.marker_radius > 0)
    centre_x = (boxes.lo[owner, 0] + boxes.hi[owner, 0]) / 2
    inward = np.zeros_like(points)
    inward[:, 0] = 0.5 * np.sign(centre_x - points[:, 0])
    n_vis = 0
    for i in FRAMES:
        _, hits = rendered[i]
        uv, rig = _project(SPEC, i, points)
        located = locate_scene_points(SPEC, i, points)
        vis = located.visible
        n_vis += vis.sum()
        du = (located.uv[:, 0] - uv[:, 0] + SPEC.width / 2) % SPEC.width - SPEC.width / 2
        dv = located.uv[:, 1] - uv[:, 1]
        err = np.hypot(du, dv)
        _, world_from_rig = trajectory(SPEC)
        facing = np.abs(points[:, 0] - world_from_rig[i][0, 3]) / np.linalg.norm(rig, axis=1)
        frontal = vis & (facing > 0.5)
        # Sub-pixel agreement: to 1/100 px on walls seen within 60 degrees of head-on, to 1/10 px
        # at grazing views (where a pixel's footprint on the wall is a metre).
        assert err[frontal].max() < 0.01 and err[vis].max() < 0.1
        assert located.residual_m[frontal].max() < 1e-3
        # The hit point stored at the nearest pixel of the projection is within one pixel
        # footprint of the point.
        r, c = np.rint(uv[vis, 1]).astype(int), np.rint(uv[vis, 0]).astype(int) % SPEC.width
        p = hits.points()[r, c]
        footprint = np.linalg.norm(rig[vis], axis=1) * np.pi / SPEC.height
        gap = np.linalg.norm(p - points[vis], axis=1)
        assert np.all(gap < 2.0 * footprint / np.maximum(np.abs(hits.dirs[0][r, c]), 0.2))
        # The same points 0.5 m inside their buildings (hidden behind the wall) are not visible.
        assert not locate_scene_points(SPEC, i, points[vis] + inward[vis]).visible.any()
    assert n_vis >= 20


def test_scene_points_are_on_box_faces():
    scene = get_world(SPEC).scene
    pts = scene.markers
    owner = np.flatnonzero(scene.boxes.marker_radius > 0)
    lo, hi = scene.boxes.lo[owner], scene.boxes.hi[owner]
    on_x_face = np.minimum(np.abs(pts[:, 0] - lo[:, 0]), np.abs(pts[:, 0] - hi[:, 0]))
    assert on_x_face.max() < 1e-9
    assert np.all((pts[:, 1:] > lo[:, 1:]) & (pts[:, 1:] < hi[:, 1:]))
