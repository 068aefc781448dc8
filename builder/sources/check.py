"""Check a fetched 360° source against its release before anything is rendered from it.

:func:`check_source` answers one question: *can the clips be rendered from this file,
and is it the video the release describes?* It returns a :class:`SourceCheck` (the file
to render from, what was found, the time offset to apply) or raises the
:class:`~orbit_dataset.errors.SourceError` whose ``status`` goes into the build's
availability manifest. The rules, in the order they run:

1. **Checksum.** When the release gives a SHA-256, the file's must equal it
   (:class:`~orbit_dataset.errors.ChecksumMismatchError`). Re-encoded downloads have
   none, so everything below runs in every case.
2. **Opens as a video.** ``probe`` failing or no video stream ->
   :class:`~orbit_dataset.errors.CorruptSourceError` (delete the file to fetch again).
3. **Projection**, from the frame shape. The release's own stored size ratio (its source's
   ``width`` x ``height``: 2:1, the sphere stretched to 16:9, 640 x 322, ...), or 2:1, is
   equirectangular (the release declares it the whole sphere). A file of another ratio is
   equirectangular when :func:`orbit_dataset.media.full_sphere.video_projection` says it is the
   whole sphere (its spherical metadata, else the frame test; a re-encode stretched otherwise),
   except that 3:2 (3F x 2F) is
   YouTube's equi-angular cubemap (what YouTube serves unless asked otherwise): it is
   converted, frame by frame, to a 4F x 2F equirectangular H.264 video in ``work_dir``
   (:mod:`orbit_dataset.render.cubemap`; written under a temporary name and renamed; named by
   the input file's path, size and mtime, and serialised by a lock, so it runs once), and
   every later check runs on the converted file. The conversion keeps the timeline: the
   output frame ``n`` (time ``n / fps``) is the input frame whose time rounds to it (a
   gap repeats the previous frame). Other layouts (6:1 and 1:6 cubemap strips, a 4:3
   cross, 1:1, ...) -> :class:`~orbit_dataset.errors.WrongProjectionError` naming the
   size and the accepted layouts. (A 1:1 frame can be a top-bottom stereo pair; it is
   refused too: the release names a monoscopic source.)
4. **Frame rate.** Frames are matched to the release by timestamp, so any rate whose
   frames land on the release's is usable: the release's rate or an integer multiple
   ``n`` of it. The rule: with ``n = round(fps / release_fps) >= 1`` and
   ``e = |fps / (n release_fps) - 1|``, the download is usable when ``e <= 1e-4``
   (metadata rounding, e.g. 30000/1001 written as 29.97) or when the drift ``e * T``
   over the span ``T`` the clips use (``needed_until_s``, else the release's duration)
   stays below half a release frame. 25 vs 30, 15 vs 30, or 29.97 vs 30 over more
   than ~17 s -> :class:`~orbit_dataset.errors.FormatUnavailableError` naming both
   rates. A resolution other than the release's is only a warning: the renderer
   accepts any stored size of the sphere and its K is in output pixels.
5. **Fingerprints and time offset.** The release stores 64-bit perceptual hashes
   (:mod:`orbit_dataset.media.fingerprint`) of the source frames at ``fingerprint_times``.
   Around each time one ``frames`` pass (windows closer than a second are merged)
   decodes the frames at ``t + k / fps`` for ``|k| <= max_offset_frames + 1`` (frames of
   the download's rate) and fingerprints them. For each candidate offset ``k`` the
   distances to the release's hashes are summed over all fingerprint times (frames the
   release marks too flat to verify count 0). An offset is *valid* when every distance
   is within ``FINGERPRINT_MATCH_BITS``. Neighbouring frames of a slow shot are only a
   few bits apart, so single distances decide nothing; the choice uses the totals:

   * offset 0 is kept when it is valid and no offset beats its total by more than a
     margin of one bit per verifiable fingerprint (at least 2): no evidence of a shift;
   * otherwise the valid offset with the smallest total wins, ties going to the
     smallest ``|k|`` within a run of adjacent offsets (a frame-rounding tie); a tie
     between offsets of opposite sign or far apart (a static or periodic shot) is
     ambiguous and refused;
   * a winner at the edge of the range (``|k| = max_offset_frames``) whose total still
     decreases at ``|k| + 1`` means the true offset lies beyond the range: refused;
   * no valid offset -> :class:`~orbit_dataset.errors.SourceMismatchError` naming the
     times and distances (at offset 0 and at the best offset), unless the file stops
     before the fingerprint times (then rule 6 speaks).

   The result is ``time_offset_s = k / fps``: *download time = release time +
   time_offset_s* (a download with three extra frames at its start has ``+3 / fps``).
   A release without verifiable fingerprints gives offset 0 and a warning.
6. **Decodes far enough.** The file must hold a frame within half a release frame of
   the last source time needed (``needed_until_s``, or the last fingerprint time),
   shifted by the offset. It is checked by decoding there (one seek), not the whole
   file. When it does not: if the container claims to be longer than what decodes ->
   :class:`~orbit_dataset.errors.CorruptSourceError` ("truncated at t = ... s"); if the
   video really is shorter -> :class:`~orbit_dataset.errors.FormatUnavailableError`.
   A decoding error inside a window that is needed is corruption too. (Damage between
   the windows is only seen by the render pass, which raises ``VideoError``.)

Progress (the EAC conversion, the only long step) goes to ``progress(message)``.
Library code: nothing is printed. PyAV is used only through :mod:`orbit_dataset.media.video`.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from orbit_builder.sources.eac import convert_eac, refetch_hint
from orbit_builder.sources.offset import OUTSIDE, SKIPPED, choose_offset
from orbit_dataset.canonical import sha256_file
from orbit_dataset.errors import (
    ChecksumMismatchError,
    CorruptSourceError,
    FormatUnavailableError,
    InvalidInputError,
    OrbitFileNotFoundError,
    SourceMismatchError,
    VideoError,
    WrongProjectionError,
)
from orbit_dataset.media.fingerprint import FINGERPRINT_MATCH_BITS, FLAT_FINGERPRINT, frame_fingerprint
from orbit_dataset.media.full_sphere import video_projection
from orbit_dataset.media.video import VideoReader, probe
from orbit_dataset.render.cubemap import eac_face_size

#: Relative frame-rate difference taken as metadata rounding (rule 4).
RATE_ROUNDING = 1e-4
#: Fingerprint windows closer than this (seconds) are decoded in one pass.
MERGE_GAP_S = 1.0

PROJECTIONS = ("equirectangular", "eac-3x2")
_ACCEPTED = ("equirectangular of the whole sphere at the release's size ratio, 2:1, or any ratio whose spherical "
             "metadata or frames show the whole sphere; or 3:2 equi-angular cubemap (YouTube's EAC 3x2 layout, "
             "converted)")
_KNOWN_LAYOUTS = {(6, 1): "a 6:1 cubemap strip", (1, 6): "a 1:6 cubemap strip", (4, 3): "a 4:3 cubemap cross",
                  (3, 4): "a 3:4 cubemap cross", (1, 1): "square (top-bottom stereo or a fisheye pair?)",
                  (16, 9): "a 16:9 flat video", (9, 16): "a 9:16 flat video"}


@dataclass
class SourceCheck:
    """What :func:`check_source` found.

    Attributes:
        path: the 2:1 equirectangular video to render from (the converted file when the
            download was EAC).
        projection: what was found: ``"equirectangular"`` or ``"eac-3x2"``.
        width, height, fps, duration_s: of the file found (probe; the duration falls back
            to the last decoded frame when the container gives none).
        time_offset_s: download time = release time + ``time_offset_s`` (0.0 normally).
        max_distance: worst fingerprint distance (bits) at the chosen offset.
        warnings: things that do not stop the build (another resolution, an offset, ...).
    """

    path: Path
    projection: str
    width: int
    height: int
    fps: float
    duration_s: float
    time_offset_s: float
    max_distance: int
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-able dict (``path`` as a string)."""
        d = asdict(self)
        d["path"] = str(self.path)
        d["warnings"] = list(self.warnings)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "SourceCheck":
        """Inverse of :meth:`to_dict`."""
        return cls(path=Path(d["path"]), projection=str(d["projection"]), width=int(d["width"]),
                   height=int(d["height"]), fps=float(d["fps"]), duration_s=float(d["duration_s"]),
                   time_offset_s=float(d["time_offset_s"]), max_distance=int(d["max_distance"]),
                   warnings=[str(w) for w in d.get("warnings", [])])


