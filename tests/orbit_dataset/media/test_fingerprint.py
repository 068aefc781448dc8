"""orbit_dataset.media.fingerprint: perceptual hashes that survive re-encoding but not another image or view."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.geometry.camera import intrinsics_from_hfov
from orbit_dataset.geometry.rotations import rotation_from_ypr
from orbit_dataset.media.fingerprint import (
    FINGERPRINT_MATCH_BITS,
    FLAT_FINGERPRINT,
    FLAT_STRUCTURE,
    check_fingerprint,
    fingerprint_distance,
    fingerprint_distances,
    fingerprints_match,
    frame_fingerprint,
    frame_structure,
    match_fraction,
    reference_fingerprint,
    verifiable_fraction,
)
from orbit_dataset.render.perspective import render_perspective
from orbit_dataset.synthetic.world import render_frame

URL = "synthetic://fp?seed=11&w=1024&h=512&fps=30&frames=120&tags=crowd"
URL_DARK = "synthetic://fp?seed=12&w=1024&h=512&fps=30&frames=120&tags=light,texture"


@pytest.fixture(scope="module")
def panos():
    return {"a0": render_frame(URL, 0), "a90": render_frame(URL, 90), "dark": render_frame(URL_DARK, 0)}


def _view(pano, yaw=0.0, pitch=-5.0, hfov=90.0, size=(640, 360)):
    w, h = size
    return render_perspective(pano, rotation_from_ypr(yaw, pitch, 0.0), intrinsics_from_hfov(w, h, hfov), w, h)


def _h264(frame, crf):
    """Round trip through an H.264 encode/decode (a re-encoded download or render)."""
    import av

    h, w = frame.shape[:2]
    codec = av.CodecContext.create("libx264", "w")
    codec.width, codec.height, codec.pix_fmt = w, h, "yuv420p"
    codec.options = {"crf": str(crf), "preset": "veryfast", "tune": "zerolatency"}
    from fractions import Fraction

    codec.time_base = Fraction(1, 30)
    vf = av.VideoFrame.from_ndarray(frame, format="rgb24").reformat(format="yuv420p")
    vf.pts = 0
    packets = list(codec.encode(vf)) + list(codec.encode(None))
    dec = av.CodecContext.create("h264", "r")
    out = [f for p in packets for f in dec.decode(p)] + list(dec.decode(None))
    return out[0].to_ndarray(format="rgb24")


def test_format_and_determinism(panos):
    fp = frame_fingerprint(panos["a0"])
    assert isinstance(fp, str) and len(fp) == 16 and int(fp, 16) >= 0 and fp == fp.lower()
    assert frame_fingerprint(panos["a0"].copy()) == fp
    assert fingerprint_distance(fp, fp) == 0
    assert check_fingerprint(fp) == fp
    # The most significant bit is the DC term: set for any non-black image.
    assert int(fp, 16) >> 63 == 1


def test_known_value_pins_the_definition():
    """A fixed synthetic image pins the hash: changing the algorithm must be deliberate."""
    y, x = np.mgrid[0:90, 0:160]
    img = np.stack([(x * 1.5) % 256, (y * 2.8) % 256, ((x + y) * 0.8) % 256], axis=-1).astype(np.uint8)
    img[20:60, 40:100] = (250, 30, 60)
    assert frame_fingerprint(img) == "a24f9930324fc767"


def test_distance_symmetric_and_hamming():
    assert fingerprint_distance("0000000000000000", "ffffffffffffffff") == 64
    assert fingerprint_distance("0000000000000001", "0000000000000000") == 1
    a, b = "0123456789abcdef", "fedcba9876543210"
    assert fingerprint_distance(a, b) == fingerprint_distance(b, a) == bin(int(a, 16) ^ int(b, 16)).count("1")


@pytest.mark.parametrize("crf", [18, 28])
def test_reencode_matches(panos, crf):
    for key in ("a0", "dark"):
        view = _view(panos[key])
        assert fingerprint_distance(frame_fingerprint(view), frame_fingerprint(_h264(view, crf))) <= 6
        pano = panos[key]
        assert fingerprint_distance(frame_fingerprint(pano), frame_fingerprint(_h264(pano, crf))) <= 6


def test_last_bit_and_resize_differences_match(panos):
    view = _view(panos["a0"])
    rng = np.random.default_rng(0)
    jitter = np.clip(view.astype(np.int16) + rng.integers(-1, 2, view.shape), 0, 255).astype(np.uint8)
    assert fingerprint_distance(frame_fingerprint(view), frame_fingerprint(jitter)) <= 2
    ok, jpg = cv2.imencode(".jpg", view, [cv2.IMWRITE_JPEG_QUALITY, 70])
    assert fingerprint_distance(frame_fingerprint(view), frame_fingerprint(cv2.imdecode(jpg, cv2.IMREAD_COLOR))) <= 6
    # A different-but-equivalent renderer setting (no anti-aliasing) still matches.
    w, h = 640, 360
    plain = render_perspective(panos["a0"], rotation_from_ypr(0, -5, 0), intrinsics_from_hfov(w, h, 90), w, h,
                               antialias=False)
    assert fingerprints_match(frame_fingerprint(view), frame_fingerprint(plain))


def test_another_frame_or_view_does_not_match(panos):
    view = frame_fingerprint(_view(panos["a0"]))
    # Another time of the same walk (3 s later), another scene, another direction.
    assert fingerprint_distance(view, frame_fingerprint(_view(panos["a90"]))) > FINGERPRINT_MATCH_BITS
    assert fingerprint_distance(view, frame_fingerprint(_view(panos["dark"]))) > FINGERPRINT_MATCH_BITS
    assert fingerprint_distance(view, frame_fingerprint(_view(panos["a0"], yaw=180))) > FINGERPRINT_MATCH_BITS
    # A view turned by 10 degrees of yaw, or tilted by 10 degrees, is a different view.
    assert fingerprint_distance(view, frame_fingerprint(_view(panos["a0"], yaw=10))) > FINGERPRINT_MATCH_BITS
    assert fingerprint_distance(view, frame_fingerprint(_view(panos["a0"], pitch=5))) > FINGERPRINT_MATCH_BITS
    # The equirectangular source frame 3 s later does not match either.
    assert fingerprint_distance(frame_fingerprint(panos["a0"]),
                                frame_fingerprint(panos["a90"])) > FINGERPRINT_MATCH_BITS


def test_structure_measure(panos):
    assert frame_structure(np.full((90, 160, 3), 128, np.uint8)) < 1e-4
    assert frame_structure(_view(panos["a0"])) > 3.0


def test_sequences():
    a = ["0000000000000003", "00000000000000ff", "ffffffffffffffff"]
    b = ["0000000000000001", "0000000000000000", "ffffffffffffffff"]
    assert fingerprint_distances(a, b).tolist() == [1, 8, 0]
    assert match_fraction(a, b) == 1.0
    assert match_fraction(a, b, max_bits=4) == pytest.approx(2 / 3)
    with pytest.raises(InvalidInputError, match="differ in length"):
        fingerprint_distances(a, b[:2])


@pytest.mark.parametrize("bad", [np.zeros((10, 10), np.uint8), np.zeros((10, 10, 3), np.float32),
                                 np.zeros((10, 10, 4), np.uint8), np.zeros((0, 10, 3), np.uint8)])
def test_rejects_non_rgb_frames(bad):
    with pytest.raises(InvalidInputError, match="uint8 \\(H, W, 3\\) RGB"):
        frame_fingerprint(bad)


@pytest.mark.parametrize("bad", ["0123", "0123456789ABCDEF", "0123456789abcdeg", 12345, None])
def test_rejects_malformed_fingerprints(bad):
    with pytest.raises(InvalidInputError, match="16 lower-case hex digits"):
        fingerprint_distance(bad, "0123456789abcdef")


def test_flat_frames_are_stored_as_unverifiable(panos):
    """A view of bare snow has too little structure to hash stably: it is stored as FLAT and matches anything."""
    snow = _view(panos["dark"], yaw=-90, pitch=-40, hfov=40)
    flat = np.full((360, 640, 3), 200, np.uint8)
    assert frame_structure(flat) < FLAT_STRUCTURE and reference_fingerprint(flat) == FLAT_FINGERPRINT
    view = _view(panos["a0"])
    assert frame_structure(view) > FLAT_STRUCTURE and reference_fingerprint(view) == frame_fingerprint(view)
    assert bin(int(frame_fingerprint(view), 16)).count("1") == 32  # a real hash never equals FLAT
    assert reference_fingerprint(snow) in (FLAT_FINGERPRINT, frame_fingerprint(snow))
    expected = [FLAT_FINGERPRINT, frame_fingerprint(view)]
    measured = [frame_fingerprint(view), frame_fingerprint(view)]
    assert fingerprint_distances(expected, measured).tolist() == [0, 0]
    assert fingerprint_distances(measured, expected)[1] == 0 and fingerprint_distances(measured, expected)[0] > 10
    assert verifiable_fraction(expected) == 0.5 and verifiable_fraction([]) == 1.0
    assert match_fraction(expected, [FLAT_FINGERPRINT, frame_fingerprint(view)]) == 1.0
