"""A two-clip built dataset for the baseline tests: a plain textured street that COLMAP maps, and a
black (gain 0.01) clip where mapping really fails. Built once per test process."""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from pathlib import Path

from orbit_builder.build.runner import build
from tests.support.tiny_release import make_release, synthetic_clip, synthetic_source, with_fingerprints

PLAIN = "synthetic://street?seed=3&w=1024&h=512&fps=30&frames=16&tags=none&speed=4"
DARK = "synthetic://dark?seed=4&w=256&h=128&fps=30&frames=10&tags=none&gain=0.01&noise=0"


@functools.lru_cache(maxsize=None)
def baseline_dataset() -> tuple[object, Path]:
    """(release "basetest", built dataset folder) with clips ``plain`` (16 frames at 4 m/s, orbit view, no
    rotation noise, 640x360) and ``dark`` (8 black frames)."""
    work = Path(tempfile.mkdtemp(prefix="orbit-baseline-"))
    atexit.register(shutil.rmtree, work, ignore_errors=True)
    a, d = synthetic_source("street", PLAIN), synthetic_source("dark", DARK)
    clips = [synthetic_clip("plain", a, range(0, 16), 5, frame_format="16:9-landscape", mode="orbit",
                            noise="none"),
             synthetic_clip("dark", d, range(0, 8), 6, tags=("light",), frame_format="16:9-landscape",
                            mode="original", noise="none")]
    rel = with_fingerprints(make_release("basetest", [a, d], clips), work / "authoring", work / "cache")
    out = work / "orbit"
    build(rel, out, cache_dir=work / "cache")
    return rel, out
