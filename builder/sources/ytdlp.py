"""Fetch a 360° source video through yt-dlp (YouTube, and every other host yt-dlp knows).

Design:

* **Python API, not the CLI.** ``yt_dlp.YoutubeDL(params)`` is driven directly, so no URL is
  ever parsed as a command-line option; URLs are still checked first (:func:`check_url`:
  http/https/``youtube://`` only, no leading ``-``, no whitespace or control characters), so
  nothing that *looks* like an option reaches any tool either. yt-dlp is an optional extra
  (``pip install 'orbit-dataset[download]'``), imported lazily.
* **Two steps.** ``extract_info(url, download=False)`` lists the formats the host offers;
  :func:`choose_format` (pure) picks the one closest to the release's resolution and frame
  rate; a second ``YoutubeDL`` with ``format`` = that one format id downloads it from the same
  info dict (no merge, no postprocessors, no fixups, no playlist, so ffmpeg is never needed).
* **Equirectangular, not EAC.** For 360° videos YouTube serves an equi-angular cubemap (a 3:2
  frame of six cube faces) to browsers; with an *empty* ``User-Agent`` it serves the
  equirectangular (2:1) encoding (the known workaround, ytdl-org/youtube-dl#15267,
  yt-dlp/yt-dlp#9903). :class:`YtdlpOptions` sends the empty user agent by default; yt-dlp
  then sends the header ``User-Agent:`` with an empty value (observed on the loopback server
  of the tests). Format dicts do not say the projection, so :func:`choose_format` ranks 2:1
  frames first and 3:2 ones (the EAC layout) after them; the source verification downstream
  checks the decoded frame aspect and converts an EAC layout or refuses.
* **Pacing and back-off** as yt-dlp's maintainers advise for YouTube (the ``-t sleep`` preset:
  ``--sleep-requests 0.75 --sleep-interval 10 --max-sleep-interval 20``; here 0.75 / 5 / 15 s),
  and exponential retry sleeps (``retry_sleep_functions``) for http, fragment, extractor and
  file-access retries.
* **Resume across a killed build.** The download goes to a work folder beside ``dest`` whose
  name depends only on ``dest`` (:func:`ytdlp_work_dir`), and yt-dlp's ``.part`` files are
  resumed (``continuedl``: a ``Range`` request), so a rerun after ``kill -9`` continues. A
  per-``dest`` lock file serialises concurrent builds. The finished file is moved to ``dest``
  with ``os.replace``; a half-written file is never visible there.
* **Result.** :func:`download_ytdlp` returns ``dest``; what was downloaded (format id, size,
  fps, codecs, container extension, extractor, video id, title, duration, projection hint) is
  written first, atomically, to ``dest.with_suffix('.info.json')`` (:func:`ytdlp_info_path`,
  :func:`read_ytdlp_info`). ``dest`` keeps the name it was given whatever the container
  (mp4 or webm): PyAV reads the container from the bytes, not the name.
* **Errors.** yt-dlp's errors (``DownloadError`` with its ``exc_info``, ``GeoRestrictedError``,
  HTTP statuses, and the YouTube extractor's playability messages) map to the typed
  :class:`~orbit_dataset.errors.SourceError` family by :func:`classify_ytdlp_error` (pure, on
  the message) and the original exception; yt-dlp's own text is kept in ours.
* **Quiet.** ``quiet``, ``no_warnings``, ``noprogress`` and a collecting logger: the library
  never prints; progress goes to an optional callback ``(downloaded_bytes, total_bytes|None)``.
"""

from __future__ import annotations

import errno
import json
import math
import os
import re
import shutil
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partialmethod
from pathlib import Path
from typing import Callable
from urllib.parse import parse_qs, urlparse

from orbit_builder.sources.ytdlp_errors import translate_ytdlp_error
from orbit_dataset.errors import (
    DiskFullError,
    FormatUnavailableError,
    InvalidInputError,
    MissingDependencyError,
    OrbitFileNotFoundError,
    SourceUnavailableError,
    UnsupportedSourceError,
)
from orbit_dataset.files import atomic_write_text, file_lock

INSTALL_HINT = "pip install 'orbit-dataset[download]'"
_YT_ID = re.compile(r"[A-Za-z0-9_-]{11}")
_YT_HOSTS = ("youtube.com", "www.youtube.com", "m.youtube.com", "music.youtube.com", "youtube-nocookie.com",
             "www.youtube-nocookie.com")
