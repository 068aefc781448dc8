"""A two-clip built dataset for the baseline tests: a plain textured street that COLMAP maps, and a
dark, noisy night clip where mapping really fails. Built once per test process (~15 s on 2 cores).

Why these settings (measured with ``orbit baseline colmap``, 1 thread, seed 0, on 2 busy cores):

* ``plain``: a 768x384 equirect street at 10 fps (walking, 0.14 m between frames, 3.3 m in all), an
  orbit view of 100 degrees at 512x384 (about 1.5x the source's angular resolution; 6 degrees of
  rotation per frame), no rotation noise, 24 frames. Both variants register 24/24 frames; median
  consecutive-frame rotation error 0.03 degrees (max 0.08), ATE after Sim(3) 0.1% of the extent.
  Coarser settings were not stable: at 5 fps (11 degrees per frame) or with 16 frames the fixed-K
  model bent by 4 degrees over half the clip, and the earlier 640x360 view of a 1024x512 source at
  30 fps gave 1.2-3 degrees.
* ``dark``: light gain 0.03 with sensor noise 0.3 of full scale: SIFT finds features on the noise
  only, which does not repeat frame to frame, so no pair verifies and mapping yields no model; its
  clip builds and passes the build's verification (asserted below; an earlier black gain-0.01 clip
  without noise was reported missing from the build, not re-checked). 8 frames.
"""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from pathlib import Path

from orbit_builder.assemble.runner import build
from tests.support.tiny_release import make_release, synthetic_clip, synthetic_source, with_fingerprints

PLAIN = "synthetic://street?seed=3&w=768&h=384&fps=10&frames=24&tags=none"
DARK = "synthetic://dark?seed=4&w=256&h=128&fps=10&frames=8&tags=light&gain=0.03&noise=0.3"
#: Frames of each clip.
N_PLAIN, N_DARK = 24, 8


@functools.lru_cache(maxsize=None)
def baseline_dataset() -> tuple[object, Path]:
    """(release "basetest", built dataset folder) with clips ``plain`` (24 frames, orbit view, no
    rotation noise, 512x384, 100 degrees) and ``dark`` (8 noisy night frames, tag ``light``)."""
    work = Path(tempfile.mkdtemp(prefix="orbit-baseline-"))
    atexit.register(shutil.rmtree, work, ignore_errors=True)
    a, d = synthetic_source("street", PLAIN), synthetic_source("dark", DARK)
    clips = [synthetic_clip("plain", a, range(0, N_PLAIN), 5, frame_format="4:3-landscape", mode="orbit",
                            noise="none", hfov_deg=100.0),
             synthetic_clip("dark", d, range(0, N_DARK), 6, tags=("light",), frame_format="4:3-landscape",
                            mode="original", noise="none", hfov_deg=90.0)]
    rel = with_fingerprints(make_release("basetest", [a, d], clips), work / "authoring", work / "cache")
    out = work / "orbit"
    report = build(rel, out, cache_dir=work / "cache")
    bad = [(r.clip_id, r.status, r.error) for r in report.results if r.status != "rendered"]
    assert not bad, f"the baseline test release did not build: {bad}"
    return rel, out
