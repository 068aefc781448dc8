"""The projection core, checked against evidence this code did not produce:
OpenCV feature matches on a real photo, a synthetic test room with objects on
the axes and grid lines every 15 degrees, py360convert, a rolled panorama for
the seam, and a 4x4-supersampled reference for aliasing."""

import cv2
import numpy as np
import pytest

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.geometry.camera import (
    equirect_pixels_from_rays,
    intrinsics_from_hfov,
    minification,
    pixel_grid,
    rays_from_pinhole_pixels,
    scale_intrinsics,
)
from orbit_dataset.geometry.rotations import random_rotations, rotation_from_ypr
from orbit_dataset.media.images import read_image
from orbit_dataset.render.maps import MAP_TOLERANCE_PX, chroma_maps
from orbit_dataset.render.perspective import (
    LIGHT_SUPERSAMPLE_MAX_RHO,
    Projector,
    YUV420Projector,
    render_perspective,
)
from orbit_dataset.render.source import EquirectSource


def psnr(a, b):
    mse = np.mean((np.asarray(a, float) - np.asarray(b, float)) ** 2)
    return 10 * np.log10(255.0**2 / max(mse, 1e-12))


@pytest.fixture(scope="module")
def pano(real360):
    img = read_image(real360("pannellum_examplepano.jpg"))
    return cv2.resize(img, (2048, 1024), interpolation=cv2.INTER_AREA)


@pytest.fixture(scope="module")
def room(real360):
    return read_image(real360("gvr_testRoom1_2kMono.jpg"))


def sift_matches(a, b):
    sift = cv2.SIFT_create(nfeatures=4000)
    ka, da = sift.detectAndCompute(cv2.cvtColor(a, cv2.COLOR_RGB2GRAY), None)
    kb, db = sift.detectAndCompute(cv2.cvtColor(b, cv2.COLOR_RGB2GRAY), None)
    pairs = cv2.BFMatcher(cv2.NORM_L2).knnMatch(da, db, k=2)
    good = [m for m, n in pairs if m.distance < 0.75 * n.distance]
    pa = np.float64([ka[m.queryIdx].pt for m in good])
    pb = np.float64([kb[m.trainIdx].pt for m in good])
    return pa, pb


def apply_h(H, pts):
    p = np.c_[pts, np.ones(len(pts))] @ H.T
    return p[:, :2] / p[:, 2:]


@pytest.mark.parametrize(
    "view1, view2",
    [
        ((10, 5, 0, 90, (640, 360)), (35, -8, 6, 70, (512, 384))),
        ((170, 0, 0, 60, (384, 512)), (-170, 12, -10, 75, (360, 640))),  # across the +-180 seam
    ],
)
def test_two_views_related_by_stored_homography(pano, view1, view2):
    """OpenCV SIFT + findHomography on two renders agrees with K2 R_2from1 K1^-1."""
    (y1, p1, r1, f1, s1), (y2, p2, r2, f2, s2) = view1, view2
    K1, K2 = intrinsics_from_hfov(*s1, f1), intrinsics_from_hfov(*s2, f2)
    R1, R2 = rotation_from_ypr(y1, p1, r1), rotation_from_ypr(y2, p2, r2)
    img1 = render_perspective(pano, R1, K1, *s1)
    img2 = render_perspective(pano, R2, K2, *s2)
    view2_from_view1 = R2.T @ R1
    H_pred = K2 @ view2_from_view1 @ np.linalg.inv(K1)
    pa, pb = sift_matches(img1, img2)
    H_est, inliers = cv2.findHomography(pa, pb, cv2.RANSAC, 1.0)
    inl = inliers.ravel().astype(bool)
    assert inl.sum() > 100
    transfer = np.linalg.norm(apply_h(H_pred, pa[inl]) - pb[inl], axis=1)
    assert np.median(transfer) < 0.5
    # and OpenCV's own homography agrees with the stored one over the image
    grid = pixel_grid(*s1).reshape(-1, 2)[::53]
    assert np.median(np.linalg.norm(apply_h(H_est, grid) - apply_h(H_pred, grid), axis=1)) < 0.5