#: Video codecs PyAV decodes, best first (prefixes of yt-dlp's ``vcodec``).
DECODABLE_VCODECS = ("avc1", "avc3", "h264", "vp09", "vp9", "av01", "hev1", "hvc1", "hevc", "vp8")
_PREFERRED_VCODECS = ("avc1", "avc3", "h264", "vp09", "vp9", "av01")
#: Protocols yt-dlp downloads to one file by itself (no ffmpeg).
NATIVE_PROTOCOLS = ("http", "https", "http_dash_segments", "m3u8_native")


@dataclass(frozen=True)
class YtdlpOptions:
    """How yt-dlp is driven (pacing, retries, identity).

    Attributes:
        cookies: a Netscape ``cookies.txt`` (members-only / age-gated videos); yt-dlp may update it.
        user_agent: ``""`` (default) sends the empty user agent, the known way to get YouTube's
            equirectangular encoding instead of its equi-angular cubemap; ``None`` keeps yt-dlp's.
        sleep_requests: seconds between extractor requests.
        sleep_interval, max_sleep_interval: seconds slept before each download (random in the range).
        retries: http and fragment retries; extractor_retries: extractor (API) retries.
        retry_backoff, retry_backoff_max: retry n sleeps ``min(retry_backoff * 2**n, retry_backoff_max)`` s.
        rate_limit: download rate cap in bytes/s (None: unlimited).
        socket_timeout: seconds without data before a request times out.
        cache_dir: yt-dlp's cache folder (YouTube player code); None: yt-dlp's default, False: none.
        js_runtimes: JavaScript runtimes yt-dlp may use for YouTube's player challenges (e.g.
            ``("deno",)``, ``("node",)``); empty: yt-dlp's default (deno). Without a runtime (and the
            yt-dlp-ejs package) YouTube offers few or no formats: :class:`FormatUnavailableError`
            carrying yt-dlp's warnings.
    """

    cookies: str | None = None
    user_agent: str | None = ""
    sleep_requests: float = 0.75
    sleep_interval: float = 5.0
    max_sleep_interval: float = 15.0
    retries: int = 10
    extractor_retries: int = 3
    retry_backoff: float = 1.0
    retry_backoff_max: float = 60.0
    rate_limit: int | None = None
    socket_timeout: float = 30.0
    cache_dir: str | bool | None = None
    js_runtimes: tuple[str, ...] = ()


# --------------------------------------------------------------------------- URLs

def check_url(url: str) -> str:
    """Refuse a URL that could be read as an option or is not http(s)/``youtube://``.

    Returns:
        The URL to hand to yt-dlp (``youtube://`` and YouTube links made canonical).

    Raises:
        UnsupportedSourceError (an :class:`InvalidInputError`): a URL starting with ``-``, holding
            whitespace or control characters, with another scheme, or without a host.
    """
    if not isinstance(url, str) or not url:
        raise UnsupportedSourceError(f"source URL must be a non-empty string; got {url!r}")
    if url.startswith("-"):
        raise UnsupportedSourceError(f"source URL {url!r} starts with '-' and could be read as an option; "
                                     "give an http(s):// or youtube:// URL")
    bad = [c for c in url if c.isspace() or ord(c) < 32 or ord(c) == 127]
    if bad:
        raise UnsupportedSourceError(f"source URL {url!r} holds whitespace or control characters "
                                     f"({', '.join(sorted({repr(c) for c in bad}))}); percent-encode them")
    scheme = url.split("://", 1)[0].lower() if "://" in url else ""
    if scheme not in ("http", "https", "youtube", "yt"):
        raise UnsupportedSourceError(f"source URL {url!r}: yt-dlp sources must be http://, https:// or "
                                     "youtube://<video id>")
    try:
        watch = youtube_watch_url(url)
    except InvalidInputError as exc:
        raise UnsupportedSourceError(str(exc)) from None
    if not urlparse(watch).hostname:
        raise UnsupportedSourceError(f"source URL {url!r} has no host")
    return watch


