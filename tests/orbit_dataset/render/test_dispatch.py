"""The renderer's bytes do not depend on the SIMD level OpenCV, NumPy and OpenBLAS dispatch to.

Each dispatch setting runs tests/support/dispatch_probe.py in a subprocess, which reports the
features it runs with and SHA-256 of renders (4:2:0 clips plain / 1.5x / 2x supersampled, RGB
views, synthetic-world frames). The test first checks that the switches really took effect in
the child (OpenCV marks disabled features with '?' in cv2.getCPUFeaturesLine(); NumPy's runtime
table loses X86_V3) and that the parent had them on, then that every render is byte-identical
to the default. Positive controls prove the switches change floating-point results at all: the
old float path (cv2.phase maps, float-map remap, a BLAS product) must differ under the OpenCV and
OpenBLAS switches, NumPy's float32 sin under NumPy's.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import cv2
import pytest

from tests.support.paths import REPO

OPENCV_OFF = ("AVX", "AVX2", "FMA3", "FP16", "AVX_VNNI", "AVX512-SKX", "AVX512-CLX")
NUMPY_OFF = ("X86_V3", "X86_V4", "AVX512_ICL")  # NumPy 2.4's names (older ones are ignored silently)
SETTINGS = {
    "default": {},
    "opencv": {"OPENCV_CPU_DISABLE": ",".join(OPENCV_OFF)},
    "numpy": {"NPY_DISABLE_CPU_FEATURES": " ".join(NUMPY_OFF)},
    "openblas": {"OPENBLAS_CORETYPE": "Nehalem"},
}
CONTROLS = {"opencv": "control: float maps (cv2.phase)", "openblas": "control: float maps (cv2.phase)",
            "numpy": "control: float32 np.sin"}


def _probe(extra: dict) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("OPENCV_CPU_DISABLE", "NPY_DISABLE_CPU_FEATURES",
                                                             "OPENBLAS_CORETYPE")}
    env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", **extra)
    p = subprocess.run([sys.executable, "-m", "tests.support.dispatch_probe"], cwd=REPO, env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout)


def _enabled_cv2(line: str) -> set[str]:
    """Features OpenCV dispatches to: baseline ones plain, dispatched ones '*'-marked without '?'."""
    return {tok.lstrip("*") for tok in line.split() if not tok.endswith("?")}


@pytest.mark.slow
def test_renders_are_byte_identical_under_every_dispatch_setting():
    from numpy._core._multiarray_umath import __cpu_features__

    # The parent runs with the features on that the switches turn off (else nothing is simulated).
    parent_cv2 = _enabled_cv2(cv2.getCPUFeaturesLine())
    if not {"AVX", "AVX2"} <= parent_cv2 or not __cpu_features__.get("X86_V3"):
        pytest.fail(f"this host lacks AVX2/X86_V3 ({cv2.getCPUFeaturesLine()!r}): the dispatch switches would "
                    "change nothing; run this test on an AVX2 x86-64 machine")
    with ThreadPoolExecutor(2) as pool:  # two at a time: the suite runs on 2 cores
        results = dict(zip(SETTINGS, pool.map(_probe, SETTINGS.values())))

    assert {"AVX", "AVX2"} <= _enabled_cv2(results["default"]["cv2_features"])
    off = _enabled_cv2(results["opencv"]["cv2_features"])
    assert not off & {"AVX", "AVX2", "FP16"}, results["opencv"]["cv2_features"]
    assert "X86_V3" in results["default"]["numpy_features"]
    assert "X86_V3" not in results["numpy"]["numpy_features"]
    assert {"AVX", "AVX2"} <= _enabled_cv2(results["numpy"]["cv2_features"])  # one switch at a time

    base = results["default"]["digests"]
    renders = [k for k in base if not k.startswith("control")]
    assert len(renders) >= 6
    for name, res in results.items():
        differing = [k for k in renders if res["digests"][k] != base[k]]
        assert not differing, f"{name} dispatch changed the bytes of {differing}"
    for name, control in CONTROLS.items():
        assert results[name]["digests"][control] != base[control], (
            f"positive control {control!r} did not change under the {name} switch: the switch had no effect, "
            "so the identical renders prove nothing")
