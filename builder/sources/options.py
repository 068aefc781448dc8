"""How sources are fetched: :class:`FetchOptions`, with the downloaders' own options nested and
typed (:class:`~orbit_builder.sources.http.HttpOptions`, :class:`~orbit_builder.sources.ytdlp.YtdlpOptions`).

Every option object is validated when it is built: a mistyped key or a value of the wrong
kind is refused there (:class:`~orbit_dataset.errors.InvalidInputError` naming the key), not
as one failed source after another later in a worker. Options become plain dicts only at the
process boundary (:func:`dict_from_options` / :func:`options_from_dict`, used by the worker
transport alone).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Mapping

from orbit_builder.sources.http import HttpOptions
from orbit_builder.sources.ytdlp import YtdlpOptions
from orbit_dataset.errors import InvalidInputError

#: Every URL kind (``orbit_dataset.release.schema.URL_KINDS``); ``allowed_kinds`` picks from these.
ALL_KINDS = ("https", "youtube", "hf", "file", "synthetic")
#: Kinds a release fetched from the Hub may use: a remote release may not name files on this machine.
REMOTE_RELEASE_KINDS = ("https", "youtube", "hf", "synthetic")


def typed_options(cls, value, where: str):
    """``value`` as an instance of the options dataclass ``cls``: an instance as is, a mapping
    built into one (lists become tuples where the field's default is a tuple, as after JSON).

    Raises:
        InvalidInputError: a key ``cls`` has no field of (named, with the known keys), or
            ``value`` is neither.
    """
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise InvalidInputError(f"{where} must be a {cls.__name__} or a dict of its options; got {value!r}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(value) - set(fields))
    if unknown:
        raise InvalidInputError(f"{where}: unknown option(s) {', '.join(map(repr, unknown))} of {cls.__name__}; "
                                f"known: {', '.join(sorted(fields))}")
    kwargs = {}
    for k, v in value.items():
        default = fields[k].default
        if isinstance(default, tuple) and isinstance(v, list):
            v = tuple(v)
        kwargs[k] = v
    return cls(**kwargs)


@dataclass(frozen=True)
class FetchOptions:
    """How sources are fetched (validated when built; JSON-able through :func:`dict_from_options`).

    Attributes:
        allowed_kinds: URL kinds a source may use (None: all of :data:`ALL_KINDS`); a source of
            another kind fails with :class:`~orbit_dataset.errors.SchemeNotAllowedError`.
        keep_sources: keep downloaded sources after their clips are built (default: delete them,
            so a full build needs the disk of ``workers`` sources at a time, not of all 77).
        http: :class:`~orbit_builder.sources.http.HttpOptions` of direct downloads (a dict of
            its fields is accepted and converted; an unknown key is refused).
        ytdlp: :class:`~orbit_builder.sources.ytdlp.YtdlpOptions` (likewise); its ``cookies``
            is the one place the cookies file is named (:attr:`cookies` reads it).
        hub_endpoint: Hugging Face endpoint (default: ``HF_ENDPOINT`` or huggingface.co).
        max_offset_frames: largest constant time offset (in frames) corrected between a
            download and the release.
        early_check: check the fingerprints of a direct (``https``) download's first seconds
            while it arrives and stop a wrong one (:mod:`orbit_builder.sources.early`).
    """

    allowed_kinds: tuple[str, ...] | None = None
    keep_sources: bool = False
    http: HttpOptions = field(default_factory=HttpOptions)
    ytdlp: YtdlpOptions = field(default_factory=YtdlpOptions)
    hub_endpoint: str | None = None
    max_offset_frames: int = 5
    early_check: bool = True

    def __post_init__(self):
        object.__setattr__(self, "http", typed_options(HttpOptions, self.http, "FetchOptions.http"))
        object.__setattr__(self, "ytdlp", typed_options(YtdlpOptions, self.ytdlp, "FetchOptions.ytdlp"))
        if self.allowed_kinds is not None:
            kinds = (self.allowed_kinds,) if isinstance(self.allowed_kinds, str) else tuple(self.allowed_kinds)
            bad = [k for k in kinds if k not in ALL_KINDS]
            if bad:
                raise InvalidInputError(f"FetchOptions.allowed_kinds: unknown URL kind(s) {', '.join(map(str, bad))}; "
                                        f"use {','.join(ALL_KINDS)}")
            object.__setattr__(self, "allowed_kinds", kinds)
        m = self.max_offset_frames
        if isinstance(m, bool) or not isinstance(m, int) or m < 0:
            raise InvalidInputError(f"max_offset_frames must be an integer >= 0; got {m!r}")

    @property
    def cookies(self) -> str | None:
        """The Netscape cookies.txt yt-dlp uses (``ytdlp.cookies``)."""
        return self.ytdlp.cookies


def dict_from_options(options) -> dict:
    """An options dataclass (nested ones included) as JSON-able data: the process boundary."""
    return dataclasses.asdict(options)


def options_from_dict(cls, data: Mapping | None, where: str | None = None):
    """The inverse of :func:`dict_from_options` (validated as when built)."""
    return typed_options(cls, dict(data or {}), where or cls.__name__)