def youtube_watch_url(url: str) -> str:
    """The canonical ``https://www.youtube.com/watch?v=<id>`` of a YouTube link.

    Accepts ``youtube://<id>`` (and ``yt://<id>``), ``youtu.be/<id>``, ``youtube.com/watch?v=<id>``
    (playlist and time parameters dropped), ``/shorts/<id>``, ``/embed/<id>``, ``/live/<id>``.
    Other http(s) URLs are returned unchanged (yt-dlp also serves Vimeo and others).

    Raises:
        InvalidInputError: a ``youtube://`` URL or YouTube link whose video id is not 11 of [A-Za-z0-9_-].
    """
    scheme, sep, rest = url.partition("://")
    if sep and scheme.lower() in ("youtube", "yt"):
        vid = rest.strip("/")
        if not _YT_ID.fullmatch(vid):
            raise InvalidInputError(f"{url!r}: a youtube:// URL holds an 11-character video id "
                                    "(letters, digits, '-' and '_'), e.g. youtube://dQw4w9WgXcQ")
        return f"https://www.youtube.com/watch?v={vid}"
    parsed = urlparse(url)
    host = (parsed.hostname or "").lower()
    vid = None
    if host in ("youtu.be", "www.youtu.be"):
        vid = parsed.path.strip("/").split("/")[0]
    elif host in _YT_HOSTS:
        parts = [p for p in parsed.path.split("/") if p]
        if parts[:1] == ["watch"]:
            vid = (parse_qs(parsed.query).get("v") or [""])[0]
        elif len(parts) >= 2 and parts[0] in ("shorts", "embed", "live", "v"):
            vid = parts[1]
        else:
            return url
    else:
        return url
    if not vid or not _YT_ID.fullmatch(vid):
        raise InvalidInputError(f"{url!r}: no valid YouTube video id in it (11 of [A-Za-z0-9_-])")
    return f"https://www.youtube.com/watch?v={vid}"


# --------------------------------------------------------------------------- formats

def _aspect_rank(f: dict) -> int:
    w, h = f.get("width"), f.get("height")
    if not w or not h:
        return 1
    a = w / h
    if abs(a - 2.0) <= 0.04:
        return 0  # equirectangular
    if abs(a - 1.5) <= 0.03:
        return 2  # 3:2, YouTube's equi-angular cubemap layout
    return 3


def _unusable(f: dict) -> str | None:
    """Why a format cannot be a source (None: usable)."""
    vcodec = (f.get("vcodec") or "").lower()
    protocol = (f.get("protocol") or "").lower()
    if protocol == "mhtml" or f.get("ext") == "mhtml" or str(f.get("format_id", "")).startswith("sb"):
        return "storyboard"
    if vcodec == "none" or (f.get("video_ext") == "none" and f.get("vcodec") is not None):
        return "no video"
    if not f.get("url"):
        return "no url"
    if f.get("has_drm"):
        return "DRM"
    if protocol and protocol.split("+")[0] not in NATIVE_PROTOCOLS:
        return f"protocol {protocol} needs an external downloader"
    if "+" in str(f.get("format_id", "")) or f.get("requested_formats"):
        return "needs an ffmpeg merge"
    if vcodec and not vcodec.startswith(DECODABLE_VCODECS):
        return f"codec {vcodec} not decodable"
    return None


def _describe(f: dict) -> str:
    fps = f.get("fps")
    return (f"{f.get('format_id')} {f.get('width') or '?'}x{f.get('height') or '?'}"
            f"@{fps if fps else '?'} {f.get('vcodec') or '?'} {f.get('ext') or '?'} {f.get('protocol') or '?'}")


def _format_key(f: dict, width: int, height: int, fps: float) -> tuple:
    """Sort key (smaller is better) of a usable format."""
    f_fps = f.get("fps")
    if not f_fps:
        fps_rank, fps_extra = 1, 0.0  # unknown: may well be right
    elif abs(f_fps - fps) <= 0.01 * fps:
        fps_rank, fps_extra = 0, 0.0
    elif f_fps > fps and abs(f_fps / fps - round(f_fps / fps)) < 0.01:
        fps_rank, fps_extra = 0, math.log(f_fps / fps)  # a multiple holds every frame time: size decides first
    else:
        fps_rank, fps_extra = 2, abs(math.log(f_fps / fps))
    def err(got, want):  # log-scale distance; too small loses detail: twice as bad as too large
        r = math.log(got / want)
        return r if r >= 0 else -2.0 * r

    w, h = f.get("width"), f.get("height")
    size = round(err(h, height) + (err(w, width) if w else err(h, height)), 6) if h else math.inf
    vcodec = (f.get("vcodec") or "").lower()
    codec_rank = 0 if vcodec.startswith(_PREFERRED_VCODECS) else (1 if vcodec else 2)
    hdr = 0 if (f.get("dynamic_range") or "SDR").upper() == "SDR" else 1
    if fps_rank == 2:
        return (_aspect_rank(f), hdr, fps_rank, fps_extra, size, codec_rank, -(f.get("tbr") or 0))
    return (_aspect_rank(f), hdr, fps_rank, size, fps_extra, codec_rank, -(f.get("tbr") or 0))


