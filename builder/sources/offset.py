"""Choose the constant time offset between a downloaded source and its release (pure numpy).

The rule (rule 5 of :mod:`orbit_builder.sources.check`): for each candidate offset ``k``
frames, the Hamming distances between the release's 64-bit perceptual fingerprints and
the download's frames at ``t_i + k / fps`` are summed over all fingerprint times. Offset
0 is kept unless another beats it clearly; otherwise the valid offset with the smallest
total wins; ties across signs, or a winner at the edge of the range that still improves
beyond it, are refused.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from orbit_dataset.media.fingerprint import FINGERPRINT_MATCH_BITS, FLAT_FINGERPRINT, fingerprint_distance

#: A ``measured`` entry for a shifted time before the download's first frame: for that offset the
#: fingerprint is skipped, not failed (a download missing its first frames has a negative offset,
#: and the release's first fingerprint is often at t = 0).
OUTSIDE = "outside"
#: The distance stored for a fingerprint an offset skipped (:data:`OUTSIDE`): never 0, which
#: would read as a perfect match.
SKIPPED = -1


@dataclass
class OffsetSearch:
    """Result of :func:`choose_offset`.

    Attributes:
        offset: the chosen offset in frames, or None when none is accepted.
        totals: offset -> summed distance (None where a frame was missing).
        distances: offset -> (N,) distances per fingerprint time (None where missing;
            :data:`SKIPPED` where that offset's time lies before the download's start).
        valid: offsets whose every distance is within the match threshold.
        problem: why no offset was accepted ("mismatch", "ambiguous", "beyond-range"), or None.
        detail: a sentence saying so.
    """

    offset: int | None
    totals: dict[int, int | None]
    distances: dict[int, np.ndarray | None]
    valid: list[int]
    problem: str | None = None
    detail: str = ""


# ----------------------------------------------------------------------------- offset choice


def choose_offset(expected: Sequence[str], measured: dict[int, Sequence[str | None]], max_offset_frames: int,
                  match_bits: int = FINGERPRINT_MATCH_BITS) -> OffsetSearch:
    """Choose the frame offset between a download and the release (module docstring, rule 5).

    Args:
        expected: the release's N fingerprints (``FLAT_FINGERPRINT`` matches anything).
        measured: offset k -> N fingerprints of the download's frames at ``t_i + k / fps``
            (None where there is no such frame, :data:`OUTSIDE` where ``t_i + k / fps`` lies before
            the download's start); keys should cover ``|k| <= max_offset_frames + 1``. An offset
            may skip fewer than half of the verifiable fingerprints as OUTSIDE; its total is then
            scaled to all of them (mean distance times their number), so totals stay comparable.
        max_offset_frames: the largest ``|k|`` that may be chosen.
        match_bits: per-frame match threshold.

    Returns:
        An :class:`OffsetSearch` (``offset`` None and ``problem`` set when refused).
    """
    expected = list(expected)
    verifiable = [i for i, e in enumerate(expected) if e != FLAT_FINGERPRINT]
    totals: dict[int, int | None] = {}
    dists: dict[int, np.ndarray | None] = {}
    for k in sorted(measured):
        fps_k = list(measured[k])
        used = [i for i in verifiable if fps_k[i] is not OUTSIDE and fps_k[i] != OUTSIDE]
        if any(fps_k[i] is None for i in used) or (verifiable and 2 * len(used) <= len(verifiable)):
            totals[k], dists[k] = None, None
            continue
        d = np.array([fingerprint_distance(expected[i], fps_k[i]) if i in used
                      else (SKIPPED if fps_k[i] is OUTSIDE or fps_k[i] == OUTSIDE else 0)
                      for i in range(len(expected))], dtype=np.int64)
        total = int(np.clip(d, 0, None).sum())
        if used and len(used) < len(verifiable):
            total = int(round(total * len(verifiable) / len(used)))
        totals[k], dists[k] = total, d
    if not verifiable:
        return OffsetSearch(0 if 0 in totals else None, totals, dists, [0] if 0 in totals else [],
                            None if 0 in totals else "mismatch", "no verifiable fingerprints")
    valid = [k for k in sorted(totals) if abs(k) <= max_offset_frames and dists[k] is not None
             and int(dists[k].max()) <= match_bits]
    if not valid:
        return OffsetSearch(None, totals, dists, valid, "mismatch",
                            f"no offset within ±{max_offset_frames} frames matches every fingerprint")
    margin = max(2, len(verifiable))
    if 0 in valid and all(totals[k] >= totals[0] - margin for k in valid):
        return OffsetSearch(0, totals, dists, valid)
    best_total = min(totals[k] for k in valid)
    tied = sorted(k for k in valid if totals[k] == best_total)
    if len(tied) > 1 and (tied[-1] - tied[0] != len(tied) - 1 or (tied[0] < 0 < tied[-1])):
        return OffsetSearch(None, totals, dists, valid, "ambiguous",
                            f"offsets {tied} frames match equally well (total {best_total} bits): a static or "
                            "repeating shot cannot be placed in time")
    best = min(tied, key=abs)
    if abs(best) == max_offset_frames:
        beyond = best + (1 if best > 0 else -1)
        if totals.get(beyond) is not None and totals[beyond] < totals[best]:
            return OffsetSearch(None, totals, dists, valid, "beyond-range",
                                f"the best offset {best:+d} frames is at the edge of the search range and "
                                f"{beyond:+d} matches better ({totals[beyond]} vs {totals[best]} bits): the "
                                f"download is shifted by more than {max_offset_frames} frames")
    return OffsetSearch(best, totals, dists, valid)
