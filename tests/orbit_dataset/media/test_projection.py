"""The full-sphere rule: frozen, validated thresholds; the frame test on real panoramas (accepted)
and on the layouts that are not one whole sphere (each refused with its own cause); the metadata
rule; the override."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.media import projection as P
from orbit_dataset.media.images import read_image
from orbit_dataset.media.spherical import SphericalMetadata
from tests.support.paths import shared_file
from tests.support.storage_media import not_full_sphere, smooth_panorama, stored

#: cause each generated layout must be refused for (at least)
EXPECTED = {
    "vr180": P.SEAM,
    "vr180-side-by-side": P.SIDE_BY_SIDE,
    "side-by-side": P.SIDE_BY_SIDE,
    "top-bottom": P.TOP_BOTTOM,
    "cropped-latitude": P.POLE_BOTTOM,
    "cropped-longitude": P.SEAM,
}


@pytest.fixture(scope="module")
def pano():
    return smooth_panorama(1024)


def test_thresholds_are_frozen_and_validated():
    t = P.FrameThresholds()
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.seam_max_ratio = 1.0
    for bad in (dict(seam_max_ratio=-1), dict(pole_max_ratio=float("nan")), dict(stereo_min_ncc=2.0),
                dict(min_structure=True)):
        with pytest.raises(InvalidInputError, match=next(iter(bad))):
            P.FrameThresholds(**bad)


@pytest.mark.parametrize("name", ["pannellum_examplepano.jpg", "horizonnet_demo.png", "gvr_testRoom1_2kMono.jpg",
                                  "openmvg_SponzaLion000.jpg"])
def test_real_panoramas_are_the_whole_sphere(name):
    image = read_image(shared_file("real360", name))
    d = P.decide(None, P.measure_frame(image))
    assert d.full_sphere and d.method == "frames" and d.defects == (), [x.seen for x in d.defects]


@pytest.mark.parametrize("size", [(1024, 512), (1920, 1080), (640, 322), (643, 331)])
def test_any_storage_of_the_sphere_passes(pano, size):
    d = P.decide(None, P.measure_frame(stored(pano, *size)))
    assert d.full_sphere, [x.seen for x in d.defects]


@pytest.mark.parametrize("name", list(EXPECTED))
def test_each_layout_that_is_not_the_whole_sphere_is_refused_for_its_reason(pano, name):
    frame = not_full_sphere(pano)[name]
    d = P.decide(None, P.measure_frame(frame))
    causes = [x.cause for x in d.defects]
    assert d.status == "not-full-sphere" and EXPECTED[name] in causes, causes
    for x in d.defects:
        assert x.value is not None and x.limit is not None and x.seen
    assert d.to_dict()["defects"][0]["cause"] == causes[0]


def test_a_uniform_scene_gives_no_seam_or_stereo_evidence():
    """A blank frame (or a rotationally uniform room) has halves that look alike and edges that
    trivially continue: neither counts as stereo."""
    flat = np.full((64, 128, 3), 90, np.uint8)
    flat[:, :, 0] = np.linspace(40, 200, 64).astype(np.uint8)[:, None]  # latitude gradient only
    m = P.measure_frame(flat)
    assert m.structure < P.FRAME_THRESHOLDS.min_structure and m.lr_ncc > 0.9
    assert P.frame_defects(m) == ()


def test_median_over_frames_ignores_one_odd_frame(pano):
    good = P.measure_frame(pano)
    bad = P.measure_frame(not_full_sphere(pano)["vr180"])
    assert P.frame_defects(P.median_measures([good, bad, good])) == ()
    with pytest.raises(InvalidInputError, match="at least one"):
        P.median_measures([])


def test_metadata_decides_and_names_what_it_says():
    full = SphericalMetadata("equirectangular", "mono", (0.0, 0.0, 0.0, 0.0), "sv3d")
    assert P.decide(full).full_sphere and P.decide(full).method == "metadata"
    vr180 = SphericalMetadata("equirectangular", "left-right", (0.0, 0.0, 0.25, 0.25), "sv3d")
    d = P.decide(vr180)
    assert [x.cause for x in d.defects] == [P.STEREO_METADATA, P.CROPPED_METADATA]
    assert "VR180" in d.defects[1].seen and "left-right" in d.defects[0].seen
    cube = P.decide(SphericalMetadata("cubemap", None, (0.0,) * 4, "sv3d"))
    assert cube.defects[0].cause == P.NOT_EQUIRECTANGULAR and "cubemap" in cube.defects[0].seen
    # only "mono" said (st3d alone): the frames decide
    with pytest.raises(InvalidInputError, match="frame measures"):
        P.decide(SphericalMetadata(None, "mono", (0.0,) * 4, "st3d"))


def test_the_override_decides_without_evidence(pano):
    d = P.decide(None, None, override="equirectangular")
    assert d.full_sphere and d.method == "override"
    with pytest.raises(InvalidInputError, match="--projection"):
        P.decide(None, None, override="cubemap")
