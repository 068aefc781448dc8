"""Download a source video over HTTP(S): streaming, resumable, retried, checked, atomic.

:func:`download_http` fetches one URL to ``dest`` and is the provider behind ``https://``
(and loopback ``http://``) sources. Design:

* **Nothing half-written at the final name.** Bytes stream into ``dest.part``; a sidecar
  ``dest.part.json`` (written atomically before the first body byte) records the URL, the
  server's validator (ETag, else Last-Modified) and the total size. Only a complete part,
  whose size matches the server's total (and ``expected_size``) and whose SHA-256 matches
  ``sha256`` when given, is renamed to ``dest`` with ``os.replace``.
* **Resume.** When a part exists (an earlier attempt, a killed build, a connection dropped in
  this call) the request carries ``Range: bytes=N-`` and ``If-Range`` with the recorded
  validator. ``206`` whose ``Content-Range`` starts at N with the recorded total: append.
  ``200`` (range ignored, or the file changed): truncate and take the whole body. ``416``:
  the part is already complete when the server's total equals its size (finalised as is),
  otherwise it is stale and the download restarts from 0 at once (a 206 with another start
  or total likewise; at most twice per call). A part without a sidecar, or with one for
  another URL, is discarded. Without a ``Content-Length`` a body cut short cannot be told
  from a whole one; the SHA-256 (when given) and the caller's verification catch it.
* **Retries.** 5xx, 429, connection errors/resets, truncated bodies and read stalls are
  retried ``options.retries`` times with exponential backoff (``backoff * 2**k``, capped at
  ``max_backoff``); a ``Retry-After`` header (seconds or an HTTP date) replaces the computed
  delay, capped the same way. *Progress rule:* an attempt that failed after taking the part
  at least ``options.progress_bytes`` beyond the furthest it had ever reached (its high-water
  mark) resets the failure count, so a long download over a flaky link keeps going as long
  as it advances; attempts that make no new progress (a server that drops early, or ignores
  Range and drops at the same place each time) use up the budget. 404/410, 401/403 and 451
  are final at once.
* **Status mapping** (after retries): 404/410 -> :class:`SourceRemovedError`, 401/403 ->
  :class:`SourcePrivateError`, 451 -> :class:`GeoBlockedError`, 429 -> :class:`RateLimitedError`,
  5xx / connect errors / resets -> :class:`NetworkError`, stalls -> :class:`DownloadTimeoutError`,
  a TLS certificate that does not verify -> :class:`NetworkError` at once (retrying cannot help).
  Every message names the URL, the last status or exception text, and what to do.
* **Safety.** Only ``http``/``https``; plain ``http`` only to ``options.plain_http_hosts``;
  redirects are followed by hand (at most ``max_redirects``), each hop re-checked, never to
  another scheme and never from https to http. A URL that starts with ``-`` or holds
  whitespace or control characters is refused (:class:`InvalidInputError`) before any I/O.
* **Disk.** With a known size, free space (``shutil.disk_usage``) below what is still needed
  plus ``disk_margin`` raises :class:`DiskFullError` before the part is touched; ENOSPC,
  EDQUOT or EFBIG while writing raises :class:`DiskFullError` and keeps the part (it holds
  exactly the bytes written, an unbuffered file) for a later resume.

* **Early refusal.** ``early_check(part, bytes_done, total)`` (an
  :class:`orbit_builder.sources.early.EarlyCheck`) is called after each chunk; a
  :class:`SourceMismatchError` it raises stops the transfer at once and deletes the part.

Library code: no prints; progress goes to ``progress(bytes_done, total_or_None)``, at most
every ``progress_every`` bytes or 0.2 s, plus once at the end. ``sleep`` is injectable so
tests record backoff instead of waiting. Two processes must not download the same ``dest``
at once: the caller (:func:`orbit_builder.sources.fetch_source`) serialises them with its
per-entry lock.
"""

from __future__ import annotations

import datetime
import email.utils
import errno
import json
import os
import re
import shutil
import ssl
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable
from urllib.parse import urljoin, urlsplit

import httpx

from orbit_dataset import __version__
from orbit_dataset.canonical import sha256_file
from orbit_dataset.errors import (
    ChecksumMismatchError,
    DiskFullError,
    DownloadTimeoutError,
    GeoBlockedError,
    InvalidInputError,
    NetworkError,
    RateLimitedError,
    SchemeNotAllowedError,
    SourceMismatchError,
    SourcePrivateError,
    SourceRemovedError,
    SourceUnavailableError,
)
from orbit_dataset.files import atomic_write_text

