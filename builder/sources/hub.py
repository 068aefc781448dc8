"""The Hugging Face Hub provider: release metadata and source videos named by ``hf://`` URLs.

Two uses, both through ``huggingface_hub`` (``snapshot_download`` / ``hf_hub_download``):

* **Release metadata**: ``orbit build hf://ORG/REPO@REVISION[/path/to/release]``.
  :func:`fetch_release` downloads only the release's own files (``release.json``,
  ``sources.parquet``, ``clips.parquet``, ``SUMMARY.md`` of that folder) into the Hub cache and
  returns the snapshot folder and the commit it resolved to. A revision that is a full commit
  sha is used as is (no request resolves it); a branch or tag is resolved by the Hub; no revision
  means the repo's current ``main``; only a full sha counts as pinned (``HubRelease.pinned``; otherwise
  ``HubRelease.commit_sha`` is what to pin it to).
* **Source videos**: a release source whose URL is ``hf://[datasets/]OWNER/REPO[@REV]/path.mp4``.
  :func:`download_hub_file` puts the file at ``dest`` atomically.

URL forms (:func:`parse_hf_url`)::
    hf://OWNER/REPO[@REV][/PATH]            a dataset repo (the default: releases and videos live there)
    hf://datasets/OWNER/REPO[@REV][/PATH]   the same, explicitly
    hf://models/OWNER/REPO[@REV][/PATH]     a model repo
    hf://spaces/OWNER/REPO[@REV][/PATH]     a Space

(an owner literally named ``datasets``/``models``/``spaces`` is reached with the explicit prefix,
e.g. ``hf://datasets/models/REPO``). ``REV`` is a branch, tag or commit sha made of letters,
digits and ``. _ -``; a ref with slashes is written with ``%2F`` (``@refs%2Fpr%2F3``). Paths have
no empty, ``.`` or ``..`` segments, no backslash, query or fragment.

Offline: ``HF_HUB_OFFLINE`` is honoured when each function is called (``huggingface_hub`` reads
it only at import, so the environment is checked again here and ``local_files_only=True`` is
passed): only the cache is used, and nothing cached raises :class:`NetworkError` saying so.
Offline without a revision uses the cached ``refs/main`` (still unpinned).

Disk use of videos: :func:`download_hub_file` lets ``huggingface_hub`` download into a private
cache folder beside ``dest`` (``.<name>.hub-<host>-<pid>-<random>/``, same file system), then *renames* the blob
to ``dest`` and deletes that folder: the video is never on disk twice and no Hub cache of videos
is left behind (the build's own source cache is the cache). ``huggingface_hub`` 2.x resumes a
dropped connection within one call (HTTP Range); its partial files are private to one process,
so a download killed with ``kill -9`` starts again from zero on the next call (the leftover
folder of a dead process is deleted first). When the Hub gives the file's SHA-256 (LFS files:
the ``X-Linked-Etag``), the bytes received are checked against it before they are renamed.

Errors are mapped to :mod:`orbit_dataset.errors`, keeping ``huggingface_hub``'s message text:
repository / revision / file not found -> :class:`SourceRemovedError` (sources) or
:class:`ReleaseNotFoundError` (releases); gated, 401, 403 -> :class:`SourcePrivateError`;
429 -> :class:`RateLimitedError`; timeouts -> :class:`DownloadTimeoutError`; connection errors
and 5xx -> :class:`NetworkError`; no space left -> :class:`DiskFullError`. ``huggingface_hub``
itself logs warnings (e.g. a resumed download) through its ``logging`` logger; this module
never prints, and it passes ``huggingface_hub`` a silent progress bar (or one that calls
``progress``).
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import socket
import uuid
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

from orbit_builder.sources.cache import process_alive
from orbit_dataset.canonical import sha256_file
from orbit_dataset.errors import (
    ChecksumMismatchError,
    CorruptSourceError,
    DiskFullError,
    DownloadTimeoutError,
    GeoBlockedError,
    InvalidInputError,
    MissingDependencyError,
    NetworkError,
    OrbitError,
    RateLimitedError,
    ReleaseNotFoundError,
    SourcePrivateError,
    SourceRemovedError,
)

#: ``hf://<prefix>/...`` -> huggingface_hub's repo_type.
REPO_TYPE_PREFIXES = {"datasets": "dataset", "models": "model", "spaces": "space"}
DEFAULT_REPO_TYPE = "dataset"
#: The files of a release folder that :func:`fetch_release` downloads (see :mod:`orbit_dataset.release.io`).
RELEASE_FILES = ("release.json", "sources.parquet", "clips.parquet", "SUMMARY.md")

_NAME_RE = re.compile(r"^[A-Za-z0-9](?:[A-Za-z0-9._-]{0,94}[A-Za-z0-9])?$")
_REV_SEGMENT_RE = re.compile(r"^[A-Za-z0-9._-]{1,128}$")
_SHA_RE = re.compile(r"^[0-9a-f]{40}$")
_SHA256_RE = re.compile(r"^[0-9a-f]{64}$")
_FORMS = ("hf://OWNER/REPO[@REV][/PATH] (a dataset repo), hf://datasets/OWNER/REPO[@REV][/PATH], "
          "hf://models/OWNER/REPO[@REV][/PATH] or hf://spaces/OWNER/REPO[@REV][/PATH]; REV is a branch, tag or "
          "commit sha of letters, digits and . _ - (%2F for a slash)")
_LOGIN = ("log in with an account that has access: `hf auth login` (`huggingface-cli login` before "
          "huggingface_hub 1.0) or set HF_TOKEN")


@dataclass(frozen=True)
class HubRef:
    """A parsed ``hf://`` URL.

    Attributes:
        repo_id: ``"OWNER/REPO"``.
        repo_type: ``"dataset"``, ``"model"`` or ``"space"`` (huggingface_hub's names).
        revision: branch, tag or commit sha; None for the repo's default branch.
        path: a file or folder in the repo, ``/``-separated; ``""`` for the repo root.
    """

    repo_id: str
    repo_type: str
    revision: str | None
    path: str

    def url(self) -> str:
        """The canonical ``hf://`` URL of this reference (dataset repos without a prefix, unless the owner
        is itself named like a prefix)."""
        prefix = {v: k for k, v in REPO_TYPE_PREFIXES.items()}[self.repo_type] + "/"
        if self.repo_type == DEFAULT_REPO_TYPE and self.repo_id.split("/")[0] not in REPO_TYPE_PREFIXES:
            prefix = ""
        rev = f"@{self.revision.replace('/', '%2F')}" if self.revision else ""
        return f"hf://{prefix}{self.repo_id}{rev}" + (f"/{self.path}" if self.path else "")

    def at(self, revision: str | None) -> "HubRef":
        """The same reference at another revision (e.g. the commit sha it resolved to, to pin it)."""
        return replace(self, revision=revision)


@dataclass(frozen=True)
class HubRelease:
    """A release folder fetched from the Hub.

    Attributes:
        folder: the local folder holding release.json and the parquet files (in the Hub cache).
        repo_id: ``"OWNER/REPO"``.
        revision: the revision asked for (None: the default branch).
        commit_sha: the 40-hex commit the files come from.
        pinned: the caller named a full commit sha (a branch or tag can move; pin with ``pinned_url``).
        from_cache: served from the cache only (``HF_HUB_OFFLINE``), without asking the Hub.
        pinned_url: the ``hf://`` URL of exactly this release: the same repo and folder ``@commit_sha``
            (what to tell a user who gave no revision).
    """

    folder: Path
    repo_id: str
    revision: str | None
    commit_sha: str
    pinned: bool
    from_cache: bool = False
    pinned_url: str = ""


def _bad(url, why: str) -> InvalidInputError:
    return InvalidInputError(f"hf URL {url!r} {why}; accepted forms: {_FORMS}")


def parse_hf_url(url: str) -> HubRef:
    """Parse an ``hf://`` URL (forms in the module docstring).

    Args:
        url: e.g. ``"hf://org/orbit-meta@v1.0"`` or ``"hf://datasets/org/videos@<sha>/clips/a.mp4"``.

    Returns:
        The :class:`HubRef` (``path`` is ``""`` when the URL names the repo root).

    Raises:
        InvalidInputError: not an ``hf://`` URL, or a malformed one (the message says which part and
            lists the accepted forms).
    """
    if not isinstance(url, str) or not url.lower().startswith("hf://"):
        raise _bad(url, "does not start with hf://")
    if any(c.isspace() or ord(c) < 32 for c in url) or "?" in url or "#" in url or "\\" in url:
        raise _bad(url, "contains whitespace, a control character, a backslash, a query or a fragment")
    parts = url[5:].split("/")
    repo_type = DEFAULT_REPO_TYPE
    if parts and parts[0] in REPO_TYPE_PREFIXES:
        repo_type = REPO_TYPE_PREFIXES[parts.pop(0)]
    if len(parts) < 2 or "" in parts:
        raise _bad(url, "has an empty part or names no OWNER/REPO")
    owner, name, rest = parts[0], parts[1], parts[2:]
    name, at, revision = name.partition("@")
    if at:
        revision = revision.replace("%2F", "/").replace("%2f", "/")
        segs = revision.split("/")
        if not revision or any(not _REV_SEGMENT_RE.match(s) or s in (".", "..") for s in segs) \
                or revision.endswith(".lock"):
            raise _bad(url, f"has the revision {revision!r}, which is no branch, tag or commit sha")
    for label, value in (("owner", owner), ("repo name", name)):
        if not _NAME_RE.match(value) or ".." in value or "--" in value:
            raise _bad(url, f"has the {label} {value!r} (letters, digits and . _ -, no '..' or '--', "
                            "at most 96 characters)")
    if any(s in (".", "..") for s in rest):
        raise _bad(url, "has a '.' or '..' path segment")
    return HubRef(repo_id=f"{owner}/{name}", repo_type=repo_type, revision=revision if at else None,
                  path="/".join(rest))


def hub_offline() -> bool:
    """Whether ``HF_HUB_OFFLINE`` is set now (read at call time; huggingface_hub's import-time value otherwise)."""
    value = os.environ.get("HF_HUB_OFFLINE")
    if value is not None:
        return value.strip().upper() in {"1", "ON", "YES", "TRUE"}
    try:
        from huggingface_hub import constants  # lazy: heavy optional dependency
    except ImportError:  # pragma: no cover - a core dependency
        return False
    return bool(constants.HF_HUB_OFFLINE)


def _hub():
    try:
        import huggingface_hub  # lazy: heavy optional dependency
    except ImportError as exc:  # pragma: no cover - a core dependency
        raise MissingDependencyError("hf:// URLs need huggingface_hub: pip install 'huggingface-hub>=1.0'") from exc
    return huggingface_hub


class _Bar:
    """A tqdm stand-in for huggingface_hub: silent, or forwarding byte counts to ``progress(done, total)``."""

    def __init__(self, *args, total=None, initial=0, progress=None, **kwargs):
        self.total, self.n, self._progress = total, initial or 0, progress

    def update(self, n=1):
        self.n += n or 0
        if self._progress is not None:
            self._progress(int(self.n), int(self.total) if self.total else None)

    format_dict: dict = {}

    def refresh(self, *a, **k):
        pass

    close = reset = set_description = set_description_str = set_postfix_str = update_transfer = refresh

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def _bar_class(progress):
    if progress is None:
        return _Bar

    class _ProgressBar(_Bar):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, progress=progress, **kwargs)

    return _ProgressBar


