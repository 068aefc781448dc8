"""Map yt-dlp's errors to the typed :class:`~orbit_dataset.errors.SourceError` family.

:func:`classify_ytdlp_error` is pure (rules on the message text, in order: disk, rate
limit and bot checks, format, geo, account needed, removed, network);
:func:`translate_ytdlp_error` looks at the original exception first (``GeoRestrictedError``,
a disk-full ``OSError``, a timeout, an HTTP status through ``exc_info``) and keeps yt-dlp's
own text and its recent warnings in the message.
"""

from __future__ import annotations

import errno
import re

from orbit_dataset.errors import (
    DiskFullError,
    DownloadTimeoutError,
    FormatUnavailableError,
    GeoBlockedError,
    NetworkError,
    RateLimitedError,
    SourceError,
    SourcePrivateError,
    SourceRemovedError,
    SourceUnavailableError,
    UnsupportedSourceError,
)

# (pattern, error class), first match wins; patterns are lower case, ASCII apostrophes.
_RULES: tuple[tuple[str, type], ...] = (
    (r"no space left on device|disk quota exceeded|errno 28\b", DiskFullError),
    (r"not a bot|http error 429|too many requests|rate.?limit|try again later|captcha", RateLimitedError),
    (r"requested format is not available|no video formats found|format .* not available|"
     r"only images are available", FormatUnavailableError),
    (r"not made this video available in your country|not available (?:from|in) your (?:location|country)|"
     r"geo.?restrict|http error 451|blocked it in your country", GeoBlockedError),
    (r"private video|this video is private|members.only|channel's members|join this channel|"
     r"sign in to confirm your age|age.restricted|inappropriate for some users|please sign in|"
     r"login required|sign in|http error 40[13]\b|premium members", SourcePrivateError),
    (r"video unavailable|has been removed|been terminated|no longer available|does not exist|"
     r"is not available|content isn't available|http error 40[4]\b|http error 410|copyright claim|"
     r"violating youtube's|video has been deleted|not found", SourceRemovedError),
    (r"timed out|timeout", DownloadTimeoutError),
    (r"unsupported url", UnsupportedSourceError),
    (r"http error 5\d\d|connection (?:refused|reset|aborted)|remote end closed|network is unreachable|"
     r"name or service not known|temporary failure in name resolution|getaddrinfo failed|nodename nor|"
     r"incompleteread|incomplete read|bytes read|ssl|certificate|urlopen error|unable to download|"
     r"unable to connect|broken pipe|transport", NetworkError),
)


def classify_ytdlp_error(message: str) -> type:
    """The :class:`~orbit_dataset.errors.SourceError` subclass for a yt-dlp error message.

    Pure. Rules are tried in order (disk, rate limit and bot checks, format, geo, account needed,
    removed, timeout, unsupported URL, network); an unknown message gives
    :class:`~orbit_dataset.errors.SourceUnavailableError`.

    Args:
        message: yt-dlp's text, e.g. ``"ERROR: [youtube] xyz: Private video. Sign in if ..."``.
    """
    text = (message or "").replace("\u2019", "'").replace("\u2018", "'").lower()
    for pattern, cls in _RULES:
        if re.search(pattern, text):
            return cls
    return SourceUnavailableError


def translate_ytdlp_error(exc: BaseException, *, url: str, source_id: str | None = None,
                          warnings: list[str] | tuple = ()) -> SourceError:
    """Our typed error for a yt-dlp exception.

    The original exception is looked at first (following ``exc_info``: a ``GeoRestrictedError``,
    an ``OSError`` with ENOSPC, a timeout, an HTTP error's ``status``), then the message
    (:func:`classify_ytdlp_error`).

    Args:
        exc: a ``yt_dlp.utils.YoutubeDLError`` (usually a ``DownloadError``).
        url: the URL fetched (named in the message); source_id: the release's source id.
        warnings: yt-dlp's last warnings, appended to the message.

    Returns:
        The error (not raised), carrying yt-dlp's text, ``source_id`` and what to do.
    """
    from yt_dlp.utils import GeoRestrictedError as YtGeo  # lazy: heavy optional dependency

    text = str(exc).strip()
    cause = exc
    for _ in range(5):
        info = getattr(cause, "exc_info", None)
        inner = info[1] if info and len(info) > 1 else None
        if inner is None or inner is cause:
            break
        cause = inner
    cls = None
    if isinstance(cause, YtGeo) or isinstance(exc, YtGeo):
        cls = GeoBlockedError
    elif isinstance(cause, OSError) and cause.errno in (errno.ENOSPC, errno.EDQUOT):
        cls = DiskFullError
    elif isinstance(cause, TimeoutError):
        cls = DownloadTimeoutError
    else:
        status = getattr(cause, "status", None)
        if isinstance(status, int) and 400 <= status < 600:
            cls = classify_ytdlp_error(f"HTTP Error {status}")
    if cls is None or cls is SourceUnavailableError:
        cls = classify_ytdlp_error(text)
    hint = {
        SourceRemovedError: "the video is gone; drop it or get the file elsewhere (--source-dir)",
        SourcePrivateError: "pass a cookies file of an account that can watch it (YtdlpOptions.cookies / --cookies)",
        GeoBlockedError: "fetch it from a country where it is available, or pass the file with --source-dir",
        RateLimitedError: "wait (up to an hour) and build again with longer sleeps, or pass a cookies file",
        FormatUnavailableError: "the host offers no usable format; update yt-dlp, or pass the file with --source-dir",
        DiskFullError: "free disk space or put the cache on another disk (--cache-dir)",
        DownloadTimeoutError: "the host stopped sending; build again later (the download resumes)",
        NetworkError: "check the connection and build again (the download resumes)",
        UnsupportedSourceError: "yt-dlp does not know this site; download the video yourself (--source-dir)",
    }.get(cls, "update yt-dlp (pip install -U yt-dlp) or pass the file with --source-dir")
    extra = f" (yt-dlp warnings: {' | '.join(warnings)})" if warnings else ""
    return cls(f"source {source_id or url!r}: yt-dlp could not fetch {url}: {text}{extra}; {hint}",
               source_id=source_id)
