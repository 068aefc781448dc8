"""Child process of tests/orbit_dataset/render/test_dispatch.py: report which SIMD features OpenCV
and NumPy run with, and SHA-256 of renders, one ``name<TAB>hex`` line each.

Renders (tiny, so that several processes fit in seconds): a short 4:2:0 clip of a band-limited
noise panorama through YUV420Projector (plain, 1.5x and 2x supersampled, views across the seam
and near a pole), RGB Projector views, two synthetic-world frames, and the POSITIVE CONTROL:
the same views through floating-point maps made with cv2.phase / cv2.polarToCart and sampled by
cv2.remap with float maps (the renderer's path before it was made dispatch-independent), and
NumPy's float32 ``np.sin`` (the synthetic street's old centreline law).
"""

from __future__ import annotations

import hashlib
import json
import sys

import cv2
import numpy as np

from orbit_dataset.geometry.camera import intrinsics_from_hfov
from orbit_dataset.geometry.rotations import rotation_from_ypr
from orbit_dataset.render.perspective import Projector, YUV420Projector
from orbit_dataset.render.source import EquirectSource
from orbit_dataset.synthetic.world import render_frame

VIEWS = [(170.0, 20.0, 5.0), (-178.0, -40.0, 10.0), (30.0, 75.0, 0.0), (95.0, 5.0, -3.0)]


def panorama(h: int = 480) -> np.ndarray:
    rng = np.random.default_rng(5)
    small = rng.integers(0, 256, (h // 2, h, 3), dtype=np.uint8)
    return cv2.resize(cv2.GaussianBlur(small, (0, 0), 0.8), (2 * h, h), interpolation=cv2.INTER_CUBIC)


def float_path_view(img: np.ndarray, K: np.ndarray, R: np.ndarray, w: int, h: int) -> np.ndarray:
    """The old float path: rays in float32 through a BLAS product, atan2 by cv2.phase plus a Newton
    step with cv2.polarToCart, cos(lat) by cv2.magnitude, cv2.remap with float maps."""
    src_h, src_w = img.shape[:2]
    u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1).astype(np.float32)
    d = (rays.reshape(-1, 3) @ R.T.astype(np.float32)).reshape(h, w, 3)
    x, y, z = (np.ascontiguousarray(d[..., k]) for k in range(3))

    def atan2(yy, xx):
        t = cv2.phase(xx, yy).reshape(xx.shape)
        c, s = cv2.polarToCart(None, t)
        t = t + (yy * c.reshape(xx.shape) - xx * s.reshape(xx.shape)) / (xx * c.reshape(xx.shape) + yy * s.reshape(xx.shape))
        return np.where(t > np.pi, t - 2 * np.pi, t).astype(np.float32)

    lon = atan2(x, z)
    lat = atan2(-y, cv2.magnitude(x, z).reshape(x.shape))
    mx = (lon * np.float32(src_w / (2 * np.pi)) + np.float32(0.5 * src_w - 0.5)).astype(np.float32)
    my = np.clip(lat * np.float32(-src_h / np.pi) + np.float32(0.5 * src_h - 0.5), 0, src_h - 1).astype(np.float32)
    return cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)


def main() -> None:
    from numpy._core._multiarray_umath import __cpu_features__  # runtime dispatch table

    out = {"cv2_features": cv2.getCPUFeaturesLine(), "numpy_features": sorted(k for k, v in __cpu_features__.items() if v)}
    digests = {}

    def put(name, *arrays):
        h = hashlib.sha256()
        for a in arrays:
            h.update(np.ascontiguousarray(a).tobytes())
        digests[name] = h.hexdigest()

    rgb = panorama()
    yuv = cv2.cvtColor(rgb, cv2.COLOR_RGB2YUV_I420)  # uint8: integer conversion
    hh = rgb.shape[0]
    planes = [yuv[:hh], yuv[hh : hh + hh // 4].reshape(hh // 2, hh), yuv[hh + hh // 4 :].reshape(hh // 2, hh)]
    srcs = [EquirectSource(p) for p in planes]
    for name, (w, h, hfov, aa) in {"plain": (160, 96, 60.0, False), "ss1.5": (160, 96, 90.0, True),
                                   "ss2": (128, 72, 120.0, True)}.items():
        proj = YUV420Projector(intrinsics_from_hfov(w, h, hfov), w, h, antialias=aa, max_latitude_deg=40.0 if name == "ss1.5" else None)
        put(f"yuv420 {name}", *(p for ypr in VIEWS for p in proj.render(srcs, rotation_from_ypr(*ypr))))
    es = EquirectSource(rgb)
    for aa in (False, True):
        proj = Projector.from_hfov(160, 96, 100.0, antialias=aa)
        put(f"rgb antialias={aa}", *(proj.render(es, rotation_from_ypr(*ypr)) for ypr in VIEWS))
    url = "synthetic://probe?seed=3&w=256&h=128&fps=30&frames=4&tags=crowd,ego,fluid,light"
    put("synthetic world frames", render_frame(url, 0), render_frame(url, 3))
    K = intrinsics_from_hfov(160, 96, 60.0)
    put("control: float maps (cv2.phase)", *(float_path_view(rgb, K, rotation_from_ypr(*ypr), 160, 96) for ypr in VIEWS))
    z = np.linspace(-400.0, 400.0, 200_000, dtype=np.float32)  # the synthetic street's old float32 law
    put("control: float32 np.sin", np.float32(1.7) * np.sin(z * np.float32(2 * np.pi / 37.0) + np.float32(0.3)))
    out["digests"] = digests
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