def blob_centroid(img, colour, tol=60):
    d = np.abs(img.astype(int) - np.array(colour)).sum(-1)
    ys, xs = np.nonzero(d < tol)
    assert len(xs) > 50, f"no {colour} blob in view"
    return xs.mean(), ys.mean()


@pytest.mark.parametrize(
    "yaw, pitch, colour",
    [
        (0, 0, (0, 0, 255)),  # blue sphere ahead
        (90, 0, (255, 0, 0)),  # red sphere a quarter turn right
        (0, 90, (0, 255, 0)),  # bright green above (north pole)
    ],
)
def test_room_objects_on_axes(room, yaw, pitch, colour):
    img = render_perspective(room, rotation_from_ypr(yaw, pitch, 0), intrinsics_from_hfov(640, 360, 90), 640, 360)
    x, y = blob_centroid(img, colour)
    assert abs(x - 319.5) < 1.0 and abs(y - 179.5) < 1.0


def test_room_object_off_centre_and_roll_direction(room):
    """The red sphere (centre at lon = +90 deg, angular radius a) seen from yaw = 70:
    its silhouette spans cx + f tan(20 - a) .. cx + f tan(20 + a) on the centre row.
    Rolled by 30 deg, the image turns counter-clockwise about the principal point."""
    K = intrinsics_from_hfov(640, 360, 90)
    centred = render_perspective(room, rotation_from_ypr(90, 0, 0), K, 640, 360)
    red = lambda img: np.abs(img.astype(int) - [255, 0, 0]).sum(-1) < 200
    cols = np.nonzero(red(centred)[180])[0]
    alpha = np.degrees(np.arctan((cols.max() - cols.min() + 1) / 2 / 320))
    side = render_perspective(room, rotation_from_ypr(70, 0, 0), K, 640, 360)
    cols = np.nonzero(red(side)[180])[0]
    assert cols.min() - 0.5 == pytest.approx(319.5 + 320 * np.tan(np.radians(20 - alpha)), abs=1.0)
    assert cols.max() + 0.5 == pytest.approx(319.5 + 320 * np.tan(np.radians(20 + alpha)), abs=1.0)
    x0, y0 = blob_centroid(side, (255, 0, 0))
    x1, y1 = blob_centroid(render_perspective(room, rotation_from_ypr(70, 0, 30), K, 640, 360), (255, 0, 0))
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    dx, dy = x0 - 319.5, y0 - 179.5
    # counter-clockwise on screen (y down): (dx, dy) -> (c dx + s dy, -s dx + c dy)
    assert np.hypot(x1 - 319.5 - (c * dx + s * dy), y1 - 179.5 - (-s * dx + c * dy)) < 1.0


def test_room_grid_lines_at_15_degrees(room):
    """Meridians project to vertical lines at cx + f tan(lon - yaw) when pitch = roll = 0.
    (The room's lines are drawn within ~0.3 source px, ~0.3 output px here, of the ideal.)"""
    K = intrinsics_from_hfov(640, 360, 90)
    img = render_perspective(room, rotation_from_ypr(-22.5, 0, 0), K, 640, 360).astype(float).mean(-1)
    rows = img[40:100]  # the grey upper wall
    for lon in (-30.0, -15.0):
        u = 319.5 + K[0, 0] * np.tan(np.radians(lon + 22.5))
        lo = int(round(u)) - 5
        profile = rows[:, lo : lo + 11].mean(0)
        weights = np.clip(profile - np.median(profile), 0, None)
        centre = lo + (weights * np.arange(11)).sum() / weights.sum()
        assert centre == pytest.approx(u, abs=0.5)