# ----------------------------------------------------------------------------- helpers


def _ratio(w: int, h: int) -> str:
    g = math.gcd(w, h) or 1
    return f"{w // g}:{h // g}"


def projection_of(width: int, height: int, expected: tuple[int, int] | None = None) -> str | None:
    """``"equirectangular"`` (2:1, or the ratio of ``expected``: the release's stored (width,
    height)), ``"eac-3x2"`` (3:2) or None for any other frame shape (then the file's metadata or
    frames decide: :func:`check_source`)."""

    if width > 0 and height > 0 and (width == 2 * height or (
            expected is not None and expected[0] > 0 and expected[1] > 0
            and width * expected[1] == height * expected[0])):
        return "equirectangular"
    if eac_face_size(width, height) is not None and height % 2 == 0 and (width // 3) >= 8:
        return "eac-3x2"
    return None


def _sphere_decision(path: Path):
    """The full-sphere rule's decision on a file whose size ratio is not the release's (None when
    it does not decode far enough to test)."""
    try:
        return video_projection(path)
    except (VideoError, InvalidInputError):
        return None


def rate_drift(fps: float, release_fps: float, span_s: float) -> tuple[int, float, float]:
    """(n, relative error e, drift e * span in seconds) of a download rate against the release's (rule 4)."""
    ratio = float(fps) / float(release_fps)
    n = int(round(ratio))
    if n < 1:
        return n, math.inf, math.inf
    e = abs(ratio / n - 1.0)
    return n, e, e * float(span_s)


def rate_usable(fps: float, release_fps: float, span_s: float) -> bool:
    """Whether frames of a ``fps`` download land on a ``release_fps`` release over ``span_s`` (rule 4)."""
    n, e, drift = rate_drift(fps, release_fps, span_s)
    return n >= 1 and (e <= RATE_ROUNDING or drift <= 0.5 / float(release_fps))


# ----------------------------------------------------------------------------- decoding windows


@dataclass
class _Decoded:
    """Fingerprints of the frames decoded in the windows: sorted times, their hashes, trouble seen."""

    times: list[float] = field(default_factory=list)
    prints: list[str] = field(default_factory=list)
    error: str | None = None        # first decoding error's text
    error_after: float | None = None  # last frame time decoded before it (None: none)
    error_window: tuple[float, float] | None = None

    def add(self, t: float, fp: str) -> None:
        i = bisect.bisect_left(self.times, t)
        if i < len(self.times) and abs(self.times[i] - t) < 1e-9:
            return
        self.times.insert(i, t)
        self.prints.insert(i, fp)

    def nearest(self, target: float, tol: float) -> str | None:
        i = bisect.bisect_left(self.times, target)
        best = None
        for j in (i - 1, i):
            if 0 <= j < len(self.times) and abs(self.times[j] - target) <= tol:
                if best is None or abs(self.times[j] - target) < abs(self.times[best] - target):
                    best = j
        return None if best is None else self.prints[best]


def _windows(centres: Sequence[float], half: float) -> list[tuple[float, float]]:
    """Merged [start, end) windows of ``half`` seconds around each centre (gaps < MERGE_GAP_S joined)."""
    spans = sorted((max(0.0, c - half), c + half) for c in centres)
    merged: list[list[float]] = []
    for start, end in spans:
        if merged and start <= merged[-1][1] + MERGE_GAP_S:
            merged[-1][1] = max(merged[-1][1], end)
        else:
            merged.append([start, end])
    return [(s, e) for s, e in merged]


def _decode_windows(path: Path, windows: list[tuple[float, float]]) -> _Decoded:
    """One ``frames`` pass per window, fingerprinting every frame in it."""

    out = _Decoded()
    with VideoReader(path) as reader:
        for start, end in windows:
            last = None
            try:
                for frame in reader.frames(start=start, end=end, format="rgb24"):
                    out.add(frame.time, frame_fingerprint(frame.data))
                    last = frame.time
            except VideoError as exc:
                if out.error is None:
                    out.error, out.error_after, out.error_window = str(exc), last, (start, end)
    return out


def _last_decodable(path: Path, near: float) -> tuple[float | None, str | None]:
    """(time of the last frame that decodes from ``near - 10 s`` on, the error that stopped it)."""

    last, err = None, None
    with VideoReader(path) as reader:
        try:
            for frame in reader.frames(start=max(0.0, near - 10.0), format="gray"):
                last = frame.time
        except VideoError as exc:
            err = str(exc)
    return last, err


# ----------------------------------------------------------------------------- the check


def _probe(source, path: Path):
    try:
        return probe(path)
    except VideoError as exc:
        raise CorruptSourceError(
            f"source {source.id!r}: {path} cannot be read as a video ({exc}); it is truncated or not a video: "
            f"{refetch_hint(path)}", source_id=source.id) from exc


def _short_error(source, path: Path, original: Path, need_dl: float, need_release: float,
                 claimed: float | None, fps: float):
    """The error for a file without a frame at ``need_dl``: corrupt (claims more) or short."""
    last, err = _last_decodable(path, need_dl)
    end = f"t = {last:.3f} s" if last is not None else f"t < {max(0.0, need_dl - 10.0):.3f} s"
    if err is not None or (claimed is not None and claimed > (last or 0.0) + 1.5 / fps):
        said = f"the container says {claimed:.3f} s" if claimed is not None else "the container gives no duration"
        why = f": {err}" if err else ""
        return CorruptSourceError(
            f"source {source.id!r}: {original} is truncated at {end} ({said}{why}); the clips need source time "
            f"up to {need_release:.3f} s; {refetch_hint(original)}", source_id=source.id)
    return FormatUnavailableError(
        f"source {source.id!r}: {original} ends at {end}, but the clips need source time up to "
        f"{need_release:.3f} s (the release's video is {float(source.duration_s):.3f} s long): the host served "
        "a shorter version; fetch another format or the original file", source_id=source.id)


def _distances_text(times: Sequence[float], d: np.ndarray | None) -> str:
    if d is None:
        return "frames missing"
    return ", ".join(f"t = {float(t):.3f} s: " + ("skipped (before the file's start)" if int(x) == SKIPPED
                                                   else f"{int(x)} bits") for t, x in zip(times, d))


def check_source(source, path: Path, *, work_dir: Path, needed_until_s: float | None = None,
                 max_offset_frames: int = 5, progress: Callable[[str], None] | None = None,
                 needed_from_s: float | None = None) -> SourceCheck:
    """Check a fetched source file against its release (rules in the module docstring).

    Args:
        source: the release's :class:`orbit_dataset.release.Source` (id, url, width, height,
            fps, duration_s, fingerprint_times, fingerprints, sha256).
        path: the fetched file.
        work_dir: folder for an EAC file's equirectangular conversion (created when needed).
        needed_until_s: the last source time (release timeline, seconds) any selected clip
            needs; None = the last fingerprint time (decodability) and the release's duration
            (frame-rate drift).
        needed_from_s: the first source time any selected clip needs: with a negative offset
            (frames missing at the download's start) it must still lie in the download.
        max_offset_frames: largest time offset (frames of the download's rate) searched for.
        progress: ``progress(message)`` for the long steps (the EAC conversion).

    Returns:
        A :class:`SourceCheck`; render from its ``path`` at source time ``t + time_offset_s``.

    Raises:
        OrbitFileNotFoundError: ``path`` does not exist.
        ChecksumMismatchError: the SHA-256 differs from the release's.
        CorruptSourceError: the file does not open as a video, does not decode, or is truncated.
        WrongProjectionError: neither equirectangular of the whole sphere (rule 3) nor 3:2 EAC.
        FormatUnavailableError: an unusable frame rate, or a video shorter than needed.
        SourceMismatchError: the fingerprints match at no acceptable time offset.
    """
    path = Path(path)
    sid = source.id
    if not path.is_file():
        raise OrbitFileNotFoundError(f"source {sid!r}: {path} does not exist (fetch the source first)")
    if int(max_offset_frames) < 0:
        raise InvalidInputError(f"max_offset_frames must be an integer >= 0; got {max_offset_frames!r}")
    max_k = int(max_offset_frames)
    if source.sha256:
        actual = sha256_file(path)
        if actual != source.sha256.lower():
            raise ChecksumMismatchError(
                f"source {sid!r}: {path} has SHA-256 {actual}, the release expects {source.sha256}: it is another "
                f"file or an incomplete download; {refetch_hint(path)}", source_id=sid)
    info = _probe(source, path)
    projection = projection_of(info.width, info.height, (int(source.width), int(source.height)))
    seen = ""
    if projection is None:
        decision = _sphere_decision(path)
        if decision is not None and decision.full_sphere and decision.conclusive:
            projection = "equirectangular"  # another stored ratio of the whole sphere (metadata or frames show it)
        elif decision is not None and decision.defects:
            seen = "; " + "; ".join(d.seen for d in decision.defects)
    if projection is None:
        known = _KNOWN_LAYOUTS.get(tuple(int(x) for x in _ratio(info.width, info.height).split(":")), None)
        what = f" ({known}{seen})" if known else (f" ({seen[2:]})" if seen else "")
        raise WrongProjectionError(
            f"source {sid!r}: {path} is {info.width}x{info.height}, aspect {_ratio(info.width, info.height)}{what}; "
            f"accepted layouts: {_ACCEPTED}. Fetch the equirectangular version (YouTube: the projection the "
            "downloader asks for) or convert it yourself", source_id=sid)
    release_fps = float(source.fps)
    fps = float(info.fps) if info.fps else 0.0
    if fps <= 0:
        raise FormatUnavailableError(f"source {sid!r}: {path} declares no frame rate (the release's is "
                                     f"{release_fps:g} frames/s); fetch another format", source_id=sid)
    times = [float(t) for t in source.fingerprint_times]
    expected = list(source.fingerprints)
    if len(times) != len(expected):
        raise SourceMismatchError(f"source {sid!r}: the release gives {len(times)} fingerprint times but "
                                  f"{len(expected)} fingerprints (a broken release)", source_id=sid)
    need = float(needed_until_s) if needed_until_s is not None else max(times, default=0.0)
    need = max([need] + times)
    span = float(needed_until_s) if needed_until_s is not None else max(float(source.duration_s), need)
    if not rate_usable(fps, release_fps, span):
        n, e, drift = rate_drift(fps, release_fps, span)
        how = ("lower than the release's" if n < 1 else
               f"{e * 100:.3f} % off {'the release rate' if n == 1 else f'{n} x the release rate'}, drifting "
               f"{drift:.3f} s over the {span:.1f} s the clips use (at most half a frame, "
               f"{0.5 / release_fps:.3f} s, allowed)")
        raise FormatUnavailableError(
            f"source {sid!r}: {path} is {fps:g} frames/s but the release's source is {release_fps:g} frames/s "
            f"({how}); fetch a format at {release_fps:g} frames/s (or an integer multiple)", source_id=sid)

    warnings: list[str] = []
    render_path, eq_w, eq_h = path, info.width, info.height
    if projection == "eac-3x2":
        render_path = convert_eac(path, Path(work_dir), source_id=sid, progress=progress)
        eq_w, eq_h = 4 * (info.width // 3), 2 * (info.width // 3)
        warnings.append(f"converted from EAC 3x2 {info.width}x{info.height} to equirectangular {eq_w}x{eq_h} "
                        f"({render_path.name})")
    if (eq_w, eq_h) != (int(source.width), int(source.height)):
        warnings.append(f"resolution {eq_w}x{eq_h} differs from the release's {source.width}x{source.height} "
                        "(renders still match: K is in output pixels)")
    if abs(fps / release_fps - 1.0) > RATE_ROUNDING:
        warnings.append(f"frame rate {fps:g} differs from the release's {release_fps:g} frames/s (frames are "
                        "matched by timestamp)")

    dt = 1.0 / fps
    tol = 0.5 * dt
    reach = max_k + 1
    claimed = float(info.duration) if info.duration else None
    decoded = _decode_windows(render_path, _windows(times, reach * dt + tol + 1e-6)) if times else _Decoded()
    measured = {k: [OUTSIDE if t + k * dt < -tol else decoded.nearest(t + k * dt, tol) for t in times]
                for k in range(-reach, reach + 1)}  # before t = 0: skipped for that k (a download missing its start)
    search = choose_offset(expected, measured, max_k)
    if search.offset is None:
        if decoded.error is not None or (times and (not decoded.times or decoded.times[-1] < times[-1] - tol)):
            raise _short_error(source, render_path, path, max(times) if times else need, need, claimed, fps)
        zero = search.distances.get(0)
        best = min((k for k in search.totals if search.totals[k] is not None and abs(k) <= max_k),
                   key=lambda k: (search.totals[k], abs(k)), default=None)
        best_text = (f"\n  at the best offset, {best:+d} frames ({best * dt:+.3f} s): "
                     f"{_distances_text(times, search.distances[best])}" if best not in (None, 0) else "")
        raise SourceMismatchError(
            f"source {sid!r}: {path} is not the release's video: {search.detail}.\n"
            f"  fingerprint distances at offset 0 (at most {FINGERPRINT_MATCH_BITS} bits match): "
            f"{_distances_text(times, zero)}{best_text}\n"
            f"It is another video, another edit, or shifted by more than {max_k} frames; "
            f"{refetch_hint(path)}", source_id=sid)
    k = search.offset
    offset_s = k / fps
    if not any(e != FLAT_FINGERPRINT for e in expected):
        warnings.append("the release gives no verifiable fingerprints: the video's identity and time offset "
                        "are not checked")
    if k:
        warnings.append(f"time offset {k:+d} frames ({offset_s:+.3f} s): download time = release time "
                        f"{'+' if k > 0 else '-'} {abs(offset_s):.3f} s")
    if decoded.error is not None and decoded.error_window is not None:
        if decoded.error_window[0] <= need + offset_s + tol:
            raise CorruptSourceError(
                f"source {sid!r}: {path} fails to decode after t = {decoded.error_after or 0.0:.3f} s "
                f"({decoded.error}); {refetch_hint(path)}", source_id=sid)
    if needed_from_s is not None and float(needed_from_s) + offset_s < -tol:
        raise FormatUnavailableError(
            f"source {sid!r}: {path} starts {-offset_s:.3f} s later than the release's video (offset {k:+d} "
            f"frames), so the clip frame at source time {float(needed_from_s):.3f} s is not in it; fetch the "
            "complete video", source_id=sid)
    need_dl = need + offset_s
    last_seen = decoded.times[-1] if decoded.times else None
    if need_dl > 0 and decoded.nearest(need_dl, 0.5 / release_fps) is None and \
            (last_seen is None or last_seen < need_dl - 0.5 / release_fps):
        tail = _decode_windows(render_path, [(max(0.0, need_dl - 0.5 / release_fps),
                                              need_dl + 0.5 / release_fps + 1e-6)])
        if tail.error is not None or not tail.times:
            raise _short_error(source, render_path, path, need_dl, need, claimed, fps)
        last_seen = tail.times[-1]
    duration = claimed if claimed is not None else ((last_seen or 0.0) + dt)
    dists = search.distances.get(k)
    return SourceCheck(path=render_path, projection=projection, width=int(info.width), height=int(info.height),
                       fps=fps, duration_s=float(duration), time_offset_s=float(offset_s),
                       max_distance=int(dists.max()) if dists is not None and dists.size else 0,
                       warnings=warnings)
