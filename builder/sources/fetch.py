"""Get the 360° source video a release names into a local file, and prove it is the right one.

One provider per kind of URL (:func:`provider_for`):

====================  ===========  =============================================
URL                   provider     module
====================  ===========  =============================================
``synthetic://...``   synthetic    :func:`orbit_dataset.synthetic.render_video` (cached by URL)
``file://`` / a path  local        the file itself (never copied, never deleted)
``--source-dir DIR``  source-dir   ``DIR/<source id>.<ext>``, the URL's file name, or a
                                   yt-dlp style ``... [<youtube id>].<ext>``: used first
``https://.../x.mp4`` http         :mod:`orbit_builder.sources.http` (resume, retries, checksum)
YouTube, other pages  yt-dlp       :mod:`orbit_builder.sources.ytdlp` (``orbit-dataset[download]``)
``hf://...``          hub          :mod:`orbit_builder.sources.hub` (``huggingface_hub``)
====================  ===========  =============================================

An ``https://`` URL whose path ends in a video suffix (``.mp4``, ``.mkv``, ...) is a direct
download; any other page (Vimeo, a host's player page) goes to yt-dlp, which knows those
hosts. Plain ``http://`` is accepted only for loopback hosts (local mirrors, tests).

Every file handed out is checked against the release by
:func:`orbit_builder.sources.check.check_source` (SHA-256 when given, decodability, projection
— an equi-angular cubemap is converted —, frame rate, duration, frame fingerprints and a
constant time offset of a few frames). Before it, a direct (``http``) or Hub download whose
byte size is not the release's ``size_bytes`` is refused, and a direct download is stopped
while it arrives when the fingerprints of its first seconds do not match
(:mod:`orbit_builder.sources.early`). A passed check is remembered in the cache
(``verified/``, keyed by path, size, mtime and the release's expectations), so it runs once
per file. The cache's layout, the leases that keep a downloaded source while a build uses
it, and its clean-up are in :mod:`orbit_builder.sources.cache`; builds sharing a cache fetch
a source once.
"""

from __future__ import annotations

import dataclasses
import errno
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable
from urllib.parse import parse_qs, unquote, urlsplit

from orbit_builder.sources.content import find_by_content
from orbit_builder.sources.cache import (
    DOWNLOADING,
    Lease,
    discard_source,
    download_path,
    lock_path,
    synthetic_cache_path,
)
from orbit_builder.sources.check import SourceCheck, check_source
from orbit_builder.sources.eac import refetch_hint
from orbit_builder.sources.early import SIZED, EarlyCheck, check_size
from orbit_builder.sources.http import HttpOptions, download_http
from orbit_builder.sources.hub import download_hub_file
from orbit_builder.sources.ytdlp import YtdlpOptions, download_ytdlp
from orbit_dataset.errors import (
    DiskFullError,
    OrbitFileNotFoundError,
    SchemeNotAllowedError,
    SourceError,
    UnsupportedSourceError,
)
from orbit_dataset.files import atomic_write_text, file_lock
from orbit_dataset.release.schema import url_kind
from orbit_dataset.synthetic.video import render_video

VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov", ".webm", ".avi", ".m4v")
#: Every URL kind (``orbit_dataset.release.schema.URL_KINDS``); ``allowed_kinds`` picks from these.
ALL_KINDS = ("https", "youtube", "hf", "file", "synthetic")
#: Kinds a release fetched from the Hub may use: a remote release may not name files on this machine.
REMOTE_RELEASE_KINDS = ("https", "youtube", "hf", "synthetic")


