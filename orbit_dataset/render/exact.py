"""Arithmetic whose result does not depend on the CPU: the renderer's coordinate and blend steps.

IEEE 754 makes ``+ - * /`` and ``sqrt`` exactly rounded on every conforming CPU, and NumPy
evaluates each ufunc separately (it never fuses a multiply and an add into an FMA), so an
expression of basic operations gives the same bits whatever SIMD level NumPy dispatches
to. Library functions do not: libm's ``atan2``/``log2`` (and NumPy's SIMD versions of them),
``cv2.phase``/``cv2.polarToCart``, BLAS matrix products and OpenCV's floating-point remap
and resize kernels differ in the last bits between builds and dispatch levels (measured:
docs/renderer.md, "Bytes independent of the CPU"). This module holds the replacements:

* :func:`det_atan2`, :func:`det_log2`, :func:`det_sin`: from basic operations only (error < 1e-15);
* :func:`fixed_maps`: float sampling maps rounded once to 1/32 pixel into OpenCV's
  ``CV_16SC2`` fixed-point maps, for ``cv2.remap(..., INTER_LINEAR)``'s integer path;
* :func:`blend_u8`: integer linear blend of two uint8 images;
* :func:`shrink_float`: the 2x box / 1.5x two-tap filter of a float map, in NumPy.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

_PI = math.pi
_HALF_PI = math.pi / 2.0
#: 2 / ln 2, as a literal (not computed by the host's libm).
_TWO_OVER_LN2 = 2.8853900817779268
_SQRT_HALF = 0.7071067811865476
#: atan(a) = sum (-1)^k a^(2k+1) / (2k+1): 12 terms after two argument halvings (|a| <= tan(pi/16)).
_ATAN_TERMS = tuple((1.0 if k % 2 == 0 else -1.0) / (2 * k + 1) for k in range(12))
#: atanh(s) = sum s^(2k+1) / (2k+1) for log2 via s = (m - 1) / (m + 1), |s| <= 0.1716: 11 terms.
_ATANH_TERMS = tuple(1.0 / (2 * k + 1) for k in range(11))

#: Fractional bits of OpenCV's fixed-point remap coordinates (INTER_TAB_SIZE = 32).
REMAP_BITS = 5


def det_atan2(y, x) -> np.ndarray:
    """atan2(y, x) in [-pi, pi] from + - * / sqrt only: the same bits on every IEEE CPU.

    The ratio a = min(|x|, |y|) / max(|x|, |y|) in [0, 1] is halved twice in angle
    (atan a = 2 atan(a / (1 + sqrt(1 + a^2)))) to at most tan(pi/16), where a 12-term Taylor
    series in Horner form is exact to < 1e-16; octants are restored exactly. Error < 1e-15 rad.
    atan2(0, 0) = 0. float64 (scalars give 0-d arrays).
    """
    y = np.asarray(y, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    ax, ay = np.abs(x), np.abs(y)
    hi, lo = np.maximum(ax, ay), np.minimum(ax, ay)
    a = np.divide(lo, hi, out=np.zeros(np.broadcast(hi, lo).shape), where=hi > 0)
    for _ in range(2):
        a = a / (1.0 + np.sqrt(1.0 + a * a))
    a2 = a * a
    s = np.full_like(a, _ATAN_TERMS[-1])
    for c in _ATAN_TERMS[-2::-1]:
        s = s * a2 + c
    r = 4.0 * (a * s)
    r = np.where(ay > ax, _HALF_PI - r, r)
    r = np.where(x < 0, _PI - r, r)
    return np.where(np.signbit(y) & (hi > 0), -r, r)


def det_log2(v) -> np.ndarray:
    """log2(v) for v > 0 from basic operations and the exact ``frexp``: the same bits on every
    IEEE CPU (error < 1e-15). float64."""
    v = np.asarray(v, dtype=np.float64)
    m, e = np.frexp(v)  # v = m 2^e, m in [0.5, 1): exact
    low = m < _SQRT_HALF
    m = np.where(low, m * 2.0, m)  # exact
    e = np.where(low, e - 1, e).astype(np.float64)
    s = (m - 1.0) / (m + 1.0)
    s2 = s * s
    t = np.full_like(s, _ATANH_TERMS[-1])
    for c in _ATANH_TERMS[-2::-1]:
        t = t * s2 + c
    return e + _TWO_OVER_LN2 * (s * t)


def det_log2_scalar(v: float) -> float:
    """:func:`det_log2` of one number, as a Python float."""
    return float(det_log2(v))


def fixed_maps(map_x: np.ndarray, map_y: np.ndarray, dst1=None, dst2=None) -> tuple[np.ndarray, np.ndarray]:
    """float32 sampling maps -> OpenCV fixed-point maps (CV_16SC2 int16 (h, w, 2), CV_16UC1 uint16 (h, w)).

    Each coordinate is rounded once to the nearest 1/32 pixel (``cvRound(x * 32)``: round half to
    even; x * 32 is exact in float32, and SSE2's and the scalar rounding agree): the integer part
    goes to the first map, the 5 + 5 fraction bits to the second, and ``cv2.remap(img, m1, m2,
    INTER_LINEAR)`` then interpolates in integers with the 1/32-pixel weight table: the same
    bytes at every dispatch level. Both maps must be passed to remap (with m1 alone OpenCV
    samples nearest-neighbour, or returns zeros for INTER_LINEAR). No half-pixel offset: pixel
    centres stay at integer coordinates. ``dst1`` / ``dst2``: preallocated outputs (int16 (h, w, 2),
    uint16 (h, w)) to fill.
    """
    m1, m2 = cv2.convertMaps(np.ascontiguousarray(map_x, np.float32), np.ascontiguousarray(map_y, np.float32),
                             cv2.CV_16SC2, dstmap1=dst1, dstmap2=dst2, nninterpolation=False)
    return m1, m2


def remap_fixed(image: np.ndarray, m1: np.ndarray, m2: np.ndarray, dst=None) -> np.ndarray:
    """Bilinear ``cv2.remap`` of ``image`` at fixed-point maps (x wraps around)."""
    return cv2.remap(image, m1, m2, cv2.INTER_LINEAR, dst=dst, borderMode=cv2.BORDER_WRAP)


def blend_weights(wt: np.ndarray) -> np.ndarray:
    """Float blend weights in [0, 1] -> uint16 weights in [0, 256] (round half to even)."""
    return np.rint(wt * np.float32(256.0)).astype(np.uint16)


def blend_u8(a: np.ndarray, b: np.ndarray, w256: np.ndarray) -> np.ndarray:
    """(a (256 - w) + b w + 128) >> 8 per pixel: uint8 images ``a``, ``b`` (h, w[, C]), uint16 weights
    (h, w) in [0, 256]. Weight 0 gives ``a`` and 256 gives ``b`` exactly (whatever the other holds)."""
    w = w256 if a.ndim == 2 else w256[..., None]
    out = a.astype(np.uint16)
    out *= (256 - w).astype(np.uint16)
    t = b.astype(np.uint16)
    t *= w
    out += t
    out += 128
    out >>= 8
    return out.astype(np.uint8)


def shrink_float(a: np.ndarray, shrink) -> np.ndarray:
    """A float32 (h, w) map filtered down by ``shrink`` in NumPy (fixed evaluation order): the 2 x 2
    box at 2, at 1.5 the two-tap filter (3/4, 1/4) / (1/4, 3/4) per axis that
    ``cv2.resize(..., INTER_LINEAR)`` applies (:func:`orbit_dataset.render.perspective._shrink`)."""
    a = np.asarray(a, dtype=np.float32)
    if float(shrink) == 2.0:
        h, w = a.shape[0] // 2, a.shape[1] // 2
        b = a[: 2 * h, : 2 * w]
        return ((b[0::2, 0::2] + b[0::2, 1::2]) + (b[1::2, 0::2] + b[1::2, 1::2])) * np.float32(0.25)
    if float(shrink) != 1.5:
        raise ValueError(f"shrink must be 1.5 or 2; got {shrink}")
    q, t = np.float32(0.75), np.float32(0.25)

    def axis0(x):
        n = x.shape[0] // 3
        x = x[: 3 * n]
        out = np.empty((2 * n,) + x.shape[1:], np.float32)
        out[0::2] = x[0::3] * q + x[1::3] * t
        out[1::2] = x[1::3] * t + x[2::3] * q
        return out

    return axis0(axis0(a).T).T.copy()


#: 2 pi split for range reduction (Cody-Waite): _TWO_PI_HI has 30 significant bits, so k * _TWO_PI_HI
#: is exact for |k| < 2**23; _TWO_PI_LO is the rest of the double 2 pi (exact by Sterbenz).
_TWO_PI_HI = float.fromhex("0x1.921fb544p+2")
_TWO_PI_LO = 2.0 * math.pi - _TWO_PI_HI
#: sin(r) = sum (-1)^k r^(2k+1) / (2k+1)! for |r| <= pi / 2: 13 terms (error < 1e-20).
_SIN_TERMS = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(13))


def det_sin(x) -> np.ndarray:
    """sin(x) from basic operations only (the same bits on every IEEE CPU; NumPy's float32 ``sin``
    differs between its SIMD levels). Error ~ 4e-17 |x| (the reduction by the double 2 pi). float64."""
    x = np.asarray(x, dtype=np.float64)
    k = np.rint(x * (1.0 / (2.0 * math.pi)))
    r = (x - k * _TWO_PI_HI) - k * _TWO_PI_LO  # in [-pi, pi]
    r = np.where(r > _HALF_PI, _PI - r, np.where(r < -_HALF_PI, -_PI - r, r))
    r2 = r * r
    s = np.full_like(r, _SIN_TERMS[-1])
    for c in _SIN_TERMS[-2::-1]:
        s = s * r2 + c
    return r * s