def choose_format(formats: list[dict], *, width: int, height: int, fps: float) -> dict:
    """The video format closest to the release's resolution and frame rate.

    Pure. Formats without video (audio-only), storyboards (mhtml), DRM, formats that need an
    ffmpeg merge or an external downloader, and codecs PyAV cannot decode are skipped. Of the
    rest the order is: 2:1 frames (equirectangular) before unknown size before 3:2 (the EAC
    layout) before others; SDR before HDR; the release's fps or an integer multiple of it (which
    holds every frame time), then unknown fps, then the nearest other fps; the size nearest in
    log scale (a smaller frame counts twice as much as a larger one); the exact fps before a
    multiple; avc1/vp9/av01 before other decodable codecs; then the higher bitrate.

    Args:
        formats: yt-dlp format dicts (``format_id``, ``url``, ``width``, ``height``, ``fps``,
            ``vcodec``, ``acodec``, ``protocol``, ``ext``, ...).
        width, height: the release's expected source size in pixels.
        fps: the release's expected frame rate.

    Returns:
        One of ``formats`` (the dict itself).

    Raises:
        InvalidInputError: non-positive width, height or fps.
        FormatUnavailableError: no usable format; the message lists each one offered and why not.
    """
    if not (width > 0 and height > 0 and fps > 0):
        raise InvalidInputError(f"width, height and fps must be > 0; got {width}, {height}, {fps}")
    usable, refused = [], []
    for f in formats or []:
        why = _unusable(f)
        (refused.append(f"{_describe(f)} ({why})") if why else usable.append(f))
    if not usable:
        offered = "; ".join(refused) or "none"
        raise FormatUnavailableError(
            f"no usable video format for {width}x{height}@{fps:g} (need a single-file video stream in "
            f"{'/'.join(_PREFERRED_VCODECS)}); offered: {offered}")
    return min(usable, key=lambda f: _format_key(f, width, height, float(fps)))


# --------------------------------------------------------------------------- download

class _Log:
    """A yt-dlp ``logger``: keeps the last messages instead of printing them."""

    def __init__(self, limit: int = 200):
        self.messages: deque[tuple[str, str]] = deque(maxlen=limit)

    def _add(self, level: str, msg) -> None:
        self.messages.append((level, str(msg)))

    debug, info = partialmethod(_add, "debug"), partialmethod(_add, "info")
    warning, error = partialmethod(_add, "warning"), partialmethod(_add, "error")

    def recent_warnings(self, n: int = 3) -> list[str]:
        return [m for lvl, m in self.messages if lvl == "warning" and "generic information extractor" not in m][-n:]


def _import_ytdlp():
    try:
        import yt_dlp  # lazy: heavy optional dependency
    except ImportError as exc:
        raise MissingDependencyError(f"fetching YouTube and other hosted videos needs yt-dlp: {INSTALL_HINT}") from exc
    return yt_dlp


def ytdlp_work_dir(dest) -> Path:
    """The work folder of a download to ``dest`` (same name on every run, so ``.part`` files resume)."""
    dest = Path(dest)
    return dest.with_name(f".{dest.name}.ytdlp")


def ytdlp_info_path(dest) -> Path:
    """Where :func:`download_ytdlp` records what it downloaded to ``dest``."""
    return Path(dest).with_suffix(".info.json")


def read_ytdlp_info(dest) -> dict:
    """The record written next to ``dest`` by :func:`download_ytdlp` (see :func:`ytdlp_info_path`).

    Raises:
        OrbitFileNotFoundError: no record (the file was not fetched by yt-dlp).
    """
    path = ytdlp_info_path(dest)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError as exc:
        raise OrbitFileNotFoundError(f"no yt-dlp record {path} for {dest}") from exc


