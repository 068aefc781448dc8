"""Check a rendered clip against its release: frame count, timestamps, frame fingerprints.

Used by the build (every new clip is decoded back before it is recorded as complete) and
by ``orbit verify DIR`` (:func:`orbit_builder.assemble.verify.verify_folder`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from orbit_dataset.dataset.layout import FRAME_NAME
from orbit_dataset.media.fingerprint import (
    FINGERPRINT_MATCH_BITS,
    fingerprint_distances,
    frame_fingerprint,
)
from orbit_dataset.media.video import VideoReader

#: A clip passes when at least this fraction of its frames match their fingerprints
#: (``orbit_dataset.media.fingerprint``: judge a clip by the fraction, not by its worst frame).
MIN_MATCH_FRACTION = 0.9


@dataclass
class ClipCheck:
    """Result of decoding a clip back: frame count, timestamps and fingerprints."""

    clip_id: str
    n_frames: int
    expected_frames: int
    match_fraction: float
    max_distance: int
    problem: str | None = None

    @property
    def ok(self) -> bool:
        return self.problem is None


def check_clip_video(path: Path, clip, frames_dir: Path | None = None, threads: int = 0) -> ClipCheck:
    """Decode ``path`` (a rendered clip) and compare it with ``clip``: one frame at each
    ``clip.timestamps[i]`` (half a frame tolerance), fingerprints matching on at least
    ``MIN_MATCH_FRACTION`` of the frames. With ``frames_dir``, also writes frame i as
    ``FRAME_NAME`` PNGs there (the caller makes the folder visible atomically)."""


    expected_t = np.asarray(clip.timestamps, dtype=np.float64)
    tol = 0.5 / float(clip.fps)
    times, prints = [], []
    with VideoReader(path, threads=threads) as reader:
        for frame in reader.frames(format="rgb24"):
            k = len(times)
            times.append(frame.time)
            prints.append(frame_fingerprint(frame.data))
            if frames_dir is not None and k < len(expected_t):
                ok, buf = cv2.imencode(".png", cv2.cvtColor(frame.data, cv2.COLOR_RGB2BGR),
                                       [cv2.IMWRITE_PNG_COMPRESSION, 1])
                (frames_dir / FRAME_NAME.format(k)).write_bytes(buf.tobytes())
    n, want = len(times), len(expected_t)
    if n != want:
        return ClipCheck(clip.id, n, want, 0.0, 64, f"decoded {n} frames, the release has {want}")
    bad_t = np.flatnonzero(np.abs(np.asarray(times) - expected_t) > tol)
    if bad_t.size:
        i = int(bad_t[0])
        return ClipCheck(clip.id, n, want, 0.0, 64, f"frame {i} is at {times[i]:.6f} s, expected {expected_t[i]:.6f} s")
    expected_fp = list(clip.frame_fingerprints)
    if not expected_fp:
        return ClipCheck(clip.id, n, want, 1.0, 0)
    d = fingerprint_distances(expected_fp, prints)
    frac = float(np.mean(d <= FINGERPRINT_MATCH_BITS))
    check = ClipCheck(clip.id, n, want, frac, int(d.max()))
    if frac < MIN_MATCH_FRACTION:
        i = int(np.argmax(d > FINGERPRINT_MATCH_BITS))
        check.problem = (f"only {frac:.0%} of frames match their fingerprints (need {MIN_MATCH_FRACTION:.0%}); "
                         f"first mismatch frame {i}: {prints[i]} vs {expected_fp[i]} ({int(d[i])} bits)")
    return check