def test_matches_py360convert(pano):
    import py360convert as py360
    K = intrinsics_from_hfov(320, 240, 90)
    vfov = np.degrees(2 * np.arctan(np.tan(np.radians(45)) * 240 / 320))
    for yaw, pitch, roll in ((30, 0, 0), (-100, 25, 10), (0, 90, 0)):
        ours = render_perspective(pano, rotation_from_ypr(yaw, pitch, roll), K, 320, 240, antialias=False)
        theirs = py360.e2p(pano, fov_deg=(90, vfov), u_deg=yaw, v_deg=pitch, out_hw=(240, 320), in_rot_deg=roll)
        g1, g2 = (cv2.cvtColor(x, cv2.COLOR_RGB2GRAY).astype(np.float64) for x in (ours, theirs))
        (dx, dy), _ = cv2.phaseCorrelate(g1, g2)
        assert np.hypot(dx, dy) < 0.5  # py360convert's pixel grid differs from ours by a fraction of a pixel
        assert psnr(ours, theirs) > 28


def test_seam_matches_rolled_panorama(pano):
    """A view straight across lon = +-180 equals the same view of the panorama rolled by half a turn."""
    rolled = np.roll(pano, pano.shape[1] // 2, axis=1)
    K = intrinsics_from_hfov(640, 360, 100)
    for antialias in (False, True):
        across = render_perspective(pano, rotation_from_ypr(180, 5, 3), K, 640, 360, antialias)
        centred = render_perspective(rolled, rotation_from_ypr(0, 5, 3), K, 640, 360, antialias)
        diff = np.abs(across.astype(int) - centred)
        assert diff.max() <= 2 and diff.mean() < 0.05
        # no black or duplicated column at the seam (the middle of the view)
        mid = across[:, 300:340].astype(int)
        assert mid.mean(axis=(0, 2)).min() > 10
        assert np.abs(np.diff(mid, axis=1)).sum(axis=(0, 2)).min() > 0


def test_pole_view_matches_exact_reference(pano):
    """Looking straight up/down: cells near the pole are computed per pixel, and every
    pixel agrees with float64 geometry within the map tolerance."""
    K = intrinsics_from_hfov(512, 384, 100)
    for pitch in (90, -85, 60):
        R = rotation_from_ypr(33, pitch, 0)
        maps = Projector(K, 512, 384, antialias=False).maps(R, 2048, 1024)
        assert maps.n_exact > 0
        rays = rays_from_pinhole_pixels(pixel_grid(512, 384), K) @ R.T
        ref = equirect_pixels_from_rays(rays, 2048, 1024)
        dx = (maps.map_x - ref[..., 0] + 1024) % 2048 - 1024
        dy = maps.map_y - np.clip(ref[..., 1], 0, 1023)
        assert (np.hypot(dx, dy) / 2.0**maps.lod).max() < MAP_TOLERANCE_PX * 1.5
        assert maps.map_x.min() >= -0.5 and maps.map_x.max() < 2048 - 0.5


def test_coarse_maps_within_tolerance():
    """Random views: the coarse-grid maps stay within MAP_TOLERANCE_PX output pixels of exact float64 maps."""
    rng = np.random.default_rng(0)
    for i, R in enumerate(random_rotations(12, seed=7)):
        w, h = [(640, 360), (360, 640), (512, 384), (384, 512)][i % 4]
        K = intrinsics_from_hfov(w, h, rng.uniform(30, 120))
        maps = Projector(K, w, h).maps(R, 3840, 1920)
        rays = rays_from_pinhole_pixels(pixel_grid(w, h), K) @ R.T
        ref = equirect_pixels_from_rays(rays, 3840, 1920)
        err = np.hypot((maps.map_x - ref[..., 0] + 1920) % 3840 - 1920, maps.map_y - np.clip(ref[..., 1], 0, 1919))
        rho = 2.0 ** maps.lod
        assert (err / rho).max() < MAP_TOLERANCE_PX * 1.5 + 1e-3


def test_supersampled_maps_within_tolerance():
    """The anti-aliased path's own (1.5x or 2x) maps: coarser grids are tried first and kept only
    where they are accurate, so every view, whichever grid it ends on, stays within tolerance."""
    rng = np.random.default_rng(1)
    grids, factors = set(), set()
    for i, R in enumerate(random_rotations(16, seed=11)):
        w, h = [(640, 360), (360, 640), (512, 384), (384, 512)][i % 4]
        hfov = rng.uniform(60, 120)
        K = intrinsics_from_hfov(w, h, hfov)
        ss, maps = Projector(K, w, h).plan(R, 3840, 1920)
        lat = np.arcsin(-R[1, 2])  # of the optical axis, R's third column (y down)
        assert ss == (1.5 if minification(3840, w, hfov) / np.cos(lat) <= LIGHT_SUPERSAMPLE_MAX_RHO else 2.0)
        factors.add(ss)
        grids.add(maps.coarse[0] if maps.coarse else "exact")
        sw, sh = round(w * ss), round(h * ss)
        assert maps.map_x.shape == (sh, sw)
        rays = rays_from_pinhole_pixels(pixel_grid(sw, sh), scale_intrinsics(K, ss)) @ R.T
        ref = equirect_pixels_from_rays(rays, 3840, 1920)
        err = np.hypot((maps.map_x - ref[..., 0] + 1920) % 3840 - 1920, maps.map_y - np.clip(ref[..., 1], 0, 1919))
        # the tolerance in output pixels is ss times as many supersampled pixels
        assert (err / 2.0**maps.lod).max() < ss * MAP_TOLERANCE_PX * 1.5 + 1e-3
    assert factors == {1.5, 2.0} and len(grids) >= 3  # coarse and finer grids (or exact cells) were exercised


def test_chroma_maps_from_luma_grid_match_direct_chroma_maps():
    K = intrinsics_from_hfov(640, 360, 100)
    R = rotation_from_ypr(-150, 20, 8)
    luma = Projector(K, 640, 360, antialias=False).maps(R, 3840, 1920)
    derived = chroma_maps(luma, 320, 180, 1920, 960)
    direct = Projector(scale_intrinsics(K, 0.5), 320, 180, antialias=False).maps(R, 1920, 960)
    dx = (derived.map_x - direct.map_x + 960) % 1920 - 960
    assert np.abs(dx).max() < 0.05 and np.abs(derived.map_y - direct.map_y).max() < 0.05
    # from a 2x supersampled luma grid to chroma at its own size
    luma2 = Projector(scale_intrinsics(K, 2), 1280, 720, antialias=False).maps(R, 3840, 1920)
    derived = chroma_maps(luma2, 320, 180, 1920, 960, factor=4)
    dx = (derived.map_x - direct.map_x + 960) % 1920 - 960
    assert np.abs(dx).max() < 0.05 and np.abs(derived.map_y - direct.map_y).max() < 0.05
    np.testing.assert_allclose(derived.lod, direct.lod, atol=1e-3)


def high_frequency_pattern(w=3840, h=1920):
    noise = np.random.default_rng(0).integers(0, 256, (h, w), dtype=np.uint8)
    return cv2.GaussianBlur(noise, (0, 0), 0.7)


def supersampled_reference(src, R, K, w, h, factor=4):
    """4x4 supersampling with float64 maps straight from the geometry module, box-filtered down."""
    Ks = scale_intrinsics(K, factor)
    rays = rays_from_pinhole_pixels(pixel_grid(w * factor, h * factor), Ks) @ R.T
    uv = equirect_pixels_from_rays(rays, src.shape[1], src.shape[0]).astype(np.float32)
    big = cv2.remap(src, uv[..., 0], np.clip(uv[..., 1], 0, src.shape[0] - 1), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_WRAP)
    return cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)