@dataclass(frozen=True)
class FetchOptions:
    """How sources are fetched (JSON-able: it travels to worker processes).

    Attributes:
        allowed_kinds: URL kinds a source may use (None: all of :data:`ALL_KINDS`); a source of
            another kind fails with :class:`SchemeNotAllowedError`.
        keep_sources: keep downloaded sources after their clips are built (default: delete them,
            so a full build needs the disk of ``workers`` sources at a time, not of all 77).
        cookies: a Netscape cookies.txt for yt-dlp (members-only or age-gated videos).
        http: keyword arguments of :class:`orbit_builder.sources.http.HttpOptions`.
        ytdlp: keyword arguments of :class:`orbit_builder.sources.ytdlp.YtdlpOptions`.
        hub_endpoint: Hugging Face endpoint (default: ``HF_ENDPOINT`` or huggingface.co).
        max_offset_frames: largest constant time offset (in frames) corrected between a
            download and the release.
        early_check: check the fingerprints of a direct (``https``) download's first seconds
            while it arrives and stop a wrong one (:mod:`orbit_builder.sources.early`).
    """

    allowed_kinds: tuple[str, ...] | None = None
    keep_sources: bool = False
    cookies: str | None = None
    http: dict = field(default_factory=dict)
    ytdlp: dict = field(default_factory=dict)
    hub_endpoint: str | None = None
    max_offset_frames: int = 5
    early_check: bool = True

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["allowed_kinds"] = None if self.allowed_kinds is None else list(self.allowed_kinds)
        return d

    @classmethod
    def from_dict(cls, d: dict | None) -> "FetchOptions":
        d = dict(d or {})
        if d.get("allowed_kinds") is not None:
            d["allowed_kinds"] = tuple(d["allowed_kinds"])
        return cls(**d)


@dataclass
class FetchedSource:
    """A local, verified copy of a source.

    Attributes:
        source_id: the release's source id.
        path: the 2:1 equirectangular video to render from.
        provider: ``synthetic``, ``local``, ``source-dir``, ``http``, ``yt-dlp`` or ``hub``.
        check: what :func:`~orbit_builder.sources.check.check_source` found (None: not verified).
        files: cache files that belong to this source (the download, a converted copy);
            :func:`discard_source` deletes them.
    """

    source_id: str
    path: Path
    provider: str
    check: object | None = None
    files: list[Path] = field(default_factory=list)
    _lease: object | None = field(default=None, repr=False, compare=False)

    def release(self) -> None:
        """Give up the lease of ``acquire_source(hold=True)`` (no-op otherwise)."""
        if self._lease is not None:
            self._lease.release()
            self._lease = None

    def __enter__(self) -> "FetchedSource":
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    @property
    def time_offset_s(self) -> float:
        """Download time minus release time (add it to the clips' source times)."""
        return float(self.check.time_offset_s) if self.check is not None else 0.0

    @property
    def downloaded(self) -> bool:
        return self.provider in DOWNLOADING

    def record(self) -> dict:
        """The availability-manifest fields of a fetched source (status "ok")."""
        rec = {"status": "ok", "error": None, "provider": self.provider, "file": str(self.path)}
        if self.check is not None:
            c = self.check
            rec.update({"projection": c.projection, "width": int(c.width), "height": int(c.height),
                        "fps": float(c.fps), "duration_s": float(c.duration_s),
                        "time_offset_s": float(c.time_offset_s), "max_distance": int(c.max_distance),
                        "warnings": list(c.warnings)})
        return rec


def _scheme(url: str) -> str:
    return url.split("://", 1)[0].lower() if "://" in url else ""


def local_path(url: str, base_dir: Path | None = None) -> Path:
    """The path of a ``file://`` URL or plain path (``~`` expanded; relative paths are taken
    relative to ``base_dir``, the release folder, when given)."""
    if _scheme(url) == "file":
        parts = urlsplit(url)
        path = Path(unquote((parts.netloc or "") + parts.path)).expanduser()
    else:
        path = Path(url).expanduser()
    return path if path.is_absolute() or base_dir is None else Path(base_dir) / path


def url_kind_of(source) -> str:
    """The URL kind of a source (plain paths count as ``file``).

    Raises:
        UnsupportedSourceError: the URL is of no kind this package fetches.
    """
    if "://" not in source.url:
        return "file"

    try:
        return url_kind(source.url)
    except ValueError as exc:
        raise UnsupportedSourceError(f"source {source.id!r}: URL {source.url!r} {exc}", source_id=source.id) from None


def provider_for(source) -> str:
    """Which provider fetches ``source`` (see the module docstring)."""
    kind = url_kind_of(source)
    if kind == "https":
        suffix = Path(unquote(urlsplit(source.url).path)).suffix.lower()
        return "http" if suffix in VIDEO_SUFFIXES else "yt-dlp"
    return {"youtube": "yt-dlp", "hf": "hub", "file": "local", "synthetic": "synthetic"}[kind]


