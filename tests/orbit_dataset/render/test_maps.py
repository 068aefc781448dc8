"""Coarse-grid upsampling of the sampling maps against OpenCV: ``cv2.resize(INTER_LINEAR)`` by
``step`` of the padded grid in float64, its padding block cropped (what the renderer did before it
upsampled in NumPy basic operations for CPU-independent bytes)."""

import cv2
import numpy as np
import pytest

from orbit_dataset.render.maps import _upsample_grid


def _resized_f64(g, step, w, h):
    ny, nx = g.shape
    big = cv2.resize(g.astype(np.float32).astype(np.float64), (nx * step, ny * step), interpolation=cv2.INTER_LINEAR)
    return big[step: step + h, step: step + w]  # one block of padding on each side


@pytest.mark.parametrize("step,w,h", [(8, 640, 360), (12, 960, 540), (4, 320, 180), (3, 48, 24), (6, 12, 12)])
def test_upsampling_is_bilinear_and_fills_a_given_buffer(step, w, h):
    g = np.random.default_rng(step).random((h // step + 2, w // step + 2)) * 4000 - 50
    out = _upsample_grid(g, step, w, h)
    assert out.dtype == np.float32 and out.shape == (h, w)
    assert np.abs(out - _resized_f64(g, step, w, h)).max() < 1e-3  # float32 rounding of values < 4000
    dst = np.full((h, w), np.nan, np.float32)
    assert _upsample_grid(g, step, w, h, dst) is dst and dst.tobytes() == out.tobytes()
