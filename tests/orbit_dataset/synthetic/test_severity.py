"""Challenge severities (issue 26): the URL keys, today's physics kept as the unset setting (same
bytes), and "harder means harder" measured with an independent front end (OpenCV SIFT + RANSAC).

The monotonicity tests judge the world's own frames only through OpenCV: SIFT features of 90°
perspective views (cut by the projection core) of frames 5 apart, ratio-tested matches, and the
inliers of RANSAC's essential matrix that moved by at least 1 px (a feature glued to the rig, such
as the ego car's, fits any essential matrix with no rotation, and says nothing about the motion).
"""

from __future__ import annotations

import hashlib

import cv2
import numpy as np
import pytest

from orbit_dataset.errors import SyntheticURLError
from orbit_dataset.geometry.camera import intrinsics_from_hfov, view_rotation
from orbit_dataset.render.perspective import render_perspective
from orbit_dataset.synthetic.raycast import EGO
from orbit_dataset.synthetic.spec import SEVERITY_DOC, SyntheticWorldSpec, parse_synthetic_url
from orbit_dataset.synthetic.world import get_world

#: SHA-256 prefixes of frames 0, 5 and 11 of 256x128 worlds of seed 404, recorded with the renderer
#: before severities existed (commit 0a35fbf): a tag without a severity must render these bytes.
LEGACY = {
    "none": "2874055381500a3795a2e8284da963c8",
    "crowd": "97bdb01c29669691198cd02ebf6c7dd0",
    "ego": "324bd13bbf26ff7a2888b65fef848af6",
    "fluid": "23ce22a5c33cab0ed48e83ac8f6cbb55",
    "light": "1ff4e45dce4093a932e0ea5d0a03d10d",
    "speed": "23f9b04519e552eb97d71775ef2e032c",
    "texture": "088eba7104f872e90d8357978e3ba756",
    "crowd,light": "25ab9b081371aa15cde532413367cad8",
    "ego,speed": "ae1acda7252452785f799dd48bc8d060",
}


@pytest.mark.parametrize("tags", list(LEGACY))
def test_unset_severity_renders_the_legacy_bytes(tags):
    spec = SyntheticWorldSpec(name="legacy", seed=404, width=256, height=128, n_frames=12,
                              tags=() if tags == "none" else tuple(tags.split(",")))
    world = get_world(spec)
    h = hashlib.sha256()
    for i in (0, 5, 11):
        h.update(world.render(i).tobytes())
    assert h.hexdigest()[:32] == LEGACY[tags]


def test_severity_urls_round_trip_and_are_checked():
    url = ("synthetic://s?seed=1&w=256&h=128&fps=30&frames=5&tags=crowd,ego,fluid,light,speed,texture"
           "&crowd=0.5&ego=0.25&fluid=1&light=0.35&texture=0&speed=7.5")
    spec = parse_synthetic_url(url)
    assert (spec.crowd_severity, spec.ego_share, spec.fluid_severity, spec.light_severity,
            spec.texture_severity, spec.speed_mps) == (0.5, 0.25, 1.0, 0.35, 0.0, 7.5)
    assert spec.to_url() == url and SyntheticWorldSpec.from_dict(spec.to_dict()) == spec
    # Written in canonical order whatever order they came in.
    shuffled = "synthetic://s?light=0.35&seed=1&w=256&h=128&fps=30&frames=5&tags=light"
    assert parse_synthetic_url(shuffled).to_url() == "synthetic://s?seed=1&w=256&h=128&fps=30&frames=5&tags=light&light=0.35"
    with pytest.raises(SyntheticURLError, match=r"tag 'light' is not in tags .*add it to tags"):
        parse_synthetic_url("synthetic://s?seed=1&w=256&h=128&fps=30&frames=5&tags=crowd&light=0.3")
    with pytest.raises(SyntheticURLError, match=r"ego_share \(URL key 'ego'\) must lie in \[0.05, 0.32\]"):
        SyntheticWorldSpec(tags=("ego",), ego_share=0.9)
    with pytest.raises(SyntheticURLError, match=r"crowd=.*must be a finite number"):
        parse_synthetic_url("synthetic://s?seed=1&w=256&h=128&fps=30&frames=5&tags=crowd&crowd=lots")
    assert set(SEVERITY_DOC) == {"crowd", "ego", "fluid", "light", "speed", "texture"}


# --------------------------------------------------------------------- harder means harder
W, H, SIZE = 512, 256, 256