def test_antialiasing_against_supersampled_reference():
    """A 120 deg view minifies a 3840 source ~3.3x: bilinear aliases, the mip path does not."""
    src = high_frequency_pattern()
    K = intrinsics_from_hfov(640, 360, 120)
    R = rotation_from_ypr(40, 10, 2)
    ref = supersampled_reference(src, R, K, 640, 360)
    plain = render_perspective(src, R, K, 640, 360, antialias=False)
    aa = render_perspective(src, R, K, 640, 360, antialias=True)
    assert psnr(plain, ref) < 32
    assert psnr(aa, ref) >= 38


def test_light_supersampling_meets_the_quality_goal():
    """A 90 deg view at 640 px (1.9 source px per output px at its centre, looking at the horizon)
    takes the lighter 1.5x supersampling while its axis stays within 35 deg of the horizon, and
    still scores >= 38 dB against the 4x4 reference (bilinear: ~33); looking further up or down
    widens the footprint by 1 / cos(latitude): 1.5x would fall below 38 dB, so 2x is used."""
    src = high_frequency_pattern()
    K = intrinsics_from_hfov(640, 360, 90)
    assert Projector(K, 640, 360).supersample_factor(1920) == 1.5
    assert Projector(K, 640, 360, max_latitude_deg=35).supersample_factor(1920) == 1.5
    assert Projector(K, 640, 360, max_latitude_deg=45).supersample_factor(1920) == 2.0
    assert Projector(intrinsics_from_hfov(640, 360, 120), 640, 360).supersample_factor(1920) == 2.0
    for pitch in (10, 35, 45, 60):
        R = rotation_from_ypr(40, pitch, 2)
        ref = supersampled_reference(src, R, K, 640, 360)
        assert psnr(render_perspective(src, R, K, 640, 360, antialias=False), ref) < 34
        assert psnr(render_perspective(src, R, K, 640, 360, antialias=True), ref) >= 38, pitch
        if pitch == 60:
            assert psnr(Projector(K, 640, 360, max_latitude_deg=0).render(src, R), ref) < 37