def _youtube_id(url: str) -> str | None:
    try:
        if url_kind(url) != "youtube":
            return None
    except ValueError:
        return None
    parts = urlsplit(url)
    if parts.scheme == "youtube":
        return url.split("://", 1)[1]
    if parts.hostname == "youtu.be":
        return parts.path.lstrip("/")

    return parse_qs(parts.query)["v"][0]


def source_dir_candidates(source) -> list[str]:
    """File names :func:`find_in_source_dir` accepts for ``source``, most specific first:
    ``<source id><suffix>``, then the URL's own file name (``https``, ``hf``, ``file``)."""
    names = [f"{source.id}{s}" for s in VIDEO_SUFFIXES]
    if "://" in source.url and _scheme(source.url) not in ("synthetic", "youtube"):
        base = Path(unquote(urlsplit(source.url).path)).name
        if base and not base.startswith(".") and Path(base).suffix.lower() in VIDEO_SUFFIXES:
            names.append(base)
    return names


def find_in_source_dir(source, local_dir) -> Path | None:
    """A file in ``local_dir`` that stands for ``source``: first the file with the source's recorded
    SHA-256 (and size), whatever its name (:func:`~orbit_builder.sources.content.find_by_content`);
    else one of :func:`source_dir_candidates`, or for a YouTube source a file named like yt-dlp's
    default ``<title> [<video id>].<ext>`` (or ``<video id>.<ext>``). Only files directly inside
    ``local_dir`` are considered."""
    if local_dir is None:
        return None
    folder = Path(local_dir)
    if not folder.is_dir():
        raise OrbitFileNotFoundError(f"--source-dir {str(folder)!r} is not a folder")
    by_content = find_by_content(folder, getattr(source, "sha256", None), getattr(source, "size_bytes", None),
                                 VIDEO_SUFFIXES)
    if by_content is not None:
        return by_content
    for name in source_dir_candidates(source):
        if (folder / name).is_file():
            return folder / name
    vid = _youtube_id(source.url)
    if vid:
        for p in sorted(folder.iterdir()):
            if p.suffix.lower() in VIDEO_SUFFIXES and p.is_file() and (p.stem == vid or p.stem.endswith(f"[{vid}]")):
                return p
    return None


def check_allowed(source, options: FetchOptions) -> str:
    """The source's URL kind, after checking it against ``options.allowed_kinds``.

    Raises:
        SchemeNotAllowedError: the kind is not allowed in this build.
    """
    kind = url_kind_of(source)
    allowed = options.allowed_kinds
    if allowed is not None and kind not in allowed:
        if kind == "file" and tuple(allowed) == REMOTE_RELEASE_KINDS:
            why = ("a release fetched from the Hub may not read files of this machine; if you trust it, pass "
                   f"--allow {','.join(ALL_KINDS)}, or put the video in a folder as {source.id}.mp4 and pass "
                   "--source-dir")
        elif kind == "synthetic":
            why = "add synthetic to --allow (it is rendered locally, nothing is fetched)"
        else:
            why = (f"add {kind} to --allow, or put the video in a folder as {source.id}.mp4 and pass "
                   "--source-dir")
        raise SchemeNotAllowedError(
            f"source {source.id!r}: URL {source.url!r} is of kind {kind!r}, which this build does not allow "
            f"(allowed: {', '.join(allowed)}); {why}", source_id=source.id)
    return kind


def _download(source, provider: str, dest: Path, options: FetchOptions, progress, notify=None) -> None:
    if provider == "http":
        on_retry = None if notify is None else (lambda why, s: notify(f"{why}; waiting {s:.0f} s"))
        early = EarlyCheck(source, max_offset_frames=options.max_offset_frames) if options.early_check else None
        download_http(source.url, dest, sha256=source.sha256, options=HttpOptions(**options.http),
                      progress=progress, source_id=source.id, on_retry=on_retry,
                      expected_size=getattr(source, "size_bytes", None), early_check=early)
    elif provider == "yt-dlp":
        yopts = dict(options.ytdlp)
        if options.cookies:
            yopts["cookies"] = options.cookies
        download_ytdlp(source.url, dest, width=int(source.width), height=int(source.height), fps=float(source.fps),
                       options=YtdlpOptions(**yopts), progress=progress, source_id=source.id)
    elif provider == "hub":
        download_hub_file(source.url, dest, endpoint=options.hub_endpoint, progress=progress, source_id=source.id,
                          sha256=source.sha256)
    else:  # pragma: no cover - provider_for returns one of the above
        raise UnsupportedSourceError(f"source {source.id!r}: no provider {provider!r}", source_id=source.id)


