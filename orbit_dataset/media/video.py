"""Video decoding and encoding (the only module that imports PyAV).

Time conventions: a frame's time is its presentation timestamp in seconds,
measured from the stream's declared start (``(pts - start_time) * time_base``).
Frames are matched to ground truth by these times, never by a frame count a
container reports (containers are often wrong: the Valiant360 test clip
reports 123 frames and decodes 120).

Decoding streams: frames are produced one at a time (optionally decoded ahead
in a background thread into a bounded queue), so a clip is never held in
memory. Encoding writes to a temporary name beside the target and renames it on
success, so a half-written video is never visible.
"""

from __future__ import annotations

import hashlib
import json
import os
import queue
import threading
from collections import deque
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Iterable, Iterator

import av
import cv2
import numpy as np

from orbit_dataset.canonical import sha256_file
from orbit_dataset.errors import FrameNotFoundError, InvalidInputError, OrbitFileNotFoundError, VideoError
from orbit_dataset.files import atomic_write_text
from orbit_dataset.media.frame_record import frame_record_path, x264_version

#: Pixel formats a decoded frame can be delivered in.
FORMATS = ("rgb24", "yuv420p", "gray")

_CONTAINERS = {".mp4": "mp4", ".mkv": "matroska", ".mov": "mov", ".avi": "avi"}


@dataclass(frozen=True)
class ColorTags:
    """Colour metadata of a stream (FFmpeg enum values), copied onto rendered clips."""

    colorspace: int = 2  # unspecified
    color_range: int = 0  # unspecified
    color_primaries: int = 2
    color_trc: int = 2


@dataclass(frozen=True)
class VideoInfo:
    """What a container says about its first video stream.

    ``reported_frames`` and ``duration`` are the container's claims and may be
    wrong; use decoded timestamps for anything that must be exact.
    """

    path: str
    width: int
    height: int
    fps: Fraction
    duration: float | None
    reported_frames: int | None
    codec: str
    pix_fmt: str
    time_base: Fraction
    color: ColorTags = field(default_factory=ColorTags)


@dataclass
class Frame:
    """One decoded frame.

    ``time``: presentation time in seconds (from the stream start); ``index``:
    decode-order index counted from the first frame delivered; ``data``: uint8
    (H, W, 3) RGB, (H, W) gray, or a (Y, U, V) tuple of planes for ``yuv420p``
    (Y (H, W), U and V (H/2, W/2); views into the decoder's buffer, valid while
    this object lives).
    """

    time: float
    index: int
    data: object
    _keepalive: object = field(default=None, repr=False)


def _open_input(path) -> av.container.InputContainer:
    p = Path(path)
    if not p.exists():
        raise OrbitFileNotFoundError(f"video file not found: {p}")
    try:
        container = av.open(str(p))
    except (av.FFmpegError, OSError) as exc:
        raise VideoError(f"cannot open video {p}: {exc}. Is it a complete, valid video file?") from exc
    if not container.streams.video:
        container.close()
        raise VideoError(f"{p} has no video stream")
    return container


def _info(path, container) -> VideoInfo:
    stream = container.streams.video[0]
    ctx = stream.codec_context
    rate = stream.average_rate or stream.guessed_rate or stream.base_rate
    duration = None
    if stream.duration is not None and stream.time_base is not None:
        duration = float(stream.duration * stream.time_base)
    elif container.duration is not None:
        duration = container.duration / 1_000_000
    color = ColorTags(
        int(getattr(ctx, "colorspace", 2) or 2),
        int(getattr(ctx, "color_range", 0) or 0),
        int(getattr(ctx, "color_primaries", 2) or 2),
        int(getattr(ctx, "color_trc", 2) or 2),
    )
    return VideoInfo(
        path=str(path),
        width=ctx.width,
        height=ctx.height,
        fps=Fraction(rate) if rate else Fraction(0),
        duration=duration,
        reported_frames=stream.frames or None,
        codec=ctx.name,
        pix_fmt=ctx.pix_fmt or "",
        time_base=Fraction(stream.time_base),
        color=color,
    )


def probe(path) -> VideoInfo:
    """Read a video's container metadata (no decoding)."""
    container = _open_input(path)
    try:
        return _info(path, container)
    finally:
        container.close()