def test_clip_latitude_sets_one_factor_for_the_whole_clip():
    from orbit_dataset.render.perspective import max_axis_latitude_deg

    R = rotation_from_ypr(np.array([0.0, 50.0, -120.0]), np.array([5.0, -41.5, 20.0]), np.array([0.0, 10.0, -5.0]))
    assert max_axis_latitude_deg(R) == pytest.approx(41.5)
    assert max_axis_latitude_deg(R[0]) == pytest.approx(5.0)
    K = intrinsics_from_hfov(640, 360, 90)
    for bad in (95, -1, True, "30", float("nan")):
        with pytest.raises(InvalidInputError, match="max_latitude_deg"):
            Projector(K, 640, 360, max_latitude_deg=bad)
    assert Projector(K, 640, 360, max_latitude_deg=np.int64(30)).supersample_factor(1920) == 1.5
    # without a clip-wide latitude, each view uses its own
    assert Projector(K, 640, 360).supersample_factor(1920, rotation_from_ypr(10, 60, 0)) == 2.0
    assert Projector(K, 640, 360).supersample_factor(1920, rotation_from_ypr(10, 20, 0)) == 1.5


def _level_image(src: EquirectSource, level: int, map_x, map_y):
    """Mip level ``level`` of ``src`` sampled bilinearly at level-0 coordinates (plain cv2, whole frame),
    at the renderer's sample positions: rounded to 1/32 of a level pixel (OpenCV's own convertMaps)."""
    img, s = src.level(level), np.float32(1.0 / 2**level)
    m1, m2 = cv2.convertMaps(map_x * s, np.minimum(map_y * s, np.float32(img.shape[0] - 1)), cv2.CV_16SC2)
    return cv2.remap(img, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP).astype(np.float64)


def test_brilinear_lod_keeps_each_level_alone_near_it():
    from orbit_dataset.render.perspective import LOD_PURE, _narrow

    assert 0 < LOD_PURE < 0.5
    lod = np.linspace(0, 4, 4001, dtype=np.float32)
    # independent: piecewise linear through (k + LOD_PURE, k) and (k + 1 - LOD_PURE, k + 1)
    knots = np.array([[k + LOD_PURE, k + 1 - LOD_PURE] for k in range(4)]).ravel()
    values = np.array([[k, k + 1] for k in range(4)], float).ravel()
    expected = np.interp(lod, knots, values)
    np.testing.assert_allclose(_narrow(lod.copy()), expected, atol=1e-5)
    np.testing.assert_allclose([_narrow(float(x)) for x in lod[::37]], expected[::37], atol=1e-6)
    assert np.all(np.diff(_narrow(lod.copy())) >= 0)