__all__ = ["HttpOptions", "download_http", "check_url"]

_DISK_ERRNOS = {errno.ENOSPC, errno.EFBIG, getattr(errno, "EDQUOT", errno.ENOSPC)}
_REDIRECTS = (301, 302, 303, 307, 308)
_CONTENT_RANGE = re.compile(r"^\s*bytes\s+(\d+)-(\d+)/(\d+|\*)\s*$", re.IGNORECASE)


@dataclass(frozen=True)
class HttpOptions:
    """Knobs of :func:`download_http` (all times in seconds).

    Attributes:
        connect_timeout: time to open a connection (TCP + TLS).
        read_timeout: longest wait for the next byte; a longer silence is a stall.
        retries: attempts after the first for 5xx / 429 / resets / stalls (see the progress rule).
        backoff: base delay; attempt k waits ``backoff * 2**(k-1)``, at most ``max_backoff``.
        max_backoff: cap of every delay, ``Retry-After`` included.
        user_agent: the ``User-Agent`` header.
        ca_bundle: a PEM file of extra certificate authorities (added to certifi's).
        plain_http_hosts: the only hosts plain ``http://`` may reach (local mirrors, tests).
        max_redirects: redirects followed per request.
        progress_bytes: new bytes an attempt must write before failing for the failure count to reset.
        disk_margin: bytes of free space kept on top of what the download still needs.
        progress_every: bytes between two ``progress`` calls (also at most every 0.2 s).
    """

    connect_timeout: float = 15.0
    read_timeout: float = 30.0
    retries: int = 5
    backoff: float = 1.0
    max_backoff: float = 60.0
    user_agent: str = f"orbit-dataset/{__version__}"
    ca_bundle: str | None = None
    plain_http_hosts: tuple = ("127.0.0.1", "localhost", "::1")
    max_redirects: int = 5
    progress_bytes: int = 1 << 16
    disk_margin: int = 16 << 20
    progress_every: int = 1 << 20

    def __post_init__(self):
        for name in ("connect_timeout", "read_timeout"):
            if not getattr(self, name) > 0:
                raise InvalidInputError(f"HttpOptions.{name} = {getattr(self, name)!r} must be > 0 seconds")
        for name in ("retries", "max_redirects", "backoff", "max_backoff", "disk_margin"):
            if not getattr(self, name) >= 0:
                raise InvalidInputError(f"HttpOptions.{name} = {getattr(self, name)!r} must be >= 0")


def check_url(url: str, options: HttpOptions = HttpOptions(), *, source_id: str | None = None) -> str:
    """Refuse a URL :func:`download_http` must not fetch; return it unchanged when allowed.

    Raises:
        InvalidInputError: not a string, empty, starts with ``-``, or holds whitespace/control characters.
        SchemeNotAllowedError: not http/https, no host, or plain http to a host outside
            ``options.plain_http_hosts``.
    """
    if not isinstance(url, str) or not url:
        raise InvalidInputError(f"source URL {url!r} is not a non-empty string")
    if url.startswith("-"):
        raise InvalidInputError(f"source URL {url!r} starts with '-' (it could be read as an option); "
                                "fix the release's url")
    bad = [c for c in url if c.isspace() or ord(c) < 0x20 or 0x7F <= ord(c) < 0xA0]
    if bad:
        raise InvalidInputError(f"source URL {url!r} holds whitespace or control character {bad[0]!r}; "
                                "percent-encode it (%20) in the release")
    parts = urlsplit(url)
    scheme = parts.scheme.lower()
    if scheme not in ("http", "https"):
        raise SchemeNotAllowedError(f"URL {url!r}: scheme {scheme or '(none)'!r} is not fetched over HTTP "
                                    "(only http:// and https://)", source_id=source_id)
    try:
        host = (parts.hostname or "").lower()
        parts.port  # noqa: B018 - raises ValueError on a bad port
    except ValueError as exc:
        raise InvalidInputError(f"source URL {url!r} is malformed: {exc}") from None
    if not host:
        raise SchemeNotAllowedError(f"URL {url!r} names no host", source_id=source_id)
    if scheme == "http" and host not in {h.lower() for h in options.plain_http_hosts}:
        raise SchemeNotAllowedError(
            f"URL {url!r}: plain http:// is only allowed to {', '.join(options.plain_http_hosts)}; "
            "use https:// (or add the host to plain_http_hosts for a trusted local mirror)", source_id=source_id)
    return url