def _convert(frame: av.VideoFrame, fmt: str):
    if fmt == "rgb24":
        return frame.to_ndarray(format="rgb24"), None
    if fmt == "gray":
        return frame.to_ndarray(format="gray"), None
    if frame.format.name not in ("yuv420p", "yuvj420p"):
        frame = frame.reformat(format="yuv420p")
    w, h = frame.width, frame.height
    planes = []
    for i, (pw, ph) in enumerate(((w, h), ((w + 1) // 2, (h + 1) // 2), ((w + 1) // 2, (h + 1) // 2))):
        plane = frame.planes[i]
        arr = np.frombuffer(plane, dtype=np.uint8).reshape(-1, plane.line_size)[:ph, :pw]
        planes.append(arr)
    return tuple(planes), frame


class VideoReader:
    """Streaming decoder of a video file's first video stream.

    Args:
        path: video file.
        thread_type: FFmpeg decoder threading, ``"AUTO"`` (frame + slice; fastest on
            ordinary single-slice H.264), ``"FRAME"``, ``"SLICE"`` or ``"NONE"``.
        threads: decoder thread count, 0 = FFmpeg's choice.

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, path, thread_type: str = "AUTO", threads: int = 0):
        self.path = str(path)
        self._container = _open_input(path)
        self._stream = self._container.streams.video[0]
        try:
            self._stream.thread_type = thread_type
            if threads:
                self._stream.codec_context.thread_count = threads
        except (ValueError, TypeError) as exc:
            self.close()
            raise InvalidInputError(f"thread_type must be AUTO, FRAME, SLICE or NONE; got {thread_type!r}") from exc
        self.info = _info(path, self._container)
        tb = self._stream.time_base
        start = self._stream.start_time
        self._tb = Fraction(tb)
        self._start_pts = start if start is not None else 0
        self._used = False
        #: Frames the decoder has produced so far (matched or not): what decoding cost.
        self.decoded_frames = 0
        #: Seeks made so far.
        self.seeks = 0

    def __enter__(self) -> "VideoReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._container.close()

    def _time(self, pts: int) -> float:
        return float((pts - self._start_pts) * self._tb)

    def keyframe_times(self) -> np.ndarray:
        """Presentation times (s, sorted) of the stream's keyframes, where a seek can land.

        Read from the container's index (MP4 sample table, Matroska cues) without decoding;
        MP4 indexes hold decode times, shifted here by the first keyframe's pts - dts. A
        container with no index (or no keyframe in it) is scanned packet by packet (demuxing
        only: the file is read, nothing is decoded). Only a decode plan's cost estimate
        depends on these times: a seek always lands on a real keyframe before its target.
        """
        entries = [e.timestamp for e in self._stream.index_entries if e.is_keyframe]
        if entries:
            shift = 0
            for packet in self._container.demux(self._stream):  # the first packet: pts - dts of a keyframe
                if packet.pts is not None and packet.dts is not None and packet.is_keyframe:
                    shift = packet.pts - packet.dts if self._container.format.name.startswith("mov") else 0
                    break
            self._used = True  # the next decode seeks back to its start
            return np.unique([self._time(ts + shift) for ts in entries])
        times = []
        for packet in self._container.demux(self._stream):
            if packet.is_keyframe and packet.pts is not None:
                times.append(self._time(packet.pts))
        self._used = True
        return np.unique(np.asarray(times, dtype=np.float64))

    def _decoded(self, start: float):
        """Yield (time, av_frame) from ``start`` seconds on (seeking to the keyframe before it)."""
        if start > 0 or self._used:
            target = self._start_pts + int(Fraction(max(start, 0.0)) / self._tb)
            try:
                self._container.seek(target, stream=self._stream, backward=True, any_frame=False)
            except av.FFmpegError as exc:
                raise VideoError(f"cannot seek to {start:.3f} s in {self.path}: {exc}") from exc
            self.seeks += 1
        self._used = True
        try:
            for frame in self._container.decode(self._stream):
                self.decoded_frames += 1
                if frame.pts is None:
                    continue
                yield self._time(frame.pts), frame
        except av.FFmpegError as exc:
            raise VideoError(f"decoding {self.path} failed: {exc}. The file may be truncated or corrupt") from exc

    def frames(self, start: float = 0.0, end: float | None = None, format: str = "rgb24",
               prefetch: int = 0) -> Iterator[Frame]:
        """Decode frames with ``start - eps <= time < end`` in presentation order.

        Args:
            start, end: seconds from the stream start (end None = to the last frame).
            format: ``"rgb24"``, ``"yuv420p"`` (zero-copy planes) or ``"gray"``.
            prefetch: if > 0, decode ahead in a background thread, holding at most
                this many frames (overlaps decoding with the caller's work).
        """
        if format not in FORMATS:
            raise InvalidInputError(f"format must be one of {FORMATS}; got {format!r}")
        eps = 1e-6

        def produce():
            index = 0
            for t, frame in self._decoded(start):
                if t < start - eps:
                    continue
                if end is not None and t >= end - eps:
                    break
                data, keep = _convert(frame, format)
                yield Frame(t, index, data, keep if keep is not None else frame)
                index += 1

        if prefetch <= 0:
            yield from produce()
        else:
            yield from _prefetched(produce(), prefetch)

    def frames_at(self, timestamps: Iterable[float], tolerance: float | None = None,
                  format: str = "rgb24", prefetch: int = 0, seek_at: Iterable[int] = ()) -> Iterator[Frame]:
        """Decode the frame nearest each target timestamp, in one streaming pass.

        Args:
            timestamps: non-decreasing target times in seconds (e.g. a clip's GT times).
            tolerance: largest allowed |frame time - target| in seconds (default:
                0.5 / fps, half a frame interval).
            format, prefetch: as in :meth:`frames`.
            seek_at: positions in ``timestamps`` where decoding restarts from the keyframe
                before ``target - tolerance`` instead of decoding through the frames
                between (a decode plan: ``orbit_builder.render.decode_plan``). The frames
                delivered are the same either way; only the frames decoded differ.

        Yields:
            One :class:`Frame` per target (``index`` = position in ``timestamps``).

        Raises:
            FrameNotFoundError: no frame lies within ``tolerance`` of a target.
        """
        targets = np.asarray(list(timestamps), dtype=np.float64)
        if targets.size == 0:
            return
        if prefetch > 0:
            yield from _prefetched(self.frames_at(targets, tolerance, format, seek_at=seek_at), prefetch)
            return
        restart = {int(k) for k in seek_at if 0 < int(k) < targets.size}
        if np.any(np.diff(targets) < 0) or not np.all(np.isfinite(targets)):
            raise InvalidInputError("timestamps must be finite and non-decreasing")
        if tolerance is None:
            fps = float(self.info.fps) if self.info.fps else 30.0
            tolerance = 0.5 / fps
        window: deque = deque()
        decoded = self._decoded(max(0.0, float(targets[0]) - tolerance))
        exhausted = False
        for k, target in enumerate(targets):
            if k in restart and not (window and window[-1][0] >= target - tolerance):
                window.clear()  # nothing decoded so far is needed again: jump to the next run
                decoded = self._decoded(float(target) - tolerance)
                exhausted = False
            while window and window[0][0] < target - tolerance:
                window.popleft()
            while not exhausted and (not window or window[-1][0] <= target + tolerance):
                try:
                    t, frame = next(decoded)
                except StopIteration:
                    exhausted = True
                    break
                if t >= target - tolerance:
                    window.append((t, frame))
            candidates = [(abs(t - target), t, f) for t, f in window if abs(t - target) <= tolerance]
            if not candidates:
                near = f"; nearest decoded frame at {window[0][0]:.6f} s" if window else ""
                raise FrameNotFoundError(
                    f"no frame of {self.path} within {tolerance * 1e3:.2f} ms of t = {target:.6f} s{near}. "
                    "The video may be shorter, have another frame rate, or be offset in time"
                )
            _, t, frame = min(candidates, key=lambda c: c[0])
            data, keep = _convert(frame, format)
            yield Frame(t, k, data, keep if keep is not None else frame)


def _prefetched(generator, depth: int):
    """Run ``generator`` in a thread, handing items over through a queue of ``depth``."""
    q: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()
    done = object()

    def worker():
        try:
            for item in generator:
                while not stop.is_set():
                    try:
                        q.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
            q.put(done)
        except BaseException as exc:  # handed to the consumer
            q.put(exc)

    thread = threading.Thread(target=worker, name="orbit-decode", daemon=True)
    thread.start()
    try:
        while True:
            item = q.get()
            if item is done:
                return
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        stop.set()
        while thread.is_alive():
            try:
                q.get_nowait()
            except queue.Empty:
                thread.join(timeout=0.05)


def read_frame(path, time: float = 0.0, tolerance: float | None = None) -> tuple[float, np.ndarray]:
    """The RGB frame nearest ``time`` seconds: (its time, uint8 (H, W, 3))."""
    with VideoReader(path) as reader:
        frame = next(reader.frames_at([time], tolerance=tolerance))
        return frame.time, frame.data


#: x264 options every H.264 writer sets, whatever the caller asks: the ones whose result could
#: otherwise depend on timing or on the machine. Frame threads (a fixed count, never 0 =
#: 1.5 x the cores) give the same bytes run to run; sliced threads split frames by thread count;
#: a lookahead thread pool and ``non-deterministic=1`` let thread timing decide. Recorded with
#: each release's render settings (``orbit_builder.authoring.fingerprints.render_settings``).
X264_PINNED = "sliced-threads=0:lookahead-threads=1:non-deterministic=0"


def encoder_versions() -> dict:
    """Versions of the libraries whose code decides a clip's bytes: OpenCV, NumPy, PyAV and its
    FFmpeg libraries (libx264's own build is in each file: :func:`x264_version`)."""
    return {"opencv": cv2.__version__, "numpy": np.__version__, "pyav": av.__version__,
            "ffmpeg": {k: ".".join(map(str, v)) for k, v in sorted(av.library_versions.items())}}


class VideoWriter:
    """Encode frames to a video file, atomically.

    Args:
        path: output file; the container follows the suffix (.mp4, .mkv, .mov).
        width, height: frame size (even, for 4:2:0).
        fps: frame rate (int, float or Fraction, e.g. Fraction(30000, 1001)).
        crf: x264 constant rate factor (quality; lower = better, 18 is visually lossless).
        preset: x264 preset (speed/size trade-off). "superfast" at crf 18 costs half the
            CPU of "veryfast" for ~20 % more bytes, still visually lossless.
        gop: keyframe interval in frames (short GOP = fast random access).
        lossless: FFV1 instead of H.264 (bit-exact; needs a .mkv path); planar RGB
            (bgr0) for :meth:`write_rgb`, yuv420p for :meth:`write_yuv420`.
        color: colour tags to record (copy the source's so players convert alike).
        threads: encoder threads (fixed, so the same inputs give the same bytes; >= 1: x264's
            0 means "1.5 x the cores", which differs between machines).
        x264_params: extra x264 options, ``key=value`` joined by ``:`` (e.g. ``"cabac=0"``);
            :data:`X264_PINNED` is always added.
        frame_record: also write ``.<name>.frames.json`` beside the video (atomically, with it):
            the SHA-256 of each frame as handed to the encoder (:attr:`frame_sha256`) and the
            video's SHA-256, which ``orbit verify --exact`` uses to tell different pixels from
            a different encoder.

    Frame i gets pts i in a 1/fps time base, so frame i is at time i / fps.
    The file appears under ``path`` only when :meth:`close` succeeds.
    """

    def __init__(self, path, width: int, height: int, fps, *, crf: int = 18, preset: str = "superfast",
                 gop: int = 30, lossless: bool = False, color: ColorTags | None = None,
                 threads: int = 2, rgb_input: bool | None = None, x264_params: str = "",
                 frame_record: bool = False):
        self.path = Path(path)
        if isinstance(threads, bool) or int(threads) != threads or threads < 1:
            raise InvalidInputError(f"encoder threads must be an integer >= 1; got {threads!r} (0 would let x264 "
                                    "pick 1.5 x the cores, different bytes on different machines)")
        self.frame_record = bool(frame_record)
        #: SHA-256 (16 hex digits) of each frame's bytes as encoded (Y, U, V planes or RGB).
        self.frame_sha256: list[str] = []
        suffix = self.path.suffix.lower()
        if suffix not in _CONTAINERS:
            raise InvalidInputError(f"video path must end in one of {sorted(_CONTAINERS)}; got {self.path.name!r}")
        if lossless and suffix != ".mkv":
            raise InvalidInputError(f"lossless (FFV1) output needs a .mkv path; got {self.path.name!r}")
        if width % 2 or height % 2 or width <= 0 or height <= 0:
            raise InvalidInputError(f"frame size must be positive and even; got {width}x{height}")
        self.width, self.height = int(width), int(height)
        self.rate = Fraction(fps).limit_denominator(1_000_000)
        if self.rate <= 0:
            raise InvalidInputError(f"fps must be > 0; got {fps!r}")
        self.lossless = lossless
        self._rgb_lossless = bool(lossless and rgb_input is not False)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.partial")
        self._container = av.open(str(self._tmp), "w", format=_CONTAINERS[suffix])
        try:
            if lossless:
                stream = self._container.add_stream("ffv1", rate=self.rate)
                stream.pix_fmt = "bgr0" if self._rgb_lossless else "yuv420p"
            else:
                stream = self._container.add_stream("libx264", rate=self.rate)
                stream.pix_fmt = "yuv420p"
                stream.options = {
                    "crf": str(int(crf)),
                    "preset": preset,
                    "x264-params": f"keyint={int(gop)}:min-keyint={int(gop)}:scenecut=0"
                    + (f":{x264_params}" if x264_params else "") + f":{X264_PINNED}",
                }
                stream.codec_context.gop_size = int(gop)
            stream.width, stream.height = self.width, self.height
            stream.time_base = Fraction(1) / self.rate
            # x264 is fastest with frame threads; FFV1 only slices. A fixed count keeps bytes reproducible.
            stream.codec_context.thread_type = "SLICE" if lossless else "FRAME"
            stream.codec_context.thread_count = int(threads)
            if color is not None:
                ctx = stream.codec_context
                ctx.colorspace, ctx.color_range = color.colorspace, color.color_range
                ctx.color_primaries, ctx.color_trc = color.color_primaries, color.color_trc
        except (av.FFmpegError, ValueError) as exc:
            self._abort()
            raise VideoError(f"cannot set up the encoder for {self.path}: {exc}") from exc
        self._stream = stream
        self._frame_tb = Fraction(1) / self.rate
        self._color = color
        self._n = 0
        self._closed = False

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self._abort()

    @property
    def frames_written(self) -> int:
        return self._n

    def _encode(self, frame: av.VideoFrame) -> None:
        frame.pts = self._n
        frame.time_base = self._frame_tb  # the muxer may change the stream's time base
        if self._color is not None:
            frame.colorspace, frame.color_range = self._color.colorspace, self._color.color_range
        try:
            for packet in self._stream.encode(frame):
                self._container.mux(packet)
        except av.FFmpegError as exc:
            self._abort()
            raise VideoError(f"encoding frame {self._n} of {self.path} failed: {exc}") from exc
        self._n += 1

    def write_rgb(self, image: np.ndarray) -> None:
        """Append one uint8 (height, width, 3) RGB frame."""
        img = np.asarray(image)
        if img.dtype != np.uint8 or img.shape != (self.height, self.width, 3):
            raise InvalidInputError(
                f"frame must be uint8 ({self.height}, {self.width}, 3); got {img.dtype} {img.shape}"
            )
        img = np.ascontiguousarray(img)
        self.frame_sha256.append(hashlib.sha256(img.data).hexdigest()[:16])
        frame = av.VideoFrame.from_ndarray(img, format="rgb24")
        target = self._stream.pix_fmt
        if target != "rgb24":
            frame = frame.reformat(format=target)
        self._encode(frame)

    def write_yuv420(self, y: np.ndarray, u: np.ndarray, v: np.ndarray) -> None:
        """Append one frame given as 4:2:0 planes: Y (H, W), U and V (H/2, W/2), uint8."""
        h, w = self.height, self.width
        for name, plane, shape in (("Y", y, (h, w)), ("U", u, (h // 2, w // 2)), ("V", v, (h // 2, w // 2))):
            if plane.dtype != np.uint8 or plane.shape != shape:
                raise InvalidInputError(f"{name} plane must be uint8 {shape}; got {plane.dtype} {plane.shape}")
        if self._stream.pix_fmt != "yuv420p":
            raise InvalidInputError("this writer was opened for RGB input (lossless bgr0); use write_rgb")
        digest = hashlib.sha256()
        for plane in (y, u, v):
            digest.update(np.ascontiguousarray(plane).data)
        self.frame_sha256.append(digest.hexdigest()[:16])
        frame = av.VideoFrame(w, h, "yuv420p")
        for i, plane in enumerate((y, u, v)):
            dst = frame.planes[i]
            view = np.frombuffer(dst, dtype=np.uint8).reshape(-1, dst.line_size)
            view[: plane.shape[0], : plane.shape[1]] = plane
        self._encode(frame)

    def close(self) -> Path:
        """Flush the encoder, finish the file and move it to ``path``. Returns the path."""
        if self._closed:
            return self.path
        try:
            for packet in self._stream.encode(None):
                self._container.mux(packet)
            self._container.close()
        except av.FFmpegError as exc:
            self._abort()
            raise VideoError(f"finishing {self.path} failed: {exc}") from exc
        self._closed = True
        if self.frame_record:
            record = {"video_sha256": sha256_file(self._tmp), "frame_sha256": self.frame_sha256,
                      "x264": x264_version(self._tmp), "versions": encoder_versions()}
            atomic_write_text(frame_record_path(self.path), json.dumps(record, indent=1) + "\n")
        os.replace(self._tmp, self.path)
        return self.path

    def _abort(self) -> None:
        """Drop the partial file (nothing half-written stays visible)."""
        if getattr(self, "_closed", False):
            return
        self._closed = True
        try:
            self._container.close()
        except Exception:  # noqa: BLE001 - already failing; the partial file is removed below
            pass
        try:
            self._tmp.unlink()
        except FileNotFoundError:
            pass