def test_brilinear_sampling_equals_a_whole_frame_reference():
    """Levels sampled only in the rectangles where their weight is non-zero, blended in sequence,
    equal the per-pixel blend of whole-frame level images at the narrowed lod."""
    from orbit_dataset.render.perspective import LOD_BIAS, LOD_PURE

    img = high_frequency_pattern(1920, 960)
    K = intrinsics_from_hfov(320, 180, 110)
    proj = Projector(K, 320, 180)
    R = rotation_from_ypr(30, 60, 5)  # towards the pole: the footprint spans several levels
    maps = proj.maps(R, 1920, 960)
    src = EquirectSource(img)
    got = proj._direct.sample(src, maps, LOD_BIAS).astype(np.float64)
    lod = np.clip(maps.lod - LOD_BIAS, 0, src.max_level)
    knots = np.array([[k + LOD_PURE, k + 1 - LOD_PURE] for k in range(src.max_level)]).ravel()
    g = np.interp(lod, knots, np.array([[k, k + 1] for k in range(src.max_level)], float).ravel())
    k = np.floor(g).astype(int)
    f = g - k
    assert np.ptp(k) >= 2
    ref = np.zeros_like(g)
    for i in range(k.min(), k.max() + 2):
        weight = np.where(k == i, 1 - f, 0.0) + np.where(k + 1 == i, f, 0.0)
        if weight.any():
            ref += weight * _level_image(src, i, maps.map_x, maps.map_y)
    err = np.abs(got - ref)
    assert err.max() <= 2.0 and err.mean() < 0.5


def test_footprint_just_past_a_level_uses_that_level_alone():
    """A 90 deg chroma view (320 px from a 1920-wide plane) slightly exceeds level 0's range at
    its bottom edge: brilinear keeps it on level 0 (no level 1 is built), as bilinear sampling."""
    from orbit_dataset.render.perspective import LOD_BIAS, LOD_PURE

    img = high_frequency_pattern(1920, 960)
    proj = Projector(intrinsics_from_hfov(320, 180, 90), 320, 180)
    R = rotation_from_ypr(40, 10, 2)
    maps = proj.maps(R, 1920, 960)
    assert 0 < maps.lod.max() - LOD_BIAS < LOD_PURE
    src = EquirectSource(img)
    got = proj._direct.sample(src, maps, LOD_BIAS)
    assert len(src._levels) == 1
    np.testing.assert_array_equal(got, _level_image(src, 0, maps.map_x, maps.map_y).astype(np.uint8))


def test_supersample_shrink_is_centred_and_blockwise_exact():
    """Filtering a supersampled image down keeps each output pixel centred where it belongs (a
    ramp over the supersamples comes out as the ramp at the output pixel centres), and a block
    on multiples of the factor's period gives the same pixels alone as inside the whole image
    (levels are sampled and filtered in rectangles)."""
    from orbit_dataset.render.perspective import _shrink

    for factor, period in ((1.5, 3), (2.0, 2)):
        i = np.arange(48 * period, dtype=np.float32)
        ramp = np.add.outer(0.25 * i, 0.5 * i[: 24 * period]).T.copy()  # value 0.5 row + 0.25 col
        out = _shrink(ramp, factor)
        r, c = np.mgrid[0 : out.shape[0], 0 : out.shape[1]].astype(np.float64)
        # output pixel j sits at supersample coordinate factor * (j + 0.5) - 0.5
        expected = 0.5 * (factor * (r + 0.5) - 0.5) + 0.25 * (factor * (c + 0.5) - 0.5)
        np.testing.assert_allclose(out, expected, atol=1e-4)
        img = np.random.default_rng(5).integers(0, 256, (30 * period, 40 * period), dtype=np.uint8)
        whole = _shrink(img, factor)
        block = np.s_[4 * period : 20 * period, 6 * period : 30 * period]
        part = _shrink(img[block], factor)
        o = lambda k: round(k * period / factor)  # noqa: E731
        np.testing.assert_array_equal(part, whole[o(4) : o(20), o(6) : o(30)])


