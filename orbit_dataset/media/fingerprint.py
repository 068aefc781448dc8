"""Perceptual frame fingerprints: verify a downloaded source or a re-rendered clip.

A release stores, for each source, the fingerprints of a few source frames at
given timestamps, and for each clip the fingerprint of every rendered frame.
After downloading a source or re-rendering a clip, the builder fingerprints the
frames it has and compares: a re-encode, another decoder, or last-bit float
differences in the renderer leave the fingerprint within
:data:`FINGERPRINT_MATCH_BITS`; another video, another frame of a moving shot,
or a view turned by a few degrees does not.

The fingerprint (a 64-bit DCT perceptual hash, "pHash")
-------------------------------------------------------
1. luma ``Y = 0.299 R + 0.587 G + 0.114 B`` in float32 (no rounding);
2. resized to 32 x 32 with ``cv2.resize(..., interpolation=cv2.INTER_AREA)``
   (a box average: the hash sees only coarse structure);
3. 2-D DCT-II (``cv2.dct``) of the 32 x 32 image;
4. its top-left 8 x 8 block of lowest frequencies, row-major; the median ``m`` of
   the 63 coefficients other than DC (DC would bias it);
5. bit ``k`` (most significant first) is 1 when coefficient ``k`` exceeds ``m``
   (the DC bit is 1 for any image that is not black);
6. written as 16 lower-case hex digits.

Two fingerprints match when their Hamming distance is at most
:data:`FINGERPRINT_MATCH_BITS` (10 of 64 bits). Measured on the synthetic world
(tests/test_fingerprint.py): an H.264 re-encode at CRF 18-28 moves a frame by
0-4 bits, unrelated frames differ by ~32 bits (chance), and a 640 x 360 view
turned by 10 degrees of yaw by more than 10 bits.

Frames too flat to verify
-------------------------
A frame with almost no coarse structure (a snowfield or a bare wall at a narrow
field of view) has AC coefficients so small that codec noise reorders them: two
faithful renders of it can differ by 10-40 bits. :func:`frame_structure`
measures that structure (RMS of the 63 AC coefficients, in grey levels); a
release stores :data:`FLAT_FINGERPRINT` (all zeros: what a uniform frame hashes
to; a real hash always has 32 bits set) for every rendered frame whose structure
is below :data:`FLAT_STRUCTURE` (:func:`reference_fingerprint`), and
:func:`fingerprint_distances` / :func:`match_fraction` count such expected
frames as matching: they cannot be verified by their pixels (the builder still
checks their count and timestamps). Measured on the ``mini`` release, frames
above the threshold stay within 10 bits even when re-rendered without
anti-aliasing and re-encoded at CRF 30 (ultrafast); below it they do not.

Pure NumPy / OpenCV: this module never imports PyAV.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import cv2
import numpy as np

from orbit_dataset.errors import InvalidInputError

#: Hamming distance (bits of 64) up to which two fingerprints count as the same image.
FINGERPRINT_MATCH_BITS = 10
#: Number of bits in a fingerprint.
FINGERPRINT_BITS = 64
#: Side of the resized luma image whose DCT is taken.
FINGERPRINT_RESIZE = 32
#: Side of the block of low frequencies that makes the hash.
FINGERPRINT_BLOCK = 8
#: Stored for a frame too flat to verify (:func:`reference_fingerprint`); matches anything.
FLAT_FINGERPRINT = "0000000000000000"
#: Below this :func:`frame_structure` (grey levels) a rendered frame is stored as FLAT_FINGERPRINT.
FLAT_STRUCTURE = 0.3
#: A fingerprint as written in releases: 16 lower-case hex digits.
FINGERPRINT_RE = re.compile(r"^[0-9a-f]{16}$")

_LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)
_WEIGHTS = (1 << np.arange(FINGERPRINT_BITS - 1, -1, -1, dtype=np.uint64)).astype(np.uint64)


def _low_frequencies(rgb: np.ndarray) -> np.ndarray:
    img = np.asarray(rgb)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3 or img.shape[0] < 1 or img.shape[1] < 1:
        shape = getattr(img, "shape", None)
        raise InvalidInputError(
            f"a fingerprint needs a uint8 (H, W, 3) RGB frame; got {img.dtype} {shape} "
            "(decode with format='rgb24', or convert gray/BGR frames first)")
    luma = img.astype(np.float32) @ _LUMA
    small = cv2.resize(luma, (FINGERPRINT_RESIZE, FINGERPRINT_RESIZE), interpolation=cv2.INTER_AREA)
    return cv2.dct(np.ascontiguousarray(small, dtype=np.float32))[:FINGERPRINT_BLOCK, :FINGERPRINT_BLOCK]


def frame_fingerprint(rgb: np.ndarray) -> str:
    """64-bit DCT perceptual hash of one frame, as 16 hex digits (module docstring).

    Args:
        rgb: (H, W, 3) uint8 RGB frame, any size (an equirectangular source frame
            or a rendered perspective frame).

    Returns:
        16 lower-case hex characters, most significant bit = DCT coefficient (0, 0).
    """
    block = _low_frequencies(rgb).ravel()
    median = np.median(block[1:])
    bits = (block > median).astype(np.uint64)
    value = int(np.sum(bits * _WEIGHTS, dtype=np.uint64))
    return f"{value:016x}"


def frame_structure(rgb: np.ndarray) -> float:
    """How much coarse structure the fingerprint sees, in grey levels (0-255 scale).

    The RMS of the 63 AC coefficients of the 8 x 8 block, divided by the DCT's
    size normalisation (32): about the RMS contrast of the 32 x 32 thumbnail in
    its lowest frequencies. Below ~1 grey level a fingerprint is unstable.
    """
    block = _low_frequencies(rgb).ravel()[1:]
    return float(np.sqrt(np.mean(block.astype(np.float64) ** 2)) / FINGERPRINT_RESIZE)


def reference_fingerprint(rgb: np.ndarray) -> str:
    """The fingerprint a release stores for a frame: :func:`frame_fingerprint`, or
    :data:`FLAT_FINGERPRINT` when :func:`frame_structure` is below :data:`FLAT_STRUCTURE`."""
    block = _low_frequencies(rgb).ravel()
    structure = float(np.sqrt(np.mean(block[1:].astype(np.float64) ** 2)) / FINGERPRINT_RESIZE)
    return FLAT_FINGERPRINT if structure < FLAT_STRUCTURE else frame_fingerprint(rgb)


def check_fingerprint(fp, what: str = "fingerprint") -> str:
    """Return ``fp`` after checking it is 16 lower-case hex digits (raises InvalidInputError)."""
    if not isinstance(fp, str) or not FINGERPRINT_RE.match(fp):
        raise InvalidInputError(
            f"{what} must be 16 lower-case hex digits (orbit_dataset.media.fingerprint.frame_fingerprint); got {fp!r}")
    return fp


def fingerprint_distance(a: str, b: str) -> int:
    """Hamming distance in bits (0-64) between two fingerprints."""
    x = int(check_fingerprint(a, "first fingerprint"), 16) ^ int(check_fingerprint(b, "second fingerprint"), 16)
    return bin(x).count("1")


def fingerprints_match(a: str, b: str, max_bits: int = FINGERPRINT_MATCH_BITS) -> bool:
    """Whether two fingerprints are within ``max_bits`` of each other."""
    return fingerprint_distance(a, b) <= max_bits


def fingerprint_distances(expected: Sequence[str], actual: Sequence[str]) -> np.ndarray:
    """(N,) int distances, frame by frame, from a release's fingerprints to measured ones.

    Where ``expected[i]`` is :data:`FLAT_FINGERPRINT` (a frame too flat to verify) the
    distance is 0 whatever ``actual[i]`` is; elsewhere it is the Hamming distance.
    """
    expected, actual = list(expected), list(actual)
    if len(expected) != len(actual):
        raise InvalidInputError(
            f"fingerprint sequences differ in length: {len(expected)} expected, {len(actual)} actual "
            "(a clip rendered with another frame count, or frames dropped)")
    return np.array([0 if a == FLAT_FINGERPRINT and check_fingerprint(b, "measured fingerprint") else
                     fingerprint_distance(a, b) for a, b in zip(expected, actual)], dtype=np.int64)


def verifiable_fraction(expected: Sequence[str]) -> float:
    """Fraction of a release's frame fingerprints that are not :data:`FLAT_FINGERPRINT` (1.0 if empty)."""
    expected = list(expected)
    return 1.0 if not expected else float(np.mean([fp != FLAT_FINGERPRINT for fp in expected]))


def match_fraction(expected: Sequence[str], actual: Sequence[str], max_bits: int = FINGERPRINT_MATCH_BITS) -> float:
    """Fraction of frames (0-1) whose fingerprints match (a clip-level verdict; 1.0 for empty input)."""
    d = fingerprint_distances(expected, actual)
    return 1.0 if d.size == 0 else float(np.mean(d <= max_bits))