@contextmanager
def _translated(yt_dlp, watch: str, source_id: str | None, log: _Log, where: Path):
    """Raise yt-dlp's errors, and a full disk, as our typed errors."""
    try:
        yield
    except yt_dlp.utils.YoutubeDLError as exc:
        raise translate_ytdlp_error(exc, url=watch, source_id=source_id, warnings=log.recent_warnings()) from exc
    except OSError as exc:
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            raise DiskFullError(f"source {source_id or watch!r}: disk full writing into {where}: {exc}; free space "
                                "or use --cache-dir on another disk", source_id=source_id) from exc
        raise


def _params(options: YtdlpOptions, log: _Log) -> dict:
    for name in ("sleep_requests", "sleep_interval", "max_sleep_interval", "retry_backoff", "retry_backoff_max",
                 "socket_timeout"):
        value = getattr(options, name)
        if not (isinstance(value, (int, float)) and value >= 0 and math.isfinite(value)):
            raise InvalidInputError(f"YtdlpOptions.{name} must be a finite number >= 0; got {value!r}")
    if options.retries < 0 or options.extractor_retries < 0:
        raise InvalidInputError(f"YtdlpOptions retries must be >= 0; got {options.retries}, "
                                f"{options.extractor_retries}")
    base, cap = float(options.retry_backoff), float(options.retry_backoff_max)

    def backoff(n: int) -> float:
        return min(base * 2.0 ** n, cap)

    params = {
        "quiet": True, "no_warnings": True, "noprogress": True, "logger": log, "color": "no_color",
        "noplaylist": True, "postprocessors": [], "fixup": "never", "updatetime": False,
        "continuedl": True, "nopart": False, "overwrites": False, "check_formats": False,
        "retries": int(options.retries), "fragment_retries": int(options.retries),
        "extractor_retries": int(options.extractor_retries), "file_access_retries": 3,
        "retry_sleep_functions": {k: backoff for k in ("http", "fragment", "extractor", "file_access")},
        "socket_timeout": float(options.socket_timeout),
        "sleep_interval_requests": float(options.sleep_requests) or None,
    }
    if options.sleep_interval > 0:
        params["sleep_interval"] = float(options.sleep_interval)
        params["max_sleep_interval"] = max(float(options.max_sleep_interval), float(options.sleep_interval))
    if options.rate_limit:
        params["ratelimit"] = int(options.rate_limit)
    if options.user_agent is not None:
        params["http_headers"] = {"User-Agent": options.user_agent}
    if options.cookies:
        cookies = Path(options.cookies).expanduser()
        if not cookies.is_file():
            raise OrbitFileNotFoundError(f"cookies file {str(cookies)!r} does not exist (a Netscape cookies.txt)")
        params["cookiefile"] = str(cookies)
    if options.js_runtimes:
        params["js_runtimes"] = {str(name).lower(): {} for name in options.js_runtimes}
    if options.cache_dir is not None:
        params["cachedir"] = options.cache_dir if options.cache_dir is False else str(options.cache_dir)
    return params


def _check_space(work: Path, fmt: dict, source_id: str | None) -> None:
    size = fmt.get("filesize") or fmt.get("filesize_approx")
    if not size:
        return
    done = sum(p.stat().st_size for p in work.glob("*.part")) if work.is_dir() else 0
    need = int(size * 1.02) - done + (16 << 20)
    free = shutil.disk_usage(work if work.is_dir() else work.parent).free
    if free < need:
        raise DiskFullError(f"source {source_id!r}: downloading format {fmt.get('format_id')} needs about "
                            f"{need / 1e6:.0f} MB in {work.parent}, only {free / 1e6:.0f} MB free; free space or "
                            "use --cache-dir on another disk", source_id=source_id)