def test_magnified_view_stays_sharp(pano):
    """When every pixel magnifies the source, anti-aliasing changes nothing (no blur)."""
    K = intrinsics_from_hfov(640, 360, 30)  # 2048 source: 0.27 source px per output px
    R = rotation_from_ypr(-20, 5, 0)
    assert np.array_equal(render_perspective(pano, R, K, 640, 360, True), render_perspective(pano, R, K, 640, 360, False))


def test_mip_levels_built_by_rows_equal_whole_frame_levels():
    """Levels are computed band by band as views ask for rows; whatever the order, every row
    equals a pyrDown of the whole frame (wrap-padded), so renders do not depend on which clip came first."""
    rng = np.random.default_rng(3)
    frame = rng.integers(0, 256, (256, 512), dtype=np.uint8)
    ref = [frame]  # whole-frame pyrDowns of the wrap-padded level, independent of the seam fix-up
    for _ in range(EquirectSource(frame).max_level):
        w = ref[-1].shape[1]
        ref.append(cv2.pyrDown(cv2.copyMakeBorder(ref[-1], 0, 0, 2, 2, cv2.BORDER_WRAP))[:, 1 : 1 + w // 2])
    for _ in range(5):
        src = EquirectSource(frame)
        for _ in range(6):
            k = int(rng.integers(1, src.max_level + 1))
            h = 256 >> k
            r0 = int(rng.integers(0, h))
            r1 = int(rng.integers(r0 + 1, h + 1))
            np.testing.assert_array_equal(src.level(k, (r0, r1))[r0:r1], ref[k][r0:r1])
        for k in range(1, src.max_level + 1):  # the rest, gaps between bands included
            np.testing.assert_array_equal(src.level(k), ref[k])


def test_deterministic(pano):
    K = intrinsics_from_hfov(512, 384, 110)
    R = rotation_from_ypr(12.3, -20.1, 4.5)
    a = render_perspective(pano, R, K, 512, 384)
    b = Projector(K, 512, 384).render(EquirectSource(pano.copy()), R)
    assert a.tobytes() == b.tobytes()


def test_yuv420_path_matches_rgb_path(pano):
    yuv = cv2.cvtColor(pano, cv2.COLOR_RGB2YUV_I420)
    H, W = pano.shape[:2]
    y, u, v = yuv[:H], yuv[H : H + H // 4].reshape(H // 2, W // 2), yuv[H + H // 4 :].reshape(H // 2, W // 2)
    K = intrinsics_from_hfov(640, 360, 80)
    R = rotation_from_ypr(-60, 15, 5)
    for antialias in (False, True):
        yo, uo, vo = YUV420Projector(K, 640, 360, antialias).render((y, u, v), R)
        rgb = cv2.cvtColor(np.concatenate([yo, uo.reshape(-1, 640), vo.reshape(-1, 640)]), cv2.COLOR_YUV2RGB_I420)
        assert psnr(rgb, render_perspective(pano, R, K, 640, 360, antialias)) > 35


def test_bad_inputs_are_named():
    with pytest.raises(InvalidInputError, match="at least 2x2"):
        EquirectSource(np.zeros((1, 150, 3), np.uint8))
    assert EquirectSource(np.zeros((100, 150, 3), np.uint8)).width == 150  # any ratio is the whole sphere
    with pytest.raises(InvalidInputError, match="uint8"):
        EquirectSource(np.zeros((100, 200, 3), np.float32))
    with pytest.raises(ValueError, match="rig_from_view"):
        Projector.from_hfov(64, 32, 90).render(np.zeros((32, 64, 3), np.uint8), np.eye(3) * 2)
