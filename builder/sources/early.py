"""Refuse a wrong download while it is still arriving: fingerprints of the first seconds.

A direct download (:func:`orbit_builder.sources.http.download_http`) of a multi-GB source
that is not the release's video would otherwise be fetched in full before
:func:`orbit_builder.sources.check.check_source` refuses it. :class:`EarlyCheck` is handed to
``download_http(early_check=...)`` and called as the part file grows; at 1 MiB, then at every
doubling of the bytes received (so at most ~12 probes for 4 GB), until it has decided:

* **Container layout first** (:func:`mp4_layout`, reading only box headers). An MP4 whose
  ``moov`` (the sample index) comes before ``mdat`` ("faststart", what web hosts serve) can be
  decoded from its first bytes: probing goes on. An MP4 whose ``moov`` is at the end (after
  ``mdat``) cannot be decoded before the end has arrived; the early check **gives up and the
  file is downloaded in full** (the size check and the full :func:`check_source` still run
  before any clip is rendered). A Range request for the tail first would lift that limit; it
  is not done. Other containers (Matroska/WebM) are probed as they are (they decode from
  the start).
* **Fingerprints, the same rule as** :func:`~orbit_builder.sources.check.check_source` (rule
  5): around each release fingerprint time ``t`` the frames at ``t + k / fps`` for
  ``|k| <= max_offset_frames + 1`` are decoded from the partial file and hashed with
  :func:`~orbit_dataset.media.fingerprint.frame_fingerprint`. A time is used only when frames
  at least :data:`MARGIN_S` later decoded too (every packet of its window had arrived in
  full). With at least one usable, verifiable (not flat) time, the offsets valid on those
  times are those of :func:`~orbit_builder.sources.offset.choose_offset`: **none valid -> a
  clear mismatch**: :class:`~orbit_dataset.errors.SourceMismatchError` is raised and the
  transfer stops (no offset can then be valid on all the times, so the full check would
  refuse the file too). An offset valid -> "match": no more probes, the download goes on.

**Size before anything is decoded.** :func:`check_size` refuses a file whose byte size is
not the release's ``size_bytes`` (recorded at authoring); it runs for the providers that hand
over the host's bytes as they are (:data:`SIZED`), before :func:`check_source`. The
``Content-Length`` of a direct download is compared even before its body is read
(:func:`download_http`'s ``expected_size``).

Library code: nothing printed; :attr:`EarlyCheck.outcome` and :attr:`EarlyCheck.probes` say
what happened.
"""

from __future__ import annotations

import struct
from pathlib import Path

from orbit_builder.sources.eac import refetch_hint
from orbit_builder.sources.offset import OUTSIDE, choose_offset
from orbit_dataset.errors import SourceMismatchError, VideoError
from orbit_dataset.media.fingerprint import FINGERPRINT_MATCH_BITS, FLAT_FINGERPRINT, frame_fingerprint
from orbit_dataset.media.video import VideoReader

__all__ = ["EarlyCheck", "mp4_layout", "check_size", "SIZED", "MARGIN_S", "FIRST_PROBE_BYTES"]

#: Frames this much later than a window must have decoded for the window to count as complete.
MARGIN_S = 0.5
#: Bytes received before the first probe (then at every doubling).
FIRST_PROBE_BYTES = 1 << 20
_MP4_TOP = {b"ftyp", b"styp", b"moov", b"mdat", b"free", b"skip", b"wide", b"uuid", b"pdin", b"meta", b"moof",
            b"mfra", b"sidx", b"prft", b"emsg"}


def mp4_layout(path: Path, available: int | None = None) -> str:
    """Where an MP4's index is, from the top-level box headers of the first ``available`` bytes.

    Returns:
        ``"front"`` (``moov`` complete before any ``mdat``), ``"trailing"`` (``mdat`` first:
        the index is at the end), ``"incomplete"`` (the headers needed have not arrived) or
        ``"not-mp4"`` (the first box is no MP4 box: Matroska, WebM, ...).
    """
    path = Path(path)
    size = path.stat().st_size if available is None else int(available)
    pos = 0
    with open(path, "rb") as fh:
        while True:
            if pos + 8 > size:
                return "incomplete"
            fh.seek(pos)
            head = fh.read(16)
            if len(head) < 8:
                return "incomplete"
            box_size, kind = struct.unpack(">I4s", head[:8])
            if pos == 0 and kind not in _MP4_TOP:
                return "not-mp4"
            if box_size == 1:
                if len(head) < 16:
                    return "incomplete"
                box_size = struct.unpack(">Q", head[8:16])[0]
            elif box_size == 0:
                box_size = None  # to the end of the file
            if kind == b"mdat":
                return "trailing"
            if kind == b"moov":
                return "front" if box_size is not None and pos + box_size <= size else "incomplete"
            if box_size is None or box_size < 8:
                return "not-mp4"
            pos += box_size


#: Providers whose file is the host's bytes as they are: their size must be the release's ``size_bytes``.
#: (yt-dlp remuxes locally and a user's --source-dir or file:// copy may be re-encoded: those are
#: judged by their frame fingerprints alone.)
SIZED = ("http", "hub")