def download_ytdlp(url: str, dest, *, width: int, height: int, fps: float,
                   options: YtdlpOptions = YtdlpOptions(),
                   progress: Callable[[int, int | None], None] | None = None,
                   source_id: str | None = None, overwrite: bool = False) -> Path:
    """Download the format of ``url`` closest to ``width`` x ``height`` @ ``fps`` to ``dest``.

    Args:
        url: ``youtube://<id>``, a YouTube link, or any http(s) page yt-dlp can extract.
        dest: the final file (its parent is created); the container may be mp4 or webm whatever
            its suffix. The record of what was fetched goes to :func:`ytdlp_info_path` (dest with
            suffix ``.info.json``): url, watch_url, extractor, id, title, duration, format_id,
            width, height, fps, vcodec, acodec, ext, protocol, filesize, user_agent, projection
            (``"equirectangular"`` for 2:1, ``"eac"`` for 3:2, else ``"unknown"``).
        width, height, fps: the release's expected source size and frame rate.
        options: pacing, retries, cookies, user agent (:class:`YtdlpOptions`).
        progress: called as ``progress(downloaded_bytes, total_bytes_or_None)`` while downloading.
        source_id: the release's source id, named in errors.
        overwrite: fetch again even when ``dest`` and its record exist (by default they are
            returned as they are: another build finished them while this one waited on the lock).

    Returns:
        ``dest`` (a complete file, renamed into place atomically).

    Raises:
        UnsupportedSourceError: a URL refused by :func:`check_url`, a playlist, or a site yt-dlp
            does not know. MissingDependencyError: yt-dlp is not installed.
        SourceRemovedError, SourcePrivateError, GeoBlockedError, RateLimitedError, NetworkError,
        DownloadTimeoutError, FormatUnavailableError, DiskFullError, SourceUnavailableError:
            the fetch failed (the message carries yt-dlp's text); a partial download is kept in
            :func:`ytdlp_work_dir` and resumed by the next call.
    """
    watch = check_url(url)
    dest = Path(dest)
    yt_dlp = _import_ytdlp()
    log = _Log()
    params = _params(options, log)
    dest.parent.mkdir(parents=True, exist_ok=True)
    work = ytdlp_work_dir(dest)
    info_path = ytdlp_info_path(dest)
    with file_lock(dest.with_name(f".{dest.name}.ytdlp.lock")):
        if not overwrite and dest.is_file() and info_path.is_file():
            return dest
        with _translated(yt_dlp, watch, source_id, log, dest.parent), yt_dlp.YoutubeDL(params) as ydl:
            info = ydl.extract_info(watch, download=False)
        if info is None or info.get("_type", "video") != "video":
            raise UnsupportedSourceError(f"source {source_id or url!r}: {watch} is a {info and info.get('_type')}, "
                                         "not one video; give the URL of the video itself", source_id=source_id)
        try:
            fmt = choose_format(info.get("formats") or [info], width=width, height=height, fps=fps)
        except FormatUnavailableError as exc:
            raise FormatUnavailableError(f"source {source_id or url!r} ({watch}): {exc}",
                                         source_id=source_id) from None
        work.mkdir(exist_ok=True)
        _check_space(work, fmt, source_id)
        for stale in work.iterdir():  # leftovers of another format (the host's list changed)
            if not stale.name.startswith(f"source.{fmt['format_id']}."):
                stale.unlink() if stale.is_file() else shutil.rmtree(stale, ignore_errors=True)

        def hook(d: dict) -> None:
            if progress is not None and d.get("status") in ("downloading", "finished"):
                progress(int(d.get("downloaded_bytes") or 0), d.get("total_bytes") or d.get("total_bytes_estimate"))

        dl_params = dict(params, format=str(fmt["format_id"]), progress_hooks=[hook],
                         outtmpl={"default": "source.%(format_id)s.%(ext)s"},
                         paths={"home": str(work), "temp": str(work)})
        with _translated(yt_dlp, watch, source_id, log, work), yt_dlp.YoutubeDL(dl_params) as ydl:
            done = ydl.process_ie_result(info, download=True)
        got = [Path(d["filepath"]) for d in (done or {}).get("requested_downloads") or [] if d.get("filepath")]
        if len(got) != 1 or not got[0].is_file():
            raise SourceUnavailableError(f"source {source_id or url!r}: yt-dlp reported no downloaded file for "
                                         f"format {fmt['format_id']} of {watch}", source_id=source_id)
        record = {
            "url": url, "watch_url": watch, "extractor": info.get("extractor_key"), "id": info.get("id"),
            "title": info.get("title"), "duration": info.get("duration"),
            **{k: fmt.get(k) for k in ("format_id", "width", "height", "fps", "vcodec", "acodec", "ext",
                                       "protocol", "filesize", "dynamic_range")},
            "bytes": got[0].stat().st_size, "user_agent": options.user_agent,
            "projection": {0: "equirectangular", 2: "eac"}.get(_aspect_rank(fmt), "unknown"),
        }
        with _translated(yt_dlp, watch, source_id, log, dest.parent):
            atomic_write_text(info_path, json.dumps(record, indent=1, default=str))
            os.replace(got[0], dest)  # the record first: a dest in place always has its record
        shutil.rmtree(work, ignore_errors=True)
    return dest
