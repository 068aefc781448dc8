"""Coarse-grid upsampling of the sampling maps against an independent float64 bilinear evaluation."""

import numpy as np
import pytest

from orbit_dataset.render.maps import _axis_weights, _upsample_grid


def _bilinear_f64(g, step, w, h):
    """Textbook bilinear interpolation in float64 at the pixels' node coordinates."""
    i0, fy = _axis_weights(step, h)
    j0, fx = _axis_weights(step, w)
    fy, fx = fy.astype(np.float64)[:, None], fx.astype(np.float64)[None]
    g = g.astype(np.float32).astype(np.float64)
    top = g[i0][:, j0] * (1 - fx) + g[i0][:, j0 + 1] * fx
    bottom = g[i0 + 1][:, j0] * (1 - fx) + g[i0 + 1][:, j0 + 1] * fx
    return top * (1 - fy) + bottom * fy


@pytest.mark.parametrize("step,w,h", [(8, 640, 360), (12, 960, 540), (4, 320, 180), (3, 48, 24), (6, 12, 12)])
def test_upsampling_is_bilinear_and_fills_a_given_buffer(step, w, h):
    g = np.random.default_rng(step).random((h // step + 2, w // step + 2)) * 4000 - 50
    out = _upsample_grid(g, step, w, h)
    assert out.dtype == np.float32 and out.shape == (h, w)
    assert np.abs(out - _bilinear_f64(g, step, w, h)).max() < 1e-3  # float32 rounding of values < 4000
    dst = np.full((h, w), np.nan, np.float32)
    assert _upsample_grid(g, step, w, h, dst) is dst and dst.tobytes() == out.tobytes()
