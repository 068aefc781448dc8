"""Intrinsics, pixel <-> ray maps, view poses and the rig cube faces."""

import numpy as np
import pytest

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.geometry.camera import (
    cube_faces,
    equirect_pixels_from_rays,
    hfov_from_intrinsics,
    intrinsics_from_hfov,
    minification,
    pinhole_pixels_from_rays,
    pixel_grid,
    rays_from_equirect_pixels,
    rays_from_pinhole_pixels,
    scale_intrinsics,
    vfov_from_intrinsics,
    world_from_camera,
)
from orbit_dataset.geometry.rotations import make_pose, random_rotations, rotation_from_ypr


def test_intrinsics_from_hfov():
    K = intrinsics_from_hfov(640, 360, 90)
    np.testing.assert_allclose(K, [[320, 0, 319.5], [0, 320, 179.5], [0, 0, 1]])
    K = intrinsics_from_hfov(512, 384, 60)
    assert K[0, 0] == pytest.approx(256 / np.tan(np.radians(30)))
    assert hfov_from_intrinsics(K, 512) == pytest.approx(60)
    # square pixels: vertical FOV follows from the aspect ratio
    assert np.tan(np.radians(vfov_from_intrinsics(K, 384)) / 2) == pytest.approx(np.tan(np.radians(30)) * 384 / 512)
    # the image edges (not the edge pixel centres) are at +-HFOV/2
    left_edge = rays_from_pinhole_pixels(np.array([-0.5, 191.5]), K)
    assert np.degrees(np.arctan2(-left_edge[0], left_edge[2])) == pytest.approx(30)


@pytest.mark.parametrize("hfov", [0, -5, 180, np.nan])
def test_intrinsics_rejects_bad_fov(hfov):
    with pytest.raises(InvalidInputError, match="hfov_deg"):
        intrinsics_from_hfov(640, 360, hfov)


def test_pinhole_round_trip():
    K = intrinsics_from_hfov(384, 512, 75)
    grid = pixel_grid(384, 512).reshape(-1, 2)[::97]
    uv = grid + np.random.default_rng(0).uniform(-0.5, 0.5, grid.shape)
    rays = rays_from_pinhole_pixels(uv, K)
    np.testing.assert_allclose(np.linalg.norm(rays, axis=-1), 1)
    np.testing.assert_allclose(pinhole_pixels_from_rays(rays * 7.3, K), uv, atol=1e-9)
    assert np.isnan(pinhole_pixels_from_rays(np.array([0.0, 0.0, -1.0]), K)).all()


def test_equirect_known_pixels():
    W, H = 2048, 1024
    # between the two middle columns and rows: straight ahead
    np.testing.assert_allclose(rays_from_equirect_pixels(np.array([W / 2 - 0.5, H / 2 - 0.5]), W, H), [0, 0, 1], atol=1e-12)
    # a quarter of the width right of centre: +x (lon = +90)
    np.testing.assert_allclose(rays_from_equirect_pixels(np.array([0.75 * W - 0.5, H / 2 - 0.5]), W, H), [1, 0, 0], atol=1e-12)
    # top edge: north pole (-y)
    np.testing.assert_allclose(rays_from_equirect_pixels(np.array([10.0, -0.5]), W, H), [0, -1, 0], atol=1e-12)
    # left edge is lon = -180: straight back
    np.testing.assert_allclose(rays_from_equirect_pixels(np.array([-0.5, H / 2 - 0.5]), W, H), [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(equirect_pixels_from_rays(np.array([1.0, 0, 0]), W, H), [0.75 * W - 0.5, H / 2 - 0.5])


def test_equirect_round_trip():
    W, H = 3840, 1920
    rng = np.random.default_rng(1)
    uv = np.stack([rng.uniform(-0.49, W - 0.51, 5000), rng.uniform(0, H - 1, 5000)], -1)
    np.testing.assert_allclose(equirect_pixels_from_rays(rays_from_equirect_pixels(uv, W, H), W, H), uv, atol=1e-8)


def test_world_from_camera_composition():
    # Known answer, worked by hand: the rig at (1, 2, 3) is turned 90 deg right (its +z faces
    # world +x); the view looks 90 deg right of the rig (yaw 90) and 30 deg up (pitch 30).
    world_from_rig = np.array([[0.0, 0, 1, 1], [0, 1, 0, 2], [-1, 0, 0, 3], [0, 0, 0, 1]])
    pose = world_from_camera(world_from_rig[None], rotation_from_ypr(90, 30, 0))[0]
    np.testing.assert_allclose(pose[:3, 3], [1, 2, 3])  # the view shares the rig's centre
    s, c = 0.5, np.sqrt(3) / 2
    # optical axis: right of world +x is world -z, tilted up (-y) by 30 deg
    np.testing.assert_allclose(pose[:3, 2], [0, -s, -c], atol=1e-12)
    np.testing.assert_allclose(pose[:3, 0], [-1, 0, 0], atol=1e-12)  # image right: world -x
    np.testing.assert_allclose(pose[:3, 1], [0, c, -s], atol=1e-12)  # image down
    # a stack composes pose by pose
    stack = make_pose(random_rotations(5, seed=2), np.arange(15.0).reshape(5, 3))
    many = world_from_camera(stack, rotation_from_ypr(90, 30, 0))
    for i in range(5):
        np.testing.assert_allclose(many[i], world_from_camera(stack[i:i + 1], rotation_from_ypr(90, 30, 0))[0])


def test_cube_faces():
    faces = cube_faces()
    assert [f.name for f in faces] == ["front", "right", "back", "left"]
    axes = np.array([f.rig_from_view @ [0, 0, 1] for f in faces])
    np.testing.assert_allclose(axes, [[0, 0, 1], [1, 0, 0], [0, 0, -1], [-1, 0, 0]], atol=1e-12)
    assert all(f.hfov_deg == 120 for f in faces)
    K = faces[0].intrinsics(512)
    assert hfov_from_intrinsics(K, 512) == pytest.approx(120)


def test_scale_intrinsics_maps_pixel_centres():
    K = intrinsics_from_hfov(640, 360, 70)
    K2 = scale_intrinsics(K, 0.5)
    # chroma pixel j of a 4:2:0 plane sits at luma coordinate 2j + 0.5: same ray
    ray_luma = rays_from_pinhole_pixels(np.array([2 * 37 + 0.5, 2 * 11 + 0.5]), K)
    ray_chroma = rays_from_pinhole_pixels(np.array([37.0, 11.0]), K2)
    np.testing.assert_allclose(ray_luma, ray_chroma, atol=1e-12)
    K4 = scale_intrinsics(K, 4)
    np.testing.assert_allclose(hfov_from_intrinsics(K4, 2560), 70)


def test_minification_formula():
    assert minification(3840, 640, 120) == pytest.approx(3.3, abs=0.01)