def check_size(source, path: Path) -> None:
    """Refuse, before any decoding, a download whose byte size is not the release's ``size_bytes``.

    Raises:
        SourceMismatchError: ``source.size_bytes`` is set and the file's size differs.
    """
    want = source.size_bytes
    size = Path(path).stat().st_size
    if want is not None and size != int(want):
        raise SourceMismatchError(
            f"source {source.id!r}: {path} has {size} bytes, the release's file has {int(want)}: it is another "
            f"file or version (nothing was decoded); {refetch_hint(path)}", source_id=source.id)


class EarlyCheck:
    """``early_check(part, bytes_received, total_or_None)`` for :func:`download_http` (module docstring).

    Args:
        source: the release's :class:`~orbit_dataset.release.Source` (fingerprint times and
            hashes, frame rate, id).
        max_offset_frames: the offsets tried, as in :func:`check_source`.
        first_bytes: bytes received before the first probe; later probes at each doubling.

    Attributes:
        outcome: ``"undecided"``, ``"match"``, ``"mismatch"``, ``"trailing-moov"`` or
            ``"no-fingerprints"`` (nothing verifiable: no early check).
        probes: partial-file decodes made.
        bytes_at_decision: bytes received when it decided (None while undecided).
    """

    def __init__(self, source, *, max_offset_frames: int = 5, first_bytes: int = FIRST_PROBE_BYTES):
        self.source = source
        self.max_k = int(max_offset_frames)
        self.next_at = max(1, int(first_bytes))
        self.outcome = "undecided"
        self.probes = 0
        self.bytes_at_decision: int | None = None
        times = [float(t) for t in source.fingerprint_times]
        prints = list(source.fingerprints)
        if len(times) != len(prints) or all(p == FLAT_FINGERPRINT for p in prints) or not float(source.fps) > 0:
            self.outcome = "no-fingerprints"
        self._pairs = list(zip(times, prints))

    @property
    def decided(self) -> bool:
        return self.outcome != "undecided"

    def __call__(self, part: Path, done: int, total: int | None) -> None:
        if self.decided or done < self.next_at:
            return
        self.next_at = 2 * done
        layout = mp4_layout(part, done)
        if layout == "trailing":
            self._decide("trailing-moov", done)
            return
        if layout == "incomplete":
            return
        self.probes += 1
        usable = self._usable_prints(Path(part))
        if not any(fp != FLAT_FINGERPRINT for _, fp, _ in usable):
            return
        expected = [fp for _, fp, _ in usable]
        measured = {k: [m[k] for _, _, m in usable] for k in range(-self.max_k - 1, self.max_k + 2)}
        search = choose_offset(expected, measured, self.max_k)
        if [k for k in search.valid if abs(k) <= self.max_k]:
            self._decide("match", done)
            return
        self._decide("mismatch", done)
        where = ", ".join(f"t = {t:.3f} s" for t, _, _ in usable)
        zero = search.distances.get(0)
        bits = "" if zero is None else " (distances at offset 0: " + ", ".join(
            "skipped" if int(d) < 0 else f"{int(d)} bits" for d in zero) + ")"
        of = f" of {total}" if total is not None else ""
        raise SourceMismatchError(
            f"source {self.source.id!r}: the download is not the release's video: its frames at {where} match "
            f"the release's fingerprints at no offset within {self.max_k} frames (at most "
            f"{FINGERPRINT_MATCH_BITS} bits match){bits}; the transfer was stopped after {done}{of} bytes and the "
            "partial file deleted. The host serves another video: get the release's video another way and pass "
            "it with --source-dir", source_id=self.source.id)

    def _decide(self, outcome: str, done: int) -> None:
        self.outcome, self.bytes_at_decision = outcome, int(done)

    def _usable_prints(self, part: Path) -> list[tuple[float, str, dict]]:
        """(time, release fingerprint, {k: measured fingerprint}) for each time whose window decoded in full."""
        dt = 1.0 / float(self.source.fps)
        reach = self.max_k + 1
        out = []
        try:
            reader = VideoReader(part)
        except (VideoError, OSError):
            return out  # the partial file does not open yet
        with reader:
            for t, fp in self._pairs:
                start, end = max(0.0, t - reach * dt - 0.5 * dt), t + reach * dt + 0.5 * dt + MARGIN_S
                got: list[tuple[float, str]] = []
                try:
                    for frame in reader.frames(start=start, end=end, format="rgb24"):
                        got.append((frame.time, frame_fingerprint(frame.data)))
                except VideoError:
                    break  # damaged or cut short here: later times have not arrived either
                if not got or got[-1][0] < t + reach * dt + MARGIN_S - 1.5 * dt:
                    break  # the window's data (or the margin after it) has not arrived
                measured = {}
                for k in range(-reach, reach + 1):
                    target = t + k * dt
                    near = min(got, key=lambda g: abs(g[0] - target))
                    measured[k] = (OUTSIDE if target < -0.5 * dt else
                                   near[1] if abs(near[0] - target) <= 0.5 * dt else None)
                out.append((t, fp, measured))
        return out