def acquire_source(source, cache_dir, *, local_dir=None, verify: bool = True, options: FetchOptions | None = None,
                   needed_until_s: float | None = None, release_dir=None,
                   progress: Callable[[int, int | None], None] | None = None, hold: bool = False,
                   needed_from_s: float | None = None, notify: Callable[[str], None] | None = None,
                   render_progress: Callable[[int, int], None] | None = None) -> FetchedSource:
    """Return a local, verified copy of ``source`` (a release ``Source``), fetching it if needed.

    Args:
        source: the release's source entry.
        cache_dir: folder for rendered, downloaded and converted sources (created when missing).
        local_dir: ``--source-dir``: a folder of files the user already has, tried first
            (:func:`find_in_source_dir`).
        verify: check the file against the release (:func:`~orbit_builder.sources.check.check_source`).
        options: :class:`FetchOptions` (allowed URL kinds, downloader settings).
        needed_until_s, needed_from_s: the last and first source times a clip needs (checked
            to be in the file, after the time offset).
        release_dir: folder of the release, for ``file://`` paths relative to it.
        progress: ``(bytes done, total or None)`` while downloading.
        render_progress: ``(frames done, frames in all)`` while a ``synthetic://`` source renders.
        notify: called with a line of text for things worth telling a user while it works
            (a download retried after an error, and how long it waits).
        hold: return with a shared lease on a downloaded source held (use the result as a
            context manager, or call ``release()``), so that no other build deletes it
            before you are done rendering from it.

    Raises:
        SchemeNotAllowedError / UnsupportedSourceError: a URL this build will not or cannot fetch.
        OrbitFileNotFoundError: a local path that does not exist.
        SourceError subclasses: the download failed (removed, private, rate-limited, ...) or the
            file is not the video the release describes (each with its ``status``).
    """
    options = options or FetchOptions()
    cache_dir = Path(cache_dir)
    path = find_in_source_dir(source, local_dir)
    if path is not None:
        provider = "source-dir"
    else:
        check_allowed(source, options)
        provider = provider_for(source)
    files: list[Path] = []
    if provider == "synthetic":
        path = synthetic_cache_path(source, cache_dir)
        with file_lock(path.with_name(path.name + ".lock")):
            if not path.is_file():
                # VideoWriter writes a temporary name, then renames
                render_video(source.url, path, progress=render_progress)
    elif provider == "local":
        path = local_path(source.url, release_dir)
        if not path.is_file():
            raise OrbitFileNotFoundError(
                f"source {source.id!r}: local file {str(path)!r} (from {source.url!r}) does not exist; "
                f"put the video there or pass a folder holding {source.id}.mp4 as local_dir (`orbit build "
                "--source-dir`)")
    elif provider in DOWNLOADING:
        path = download_path(source, cache_dir)
        files.append(path)
        if provider == "yt-dlp":
            files.append(path.with_suffix(".info.json"))  # yt-dlp's record of the chosen format
    fetched = FetchedSource(source.id, path, provider, files=files)
    if provider in DOWNLOADING:
        fetched._lease = Lease(lock_path(path))
        try:
            fetched._lease.hold_while_present(
                path, lambda: _guard_disk(lambda: _download(source, provider, path, options, progress, notify), source,
                                          path))
        except BaseException:
            fetched.release()
            raise
    try:
        if verify:
            try:
                if provider in SIZED:
                    check_size(source, path)
                fetched.check = _checked(source, path, cache_dir, (needed_from_s, needed_until_s), options)
            except SourceError as exc:
                gone = False
                if provider in DOWNLOADING:  # a rerun downloads it again instead of failing on the same bytes
                    fetched.release()
                    gone = discard_source(fetched)
                raise type(exc)(_what_to_do(str(exc), path, provider, gone, exc.status), source_id=source.id) from exc
            converted = Path(fetched.check.path)
            if converted != path:
                fetched.path = converted
                fetched.files.append(converted)
    except BaseException:
        fetched.release()
        raise
    if not hold:
        fetched.release()
    return fetched