def _moving_inliers(spec: SyntheticWorldSpec, pairs=((10, 15), (25, 30))) -> int:
    """Essential-matrix RANSAC inliers (OpenCV) that moved >= 1 px, summed over four 90° views
    (looking 20° down) and the frame pairs."""
    world = get_world(spec)
    K = intrinsics_from_hfov(SIZE, SIZE, 90.0)
    sift, bf = cv2.SIFT_create(), cv2.BFMatcher(cv2.NORM_L2)
    total = 0
    for i, j in pairs:
        fa, fb = world.render(i), world.render(j)
        for yaw in (0.0, 90.0, 180.0, 270.0):
            R = view_rotation(yaw, -20.0, 0.0)
            va, vb = (cv2.cvtColor(render_perspective(f, R, K, SIZE, SIZE), cv2.COLOR_RGB2GRAY) for f in (fa, fb))
            (ka, da), (kb, db) = sift.detectAndCompute(va, None), sift.detectAndCompute(vb, None)
            if da is None or db is None or len(da) < 2 or len(db) < 2:
                continue
            good = [m for m, n in bf.knnMatch(da, db, k=2) if m.distance < 0.8 * n.distance]
            if len(good) < 8:
                continue
            pa = np.float64([ka[m.queryIdx].pt for m in good])
            pb = np.float64([kb[m.trainIdx].pt for m in good])
            try:
                E, mask = cv2.findEssentialMat(pa, pb, K, cv2.RANSAC, 0.999, 1.0)
            except cv2.error:  # a degenerate sample set: no model, no inliers
                continue
            if E is None:
                continue
            moved = np.linalg.norm(pa - pb, axis=1) >= 1.0
            total += int(np.count_nonzero(mask.ravel().astype(bool) & moved))
    return total


def _spec(tag: str, **kw) -> SyntheticWorldSpec:
    return SyntheticWorldSpec(name="severity", seed=21, width=W, height=H, n_frames=40, tags=(tag,), **kw)


LADDERS = {
    "light": ("light_severity", (0.0, 0.4, 0.8)),
    "crowd": ("crowd_severity", (0.0, 0.5, 1.0)),
    "ego": ("ego_share", (0.05, 0.15, 0.3)),
    "speed": ("speed_mps", (1.4, 6.0, 18.0)),
    "fluid": ("fluid_severity", (0.0, 0.5, 1.0)),
    "texture": ("texture_severity", (0.0, 0.5, 1.0)),
}


@pytest.mark.parametrize("tag", list(LADDERS))
def test_matchable_structure_drops_monotonically_with_severity(tag):
    field, levels = LADDERS[tag]
    counts = [_moving_inliers(_spec(tag, **{field: s})) for s in levels]
    assert all(a > b for a, b in zip(counts, counts[1:])), f"{tag} {levels}: inliers {counts}"
    assert counts[0] >= 100, f"{tag}: even the mildest level leaves only {counts[0]} inliers"


def test_light_has_lit_regions_in_a_dark_noisy_frame():
    """Night with street lamps: most of the frame is dark, but some regions are lit at normal
    exposure and keep their detail (real night footage has street lamps)."""
    frame = get_world(_spec("light", light_severity=1.0)).render(10)
    gray = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY).astype(np.float32)
    day = cv2.cvtColor(get_world(_spec("light", light_severity=0.0)).render(10), cv2.COLOR_RGB2GRAY).astype(np.float32)
    assert np.median(gray) < 0.4 * np.median(day)  # dark overall (the lamps light only pools)
    bright = (gray >= 0.5 * day) & (day > 30)  # lit at least half as brightly as by day
    assert 0.02 < bright.mean() < 0.5  # some regions lit, most not
    # Detail survives in the lit regions: local contrast there as high as by day.
    lap = np.abs(cv2.Laplacian(cv2.GaussianBlur(gray, (3, 3), 0), cv2.CV_32F))
    lap_day = np.abs(cv2.Laplacian(cv2.GaussianBlur(day, (3, 3), 0), cv2.CV_32F))
    assert lap[bright].mean() > 0.5 * lap_day[bright].mean()


@pytest.mark.parametrize("share", [0.1, 0.2, 0.3])
def test_ego_severity_is_the_share_of_the_view_covered(share):
    """The car covers the asked share of the sphere, measured on the frame's own hit buffer
    (EGO pixels weighted by cos(latitude)), not on the search grid."""
    world = get_world(SyntheticWorldSpec(name="ego", seed=3, width=1024, height=512, n_frames=2, tags=("ego",),
                                         ego_share=share))
    prim = world.hits(0).prim
    lat = (np.arange(512) + 0.5) / 512 * np.pi - np.pi / 2
    weight = np.repeat(np.cos(lat)[:, None], 1024, axis=1)
    assert np.sum(weight * (prim == EGO)) / weight.sum() == pytest.approx(share, abs=0.01)