# -- errors ------------------------------------------------------------------------------------------
def _chain(exc: BaseException):
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        yield exc
        exc = exc.__cause__ or exc.__context__


def _text(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _status_code(exc) -> int | None:
    return getattr(getattr(exc, "response", None), "status_code", None)


def _error_code(exc) -> str | None:
    return (getattr(getattr(exc, "response", None), "headers", None) or {}).get("X-Error-Code")


def _translate(exc: BaseException, *, what: str, ref: HubRef, release: bool, offline: bool, cache_dir,
               source_id: str | None) -> OrbitError | None:
    """Our error for a huggingface_hub / network / OS error, or None to let it propagate."""
    _hub()
    from huggingface_hub import errors  # lazy: heavy optional dependency
    kw = {"source_id": source_id}

    def removed(field: str, value, problem: str, fix: str, hub_text: str):
        msg = f"{what}: {field} {value!r} {problem} ({hub_text}); {fix}"
        if release:
            return ReleaseNotFoundError(msg, where=what, field=field, value=value, fix=fix)
        return SourceRemovedError(msg, **kw)

    for e in _chain(exc):
        text = _text(e)
        if isinstance(e, OrbitError):
            return e
        if isinstance(e, errors.GatedRepoError):
            return SourcePrivateError(f"{what}: the repo {ref.repo_id!r} is gated: accept its conditions on the "
                                      f"Hub, then {_LOGIN} ({text})", **kw)
        if isinstance(e, errors.RevisionNotFoundError):
            return removed("revision", ref.revision or "main", f"does not exist in {ref.repo_type} repo "
                           f"{ref.repo_id!r}", "check the @REVISION (a branch, tag or commit sha)", text)
        if isinstance(e, errors.RemoteEntryNotFoundError):
            return removed("path", ref.path, f"does not exist in {ref.repo_id!r} at revision "
                           f"{ref.revision or 'main'}", "check the path in the hf:// URL", text)
        if isinstance(e, errors.DisabledRepoError):
            return removed("repo", ref.repo_id, "is disabled on the Hub", "ask its owner, or use another copy", text)
        if isinstance(e, errors.RepositoryNotFoundError):
            if _error_code(e) != "RepoNotFound" and _status_code(e) in (401, 403):
                return SourcePrivateError(f"{what}: the repo {ref.repo_id!r} needs an account: {_LOGIN} ({text})",
                                          **kw)
            return removed("repo", ref.repo_id, f"is no {ref.repo_type} repo on the Hub",
                           f"check OWNER/REPO and the repo type (hf://models/... for a model repo); if it is "
                           f"private, {_LOGIN}", text)
        if isinstance(e, errors.EgressLimitError):
            return RateLimitedError(f"{what}: the Hub's download allowance is used up ({text}); retry later", **kw)
        status = _status_code(e) if isinstance(e, errors.HfHubHTTPError) else None
        if status is not None:
            if status in (401, 403):
                return SourcePrivateError(f"{what}: the Hub refused access (HTTP {status}): {_LOGIN} ({text})", **kw)
            if status in (404, 410):
                return removed("path", ref.path or ref.repo_id, f"is gone (HTTP {status})",
                               "check the hf:// URL", text)
            if status == 451:
                return GeoBlockedError(f"{what}: not available from here (HTTP 451) ({text})", **kw)
            if status == 429:
                return RateLimitedError(f"{what}: the Hub rate-limited this client (HTTP 429) ({text}); retry "
                                        f"later; logged-in users get a higher limit (`hf auth login` / `huggingface-cli login`, or HF_TOKEN)", **kw)
            return NetworkError(f"{what}: the Hub answered HTTP {status} ({text}); retry later", **kw)
        if isinstance(e, errors.OfflineModeIsEnabled) or (offline and isinstance(e, errors.LocalEntryNotFoundError)):
            where = f"the Hub cache {cache_dir}" if cache_dir else "the Hub cache (HF_HUB_CACHE)"
            return NetworkError(
                f"{what}: HF_HUB_OFFLINE is set and {ref.url()} (revision {ref.revision or 'main'}) is not in "
                f"{where}; run once with network access (HF_HUB_OFFLINE unset) to fill the cache, or point "
                f"cache_dir / HF_HUB_CACHE at a cache that holds it ({text})", **kw)
        name = type(e).__name__
        if isinstance(e, TimeoutError) or "Timeout" in name:
            return DownloadTimeoutError(f"{what}: the Hub stopped answering ({name}: {text}); retry later", **kw)
        if isinstance(e, ConnectionError) or name in ("ConnectError", "RemoteProtocolError", "ReadError",
                                                       "WriteError", "NetworkError", "ProxyError", "ProtocolError"):
            return NetworkError(f"{what}: cannot reach the Hub ({name}: {text})", **kw)
        if isinstance(e, OSError) and e.errno in (errno.ENOSPC, errno.EDQUOT):
            return DiskFullError(f"{what}: no space left on the disk ({text}); free space or use a cache folder "
                                 "on another disk (--cache-dir)", **kw)
        if isinstance(e, OSError) and "Consistency check failed" in text:
            return NetworkError(f"{what}: the download came back truncated ({text}); retry", **kw)
    if isinstance(exc, getattr(errors, "LocalEntryNotFoundError", ())):
        return NetworkError(f"{what}: the Hub could not be reached and nothing is cached ({_text(exc)})", **kw)
    return None


# -- releases -----------------------------------------------------------------------------------------
def fetch_release(ref: str, *, cache_dir: str | Path | None = None, endpoint: str | None = None,
                  token: str | bool | None = None) -> HubRelease:
    """Download a release folder from the Hub (only its files) and return where it lies.

    Args:
        ref: ``hf://[datasets/]ORG/REPO[@REVISION][/path/to/release]``.
        cache_dir: the Hub cache to use (default: huggingface_hub's, ``HF_HUB_CACHE``).
        endpoint: the Hub URL (default: ``HF_ENDPOINT`` or https://huggingface.co).
        token: a Hub token, True (the stored one), False (none) or None (huggingface_hub's default).

    Returns:
        A :class:`HubRelease`: ``folder`` (holding release.json, in the cache), ``commit_sha`` (40 hex),
        ``pinned`` (the revision given is a full commit sha), ``from_cache`` (``HF_HUB_OFFLINE``).

    Raises:
        InvalidInputError: a malformed ``ref``.
        ReleaseNotFoundError: no such repo or revision, or no release.json in that folder of the repo.
        SourcePrivateError: a gated or private repo (log in).
        RateLimitedError, NetworkError, DownloadTimeoutError: the Hub could not serve it; also
            NetworkError when ``HF_HUB_OFFLINE`` is set and the cache does not hold it.
        DiskFullError: no space left for the cache.
    """
    hub_ref = parse_hf_url(ref)
    if hub_ref.path == "release.json" or hub_ref.path.endswith("/release.json"):  # the file, not its folder
        hub_ref = replace(hub_ref, path=hub_ref.path[:-len("release.json")].rstrip("/"))
    offline = hub_offline()
    sub = hub_ref.path
    prefix = _glob_escape(f"{sub}/") if sub else ""
    what = f"release {hub_ref.url()}"
    hh = _hub()
    try:
        folder = hh.snapshot_download(
            hub_ref.repo_id, repo_type=hub_ref.repo_type, revision=hub_ref.revision, cache_dir=cache_dir,
            endpoint=endpoint, token=token, local_files_only=offline,
            allow_patterns=[prefix + name for name in RELEASE_FILES], tqdm_class=_Bar, max_workers=4)
    except Exception as exc:
        mapped = _translate(exc, what=what, ref=hub_ref, release=True, offline=offline, cache_dir=cache_dir,
                            source_id=None)
        if mapped is None:
            raise
        raise mapped from exc
    snapshot = Path(folder)
    sha = snapshot.name
    if not _SHA_RE.match(sha):  # pragma: no cover - huggingface_hub names snapshot folders by commit
        raise NetworkError(f"{what}: huggingface_hub returned {snapshot}, which is no commit snapshot folder")
    release_dir = snapshot / sub if sub else snapshot
    if not (release_dir / "release.json").is_file():
        fix = ("name the folder that holds release.json after the revision: hf://ORG/REPO@REV/path/to/release"
               if not sub else "check the folder path after the revision")
        raise ReleaseNotFoundError(
            f"{what}: path {sub or '(repo root)'!r} holds no release.json at commit {sha}; {fix}",
            where=what, field="path", value=sub or "", fix=fix)
    return HubRelease(folder=release_dir, repo_id=hub_ref.repo_id, revision=hub_ref.revision, commit_sha=sha,
                      pinned=bool(hub_ref.revision and _SHA_RE.match(hub_ref.revision)),
                      from_cache=offline, pinned_url=hub_ref.at(sha).url())


# -- source files -------------------------------------------------------------------------------------
def _host() -> str:
    return re.sub(r"[^A-Za-z0-9]+", "", socket.gethostname())[:32] or "host"


def _work_dir(dest: Path) -> Path:
    """A folder beside ``dest`` private to this call: ``.<name>.hub-<host>-<pid>-<random>``."""
    return dest.parent / f".{dest.name}.hub-{_host()}-{os.getpid()}-{uuid.uuid4().hex[:8]}"


def _remove_stale_work_dirs(dest: Path) -> None:
    """Delete the work folders beside ``dest`` left by processes of this host that died (kill -9);
    those of live processes and of other hosts (a shared disk) are left alone."""
    stem = f".{dest.name}.hub-"
    for entry in dest.parent.glob(f"{_glob_escape(stem)}*"):
        host, pid, _token = (entry.name[len(stem):].rsplit("-", 2) + ["", ""])[:3]
        if host == _host() and pid.isdigit() and not process_alive(int(pid)):
            shutil.rmtree(entry, ignore_errors=True)


def _glob_escape(text: str) -> str:
    """``text`` with glob metacharacters escaped (for ``Path.glob``)."""
    return re.sub(r"([*?\[])", r"[\1]", text)


def download_hub_file(url: str, dest: Path, *, endpoint: str | None = None, token=None,
                      progress: Callable[[int, int | None], None] | None = None, source_id: str | None = None,
                      sha256: str | None = None) -> Path:
    """Download the file an ``hf://`` URL names to ``dest``, atomically.

    Design (see the module docstring): huggingface_hub downloads into ``.<dest name>.hub-<host>-<pid>-<random>/``
    beside ``dest``; the blob is checked (the Hub's SHA-256 for LFS files, and ``sha256`` when
    given), renamed to ``dest`` (``os.replace``: a reader sees the old file or the whole new one),
    and the folder is deleted. The file is always downloaded: caching is the caller's.

    Args:
        url: ``hf://[datasets/|models/|spaces/]OWNER/REPO[@REV]/path/in/repo``.
        dest: the final path (its folder is created).
        endpoint: the Hub URL (default: ``HF_ENDPOINT`` or https://huggingface.co).
        token: a Hub token, True, False or None (huggingface_hub's default: HF_TOKEN / the stored login).
        progress: called with ``(bytes done, total bytes or None)`` while downloading.
        source_id: the release's source id, carried by the errors.
        sha256: the release's SHA-256 of the file (hex), checked before the file reaches ``dest``.

    Returns:
        ``dest``.

    Raises:
        InvalidInputError: a malformed URL, or one naming no file.
        SourceRemovedError: no such repo, revision or file.
        SourcePrivateError: gated or private (log in).
        RateLimitedError, NetworkError, DownloadTimeoutError: the Hub could not serve it (NetworkError
            also when ``HF_HUB_OFFLINE`` is set).
        CorruptSourceError: the bytes received do not hash to the Hub's own SHA-256 of the file.
        ChecksumMismatchError: they do not hash to ``sha256``.
        DiskFullError: no space left beside ``dest``.
    """
    ref = parse_hf_url(url)
    if not ref.path:
        raise _bad(url, "names a repo but no file in it")
    dest = Path(dest)
    offline = hub_offline()
    label = f"source {source_id!r} ({url})" if source_id else f"hf file {url}"
    if offline:
        raise NetworkError(f"{label}: HF_HUB_OFFLINE is set, so it cannot be downloaded; unset HF_HUB_OFFLINE, "
                           f"or put the file in a folder as {source_id or Path(ref.path).stem}"
                           f"{Path(ref.path).suffix} and pass it with --source-dir", source_id=source_id)
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        mapped = _translate(exc, what=label, ref=ref, release=False, offline=False, cache_dir=None,
                            source_id=source_id)
        raise (mapped or exc) from exc
    _remove_stale_work_dirs(dest)
    work = _work_dir(dest)
    hh = _hub()
    try:
        try:
            got = hh.hf_hub_download(ref.repo_id, ref.path, repo_type=ref.repo_type, revision=ref.revision,
                                     cache_dir=work, endpoint=endpoint, token=token,
                                     tqdm_class=_bar_class(progress))
        except Exception as exc:
            mapped = _translate(exc, what=label, ref=ref, release=False, offline=False, cache_dir=None,
                                source_id=source_id)
            if mapped is None:
                raise
            raise mapped from exc
        blob = Path(os.path.realpath(got))
        hub_sha = blob.name if _SHA256_RE.match(blob.name) else None
        if hub_sha or sha256:
            actual = sha256_file(blob)
            if hub_sha and actual != hub_sha:
                raise CorruptSourceError(
                    f"{label}: the {blob.stat().st_size} bytes received hash to {actual}, not to the Hub's SHA-256 "
                    f"{hub_sha} of the file: corrupted in transit; retry", source_id=source_id)
            if sha256 and actual != sha256.lower():
                raise ChecksumMismatchError(
                    f"{label}: the file on the Hub has SHA-256 {actual}, the release expects {sha256}: the repo "
                    "holds another file at that path (pin the URL to the release's commit)", source_id=source_id)
        try:
            os.replace(blob, dest)
        except OSError as exc:
            mapped = _translate(exc, what=label, ref=ref, release=False, offline=False, cache_dir=None,
                                source_id=source_id)
            raise (mapped or exc) from exc
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return dest