def _what_to_do(message: str, path: Path, provider: str, deleted: bool, status: str) -> str:
    """A check's message with its generic "delete the file" advice replaced by what applies to
    where the file came from (a download we deleted, the user's --source-dir file, ...)."""

    if provider in DOWNLOADING:
        advice = ("the download was deleted; a rerun fetches it again" if deleted else
                  "the download is kept: another build is using it")
        if status in ("mismatch", "checksum-mismatch", "wrong-projection", "format-unavailable"):
            advice += ("; if the host serves this same file again, get the release's video another way and "
                       "pass it with --source-dir")
    elif provider == "source-dir":
        advice = (f"{path} in --source-dir is not usable as the release's video: replace it with the right "
                  "file, or remove it to fetch the source from its URL")
    elif provider == "local":
        advice = f"replace {path} with the release's video"
    else:
        return message
    hint = refetch_hint(path)
    message = message.replace(hint, advice) if hint in message else f"{message} ({advice})"
    if provider in DOWNLOADING and deleted:
        message = message.replace(str(path), "the downloaded file")  # the path no longer exists
    return message


def fetch_source(source, cache_dir, *, local_dir=None, verify: bool = True, options: FetchOptions | None = None,
                 release_dir=None) -> Path:
    """:func:`acquire_source`, returning only the path to render from."""
    return acquire_source(source, cache_dir, local_dir=local_dir, verify=verify, options=options,
                          release_dir=release_dir).path


def _guard_disk(fn, source, path: Path) -> None:
    """Run a download; turn a full disk into :class:`DiskFullError` naming the folder."""

    try:
        fn()
    except OSError as exc:
        full = getattr(exc, "errno", None) in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
        if full and not isinstance(exc, DiskFullError):
            raise DiskFullError(f"source {source.id!r}: the disk holding {path.parent} is full ({exc}); free space "
                                "or put the cache on another disk (--cache-dir)", source_id=source.id) from exc
        raise


# --------------------------------------------------------------------------- verification, cached


def _marker(path: Path, cache_dir: Path) -> Path:
    key = hashlib.sha256(str(Path(path).resolve()).encode()).hexdigest()[:24]
    return Path(cache_dir) / "verified" / f"{key}.json"


def _expectations(source, path: Path, needed_until_s, options: FetchOptions) -> dict:
    st = path.stat()
    return {"url": source.url, "sha256": source.sha256, "times": list(source.fingerprint_times),
            "fingerprints": list(source.fingerprints), "width": source.width, "height": source.height,
            "fps": source.fps, "duration_s": source.duration_s, "needed_until_s": needed_until_s,
            "max_offset_frames": options.max_offset_frames, "size": st.st_size, "mtime_ns": st.st_mtime_ns}


def _checked(source, path: Path, cache_dir: Path, needed, options: FetchOptions):
    path = Path(path)
    needed_from_s, needed_until_s = needed
    expected = _expectations(source, path, list(needed), options)
    marker = _marker(path, cache_dir)
    try:
        saved = json.loads(marker.read_text())
        if saved["expected"] == expected:
            check = SourceCheck.from_dict(saved["check"])
            if Path(check.path).is_file():
                return check
    except (OSError, ValueError, KeyError, TypeError):
        pass
    work = Path(cache_dir) / "converted"
    check = check_source(source, path, work_dir=work, needed_until_s=needed_until_s, needed_from_s=needed_from_s,
                         max_offset_frames=options.max_offset_frames)

    atomic_write_text(marker, json.dumps({"expected": expected, "check": check.to_dict()}))
    return check


def discard_unneeded_download(source, cache_dir) -> bool:
    """Delete a download of ``source`` left in the cache (kept by an earlier ``--keep-sources``
    build, or by a build whose clips were built since), with its yt-dlp record and its EAC
    conversion; nothing if another build holds it. Returns whether something was deleted."""
    path = download_path(source, cache_dir)
    if not path.is_file():
        return False
    files = [path, path.with_suffix(".info.json")]
    try:
        saved = json.loads(_marker(path, cache_dir).read_text())
        converted = Path(saved["check"]["path"])
        if converted != path and converted.parent == Path(cache_dir) / "converted":
            files.append(converted)
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return discard_source(FetchedSource(source.id, path, "http", files=files))