def _ssl_context(options: HttpOptions) -> ssl.SSLContext:
    import certifi  # lazy: heavy optional dependency

    ctx = ssl.create_default_context(cafile=certifi.where())
    if options.ca_bundle:
        try:
            ctx.load_verify_locations(cafile=str(options.ca_bundle))
        except (OSError, ssl.SSLError) as exc:
            raise InvalidInputError(f"ca_bundle {str(options.ca_bundle)!r} is not a readable PEM file of "
                                    f"certificates: {exc}") from None
    return ctx


def _retry_after(value: str | None) -> float | None:
    """Seconds from a ``Retry-After`` header (delta-seconds or an HTTP date), or None."""
    if not value:
        return None
    value = value.strip()
    if value.isdigit():
        return float(value)
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    if when is None:
        return None
    if when.tzinfo is None:
        when = when.replace(tzinfo=datetime.timezone.utc)
    return max(0.0, when.timestamp() - time.time())


class _Retry(Exception):
    """One failed attempt that may be retried: ``kind`` picks the final error class."""

    def __init__(self, kind: str, detail: str, retry_after: float | None = None):
        super().__init__(detail)
        self.kind, self.detail, self.retry_after = kind, detail, retry_after


def _read_sidecar(meta: Path, url: str) -> dict | None:
    try:
        data = json.loads(meta.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("url") == url else None


def _write_sidecar(meta: Path, data: dict, url: str, source_id) -> None:
    try:
        atomic_write_text(meta, json.dumps(data))
    except OSError as exc:
        if exc.errno in _DISK_ERRNOS:
            raise DiskFullError(f"no space left writing {meta} for {url}: {exc}; free space or pass "
                                "--cache-dir on another disk", source_id=source_id) from None
        raise


def _discard(part: Path, meta: Path) -> None:
    part.unlink(missing_ok=True)
    meta.unlink(missing_ok=True)


def _open_part(path: Path, mode: str):
    """The part file, unbuffered (so after a failed write it holds exactly the bytes written)."""
    return open(path, mode, buffering=0)


def _write_all(fh, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = fh.write(view)
        view = view[n:]


def _open(client: httpx.Client, url: str, headers: dict, options: HttpOptions, source_id) -> httpx.Response:
    """GET ``url`` (streamed), following redirects by hand with every hop re-checked."""
    current = url
    for _ in range(options.max_redirects + 1):
        resp = client.send(client.build_request("GET", current, headers=headers), stream=True)
        if resp.status_code not in _REDIRECTS or "location" not in resp.headers:
            return resp
        location = urljoin(current, resp.headers["location"])
        resp.close()
        old, new = urlsplit(current).scheme.lower(), urlsplit(location).scheme.lower()
        if new != old:
            raise SchemeNotAllowedError(f"{url}: redirect from {current!r} to {location!r} changes the scheme "
                                        f"({old} -> {new}); refused (fetch the final URL directly if you trust it)",
                                        source_id=source_id)
        try:
            check_url(location, options, source_id=source_id)
        except SchemeNotAllowedError:
            raise
        except InvalidInputError as exc:
            raise SourceUnavailableError(f"{url}: redirected to a malformed URL ({exc}); fetch it by hand and "
                                         "pass --source-dir", source_id=source_id) from None
        current = location
    raise SourceUnavailableError(f"{url}: more than {options.max_redirects} redirects (last to {current!r}); "
                                 "the host is misconfigured, or use the final URL", source_id=source_id)


def _final_error(err: _Retry, url: str, attempts: int, source_id):
    tail = f"{url}: {err.detail} (after {attempts} attempt{'s' * (attempts != 1)})"
    if err.kind == "rate":
        return RateLimitedError(f"{tail}; the host is rate-limiting: retry later, with fewer --workers",
                                source_id=source_id)
    if err.kind == "timeout":
        return DownloadTimeoutError(f"{tail}; the host stopped sending: retry later, or raise the read timeout",
                                    source_id=source_id)
    return NetworkError(f"{tail}; check the network or retry later (the part on disk is resumed)",
                        source_id=source_id)


def _status_error(code: int, url: str, text: str, source_id):
    said = f"HTTP {code}" + (f" ({text.strip()[:200]})" if text.strip() else "")
    if code in (404, 410):
        return SourceRemovedError(f"{url}: {said}; the source was removed: provide the file with "
                                  "--source-dir if you have it", source_id=source_id)
    if code in (401, 403):
        return SourcePrivateError(f"{url}: {said}; the source needs an account or is private: download it "
                                  "yourself and pass --source-dir", source_id=source_id)
    if code == 451:
        return GeoBlockedError(f"{url}: {said}; not available from this country: fetch it elsewhere and "
                               "pass --source-dir", source_id=source_id)
    return SourceUnavailableError(f"{url}: unexpected {said}; provide the file with --source-dir",
                                  source_id=source_id)


def _body_text(resp: httpx.Response, limit: int = 500) -> str:
    """The start of an error response's body (the server's own words), read at most ``limit`` bytes."""
    got = b""
    try:
        for chunk in resp.iter_raw():
            got += chunk
            if len(got) >= limit:
                break
    except httpx.HTTPError:
        pass
    return got[:limit].decode("utf-8", "replace")


def _check_space(dest_dir: Path, need: int, reclaim: int, url: str, options: HttpOptions, source_id) -> None:
    free = shutil.disk_usage(dest_dir).free + reclaim
    if free < need + options.disk_margin:
        raise DiskFullError(
            f"{url}: {need} bytes still to download (plus a {options.disk_margin}-byte margin) but only {free} "
            f"bytes free in {dest_dir}; free space or pass --cache-dir on another disk", source_id=source_id)


def download_http(url: str, dest: Path, *, sha256: str | None = None, expected_size: int | None = None,
                  options: HttpOptions = HttpOptions(), progress: Callable[[int, int | None], None] | None = None,
                  source_id: str | None = None, sleep: Callable[[float], None] = time.sleep,
                  on_retry: Callable[[str, float], None] | None = None,
                  early_check: Callable[[Path, int, int | None], None] | None = None) -> Path:
    """Download ``url`` to ``dest`` (see the module docstring for resume, retries and safety).

    Args:
        url: an ``https://`` URL (``http://`` only to ``options.plain_http_hosts``).
        dest: the final file; its folder is created. If it exists it is returned as is
            (the caller verifies it).
        sha256: hex SHA-256 the file must have (case-insensitive), or None.
        expected_size: size in bytes the file must have (the release's), or None.
        options: timeouts, retries, backoff, TLS and safety settings.
        progress: called as ``progress(bytes_done, total_or_None)`` while downloading.
        source_id: the release's source id, carried by every error raised.
        sleep: the function used to wait between attempts (tests pass a recording fake).
        on_retry: called as ``on_retry(why, seconds)`` before each wait (progress displays).
        early_check: called as ``early_check(part, bytes_done, total_or_None)`` while the body
            arrives; may raise :class:`SourceMismatchError` to stop the transfer (the part is deleted).

    Returns:
        ``dest``.

    Raises:
        InvalidInputError: a URL starting with '-' or holding whitespace/control characters, a bad ca_bundle.
        SchemeNotAllowedError: not http(s), plain http to a non-allowed host, a redirect that changes scheme.
        SourceRemovedError / SourcePrivateError / GeoBlockedError: HTTP 404/410, 401/403, 451.
        RateLimitedError: HTTP 429 after every retry.
        NetworkError: 5xx, connection errors or resets after every retry; a TLS certificate that fails.
        DownloadTimeoutError: read stalls longer than ``read_timeout`` after every retry.
        ChecksumMismatchError: the SHA-256 differs (the part is deleted).
        SourceMismatchError: the size differs from ``expected_size`` (the ``Content-Length`` is checked
            before the body), or ``early_check`` refused the first seconds.
        DiskFullError: too little free space (checked first), or ENOSPC/EDQUOT/EFBIG while writing.
    """
    check_url(url, options, source_id=source_id)
    dest = Path(dest)
    if dest.exists():
        return dest
    dest.parent.mkdir(parents=True, exist_ok=True)
    part = dest.with_name(dest.name + ".part")
    meta = dest.with_name(dest.name + ".part.json")
    timeout = httpx.Timeout(connect=options.connect_timeout, read=options.read_timeout,
                            write=options.read_timeout, pool=options.connect_timeout)
    verify = _ssl_context(options) if urlsplit(url).scheme.lower() == "https" else True
    headers = {"User-Agent": options.user_agent, "Accept-Encoding": "identity"}
    state = {"failures": 0, "attempts": 0, "restarts": 0, "high": part.stat().st_size if part.exists() else 0,
             "early": early_check}
    with httpx.Client(timeout=timeout, verify=verify, follow_redirects=False, headers=headers) as client:
        while True:
            state["attempts"] += 1
            try:
                total = _attempt(client, url, part, meta, expected_size, options, progress, source_id, state)
                break
            except SourceMismatchError:
                _discard(part, meta)  # the wrong file: nothing of it is kept
                raise
            except _Retry as err:
                if err.kind == "restart":
                    continue  # a stale part was dropped: refetch from 0 at once (bounded in _restart)
                size = part.stat().st_size if part.exists() else 0
                if size - state["high"] >= options.progress_bytes:
                    state["failures"] = 0  # the progress rule
                state["high"] = max(state["high"], size)
                state["failures"] += 1
                if state["failures"] > options.retries:
                    raise _final_error(err, url, state["attempts"], source_id) from None
                delay = options.backoff * 2 ** (state["failures"] - 1)
                if err.retry_after is not None:
                    delay = err.retry_after
                delay = max(0.0, min(delay, options.max_backoff))
                if on_retry is not None:
                    on_retry(f"{err.detail}; retry {state['failures']} of {options.retries}", delay)
                sleep(delay)
    return _finalize(url, dest, part, meta, total, sha256, expected_size, source_id)


def _attempt(client, url, part: Path, meta: Path, expected_size, options, progress, source_id, state) -> int | None:
    """One GET; returns the total size (None when unknown) once the part is complete."""
    side = _read_sidecar(meta, url)
    if part.exists() and side is None:
        _discard(part, meta)  # not ours, or for another URL: start over
    offset = part.stat().st_size if part.exists() else 0
    headers = {}
    if offset:
        headers["Range"] = f"bytes={offset}-"
        validator = side.get("etag") if side.get("etag") and not side["etag"].startswith("W/") else None
        validator = validator or side.get("last_modified")
        if validator:
            headers["If-Range"] = validator
    try:
        resp = _open(client, url, headers, options, source_id)
    except httpx.TimeoutException as exc:
        kind = "network" if isinstance(exc, (httpx.ConnectTimeout, httpx.PoolTimeout)) else "timeout"
        raise _Retry(kind, f"{type(exc).__name__}: {exc or 'timed out'}") from None
    except httpx.TransportError as exc:
        cause = exc.__cause__ or exc.__context__
        if "CERTIFICATE_VERIFY_FAILED" in str(exc) or isinstance(cause, ssl.SSLCertVerificationError):
            raise NetworkError(f"{url}: TLS certificate not trusted ({exc}); if this host uses a private CA, "
                               "pass its PEM file as ca_bundle", source_id=source_id) from None
        raise _Retry("network", f"{type(exc).__name__}: {exc}") from None
    try:
        code = resp.status_code
        if code == 429:
            raise _Retry("rate", f"HTTP 429 ({_body_text(resp).strip()[:200]})",
                         _retry_after(resp.headers.get("retry-after")))
        if code >= 500:
            raise _Retry("network", f"HTTP {code} ({_body_text(resp).strip()[:200]})",
                         _retry_after(resp.headers.get("retry-after")))
        if code == 416 and offset:
            m = re.match(r"^\s*bytes\s+\*/(\d+)\s*$", resp.headers.get("content-range", ""), re.IGNORECASE)
            if m and int(m.group(1)) == offset and side.get("total") in (None, offset):
                return offset  # the part was already complete (killed before the rename)
            return _restart(part, meta, url, f"HTTP 416 for bytes={offset}-", state, source_id)
        if code not in (200, 206):
            raise _status_error(code, url, _body_text(resp), source_id)
        append = False
        length = resp.headers.get("content-length")
        length = int(length) if length and length.isdigit() else None
        total = length
        if code == 206:
            m = _CONTENT_RANGE.match(resp.headers.get("content-range", ""))
            start = int(m.group(1)) if m else -1
            total = int(m.group(3)) if m and m.group(3) != "*" else None
            if not offset or start != offset or (side.get("total") not in (None, total)):
                return _restart(part, meta, url, f"206 with Content-Range {resp.headers.get('content-range')!r} "
                                f"for a part of {offset} bytes", state, source_id)
            append = True
        if expected_size is not None and total is not None and total != expected_size:
            _discard(part, meta)
            raise SourceMismatchError(f"{url}: the server's file has {total} bytes, the release expects "
                                      f"{expected_size}; it is another file or version", source_id=source_id)
        known = total if total is not None else expected_size
        if known is not None:
            _check_space(part.parent, known - (offset if append else 0), 0 if append else offset, url, options,
                         source_id)
        if not append:
            etag, modified = resp.headers.get("etag"), resp.headers.get("last-modified")
            _write_sidecar(meta, {"url": url, "etag": etag, "last_modified": modified, "total": total},
                           url, source_id)
        _stream(resp, part, append, offset if append else 0, total, url, progress, options, source_id,
                state.get("early"))
        return total
    finally:
        resp.close()

def _restart(part: Path, meta: Path, url: str, why: str, state: dict, source_id) -> int | None:
    """Drop a stale part and retry from byte 0 at once (at most twice per download)."""
    _discard(part, meta)
    state["restarts"] += 1
    state["high"] = 0
    if state["restarts"] > 2:
        raise NetworkError(f"{url}: the server keeps refusing to resume ({why}); retry later", source_id=source_id)
    raise _Retry("restart", f"stale partial download ({why}); restarted from byte 0")


def _stream(resp, part: Path, append: bool, done: int, total, url, progress, options, source_id,
            early_check=None) -> None:
    """Write the body to the part (appending, or from byte 0), calling ``progress`` as it goes."""
    last_bytes, last_time = done, time.monotonic()
    try:
        with _open_part(part, "ab" if append else "wb") as fh:
            try:
                for chunk in resp.iter_raw():  # as received: a re-chunker would lose its buffer on a drop
                    _write_all(fh, chunk)
                    done += len(chunk)
                    if early_check is not None:
                        early_check(part, done, total)
                    now = time.monotonic()
                    if progress and (done - last_bytes >= options.progress_every or now - last_time >= 0.2):
                        progress(done, total)
                        last_bytes, last_time = done, now
            except httpx.ReadTimeout as exc:
                raise _Retry("timeout", f"no data for {options.read_timeout:g} s after {done} bytes "
                             f"(ReadTimeout: {exc or 'timed out'})") from None
            except httpx.TransportError as exc:
                raise _Retry("network", f"connection lost after {done} bytes ({type(exc).__name__}: {exc})") \
                    from None
            os.fsync(fh.fileno())
    except OSError as exc:
        if exc.errno in _DISK_ERRNOS:
            raise DiskFullError(f"{url}: disk full after {done} bytes in {part} ({exc}); free space or pass "
                                "--cache-dir on another disk; the partial download is kept and resumed next time",
                                source_id=source_id) from None
        raise
    if total is not None and done < total:
        raise _Retry("network", f"connection closed after {done} of {total} bytes")
    if progress:
        progress(done, total)


def _finalize(url, dest: Path, part: Path, meta: Path, total, sha256, expected_size, source_id) -> Path:
    size = part.stat().st_size
    if total is not None and size != total:
        _discard(part, meta)
        raise SourceMismatchError(f"{url}: downloaded {size} bytes but the server announced {total}; "
                                  "the partial file was deleted, retry", source_id=source_id)
    if expected_size is not None and size != expected_size:
        _discard(part, meta)
        raise SourceMismatchError(f"{url}: downloaded {size} bytes, the release expects {expected_size}; "
                                  "it is another file or version", source_id=source_id)
    if sha256:
        actual = sha256_file(part)
        if actual != sha256.strip().lower():
            _discard(part, meta)
            raise ChecksumMismatchError(
                f"{url}: downloaded file has SHA-256 {actual}, the release expects {sha256.strip().lower()}; "
                "the host serves another file (the download was deleted); provide the right one with --source-dir",
                source_id=source_id)
    os.replace(part, dest)
    meta.unlink(missing_ok=True)
    return dest
