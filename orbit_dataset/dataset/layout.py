"""The contract of a built dataset folder: its layout, its manifest, and the commands that (re)build it.

Shared by the builder (which writes folders) and the library (which loads, scores and
exports them). Layout of a folder ``DIR`` (paths in rows are relative to it)::
    DIR/README.md                              dataset card (YAML configs -> parquet globs)
    DIR/data/<config>/<fp16>/<split>-00000-of-00001.parquet
    DIR/videos/<config>/<clip_id>.mp4
    DIR/frames/<config>/<clip_id>/000000.png   (--format frames)
    DIR/.lock                                  fcntl.flock of a running build (holds its pid)
    DIR/.orbit/manifest.json                   verified clips (the build's memory)
    DIR/.orbit/releases/<config>/              copy of the release metadata the build used
    DIR/.orbit/sources/                        default source cache

The card is the single switch point: shards are written into a new folder named
by the render fingerprint, then the card is replaced (``os.replace``), then
the folders it no longer names are deleted. A build killed at any moment leaves
either the old card with its shards or the new one with its shards.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Mapping

from orbit_dataset.canonical import sha256_file
from orbit_dataset.errors import (
    SOURCE_STATUSES,
    InvalidInputError,
    NotABuildError,
    ReleaseLookupError,
    SourceAvailability,
)
from orbit_dataset.files import atomic_write_text
from orbit_dataset.messages import preview
from orbit_dataset.release.io import embedded_releases, load_release

#: Sub-folders of a dataset folder (paths in rows are relative to the folder).
DATA_DIR = "data"
VIDEO_DIR = "videos"
FRAMES_DIR = "frames"
STATE_DIR = ".orbit"
MANIFEST_NAME = "manifest.json"
#: File name of frame ``i`` in a clip's image folder (``--format frames``).
FRAME_NAME = "{:06d}.png"
#: Layout version of the dataset folder (bumped when rows or paths change meaning).
LAYOUT_VERSION = 1


def state_dir(root: Path) -> Path:
    return Path(root) / STATE_DIR


class ClipState(StrEnum):
    """What a recorded clip's video on disk is now (:meth:`ClipRecord.state`)."""

    COMPLETE = "complete"  # the recorded size and mtime
    MOVED = "moved"  # other mtime, same bytes (a copy of the folder): complete; the record's mtime is stale
    MISSING = "missing"  # the video is gone
    DAMAGED = "damaged"  # the video changed since its build (other size or bytes)


def _fields_of(cls, data: Mapping) -> tuple[dict, dict]:
    """(known fields, everything else) of a JSON record of ``cls``."""
    names = {f.name for f in dataclasses.fields(cls)} - {"extra"}
    return {k: v for k, v in data.items() if k in names}, {k: v for k, v in data.items() if k not in names}


@dataclass
class ClipRecord:
    """A built and verified clip (one entry of a config's ``clips``): its render ``key``, its
    video (path relative to the folder, size, mtime, SHA-256), frame count, image folder, and
    the verification result."""

    key: str
    video: str
    video_size: int
    video_mtime_ns: int
    video_sha256: str
    n_frames: int
    frames_dir: str | None = None
    match_fraction: float | None = None
    max_distance: int | None = None

    @classmethod
    def from_json(cls, data: Mapping) -> "ClipRecord":
        known, _ = _fields_of(cls, data)
        return cls(**known)

    def to_json(self) -> dict:
        return dataclasses.asdict(self)

    def state(self, root) -> ClipState:
        """The video's state against this record (reads, never writes; a SHA-256 only when the
        mtime differs)."""
        video = Path(root) / self.video
        try:
            size, mtime = file_stat(video)
        except FileNotFoundError:
            return ClipState.MISSING
        if size != self.video_size:
            return ClipState.DAMAGED
        if mtime == self.video_mtime_ns:
            return ClipState.COMPLETE
        return ClipState.MOVED if sha256_file(video) == self.video_sha256 else ClipState.DAMAGED

    def has_frames(self, root) -> bool:
        """Whether its image folder (``--format frames``) is complete."""
        return bool(self.frames_dir) and (Path(root) / self.frames_dir / FRAME_NAME.format(self.n_frames - 1)).is_file()


@dataclass
class SourceRecord:
    """A source's availability as the last build that fetched it found it: ``status`` ("ok" or
    why not, :class:`orbit_dataset.errors.SourceAvailability`), the provider's ``error`` text, the
    provider, the URL, when it was checked and how many selected clips use it; ``extra``: what the
    source check found (projection, size, fps, time offset, warnings, the file, ...)."""

    status: SourceAvailability | str
    error: str | None = None
    provider: str | None = None
    url: str | None = None
    checked: str | None = None
    clips_selected: int | None = None
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.status in SOURCE_STATUSES:  # an unknown one (a newer version's) is kept as written
            self.status = SourceAvailability(self.status)

    @classmethod
    def from_json(cls, data: Mapping) -> "SourceRecord":
        known, extra = _fields_of(cls, data)
        return cls(**known, extra=extra)

    def to_json(self) -> dict:
        out = {**self.extra, **{k: v for k, v in dataclasses.asdict(self).items() if k != "extra"}}
        return out

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def get(self, name: str, default=None):
        """A field or an ``extra`` entry by name (what the check found: ``width``, ``file``, ...)."""
        return getattr(self, name) if name in _SOURCE_FIELDS else self.extra.get(name, default)


@dataclass
class FailureRecord:
    """Why the last build that tried a clip did not build it: its ``status`` (a build outcome:
    ``crashed``, ``refused``, ``failed``, ``missing-source``, ...) and the cause's fields (the
    stage, the exception's type and message, a dead worker's exit code and signal, the source's
    availability). Dropped once the clip is built."""

    status: str
    stage: str | None = None
    error_type: str | None = None
    message: str | None = None
    exit_code: int | None = None
    signal: str | None = None
    source_status: str | None = None
    checked: str | None = None

    @classmethod
    def from_json(cls, data: Mapping) -> "FailureRecord":
        known, _ = _fields_of(cls, data)
        return cls(**known)

    def to_json(self) -> dict:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


@dataclass
class ConfigRecord:
    """One release built into the folder: its verified ``clips``, each source's availability
    record, why the last build did not build the clips it could not (``failures``), the clips builds were asked for (``selected``; None in folders built before it was
    recorded), where the release came from (``origin``), and what the writer wrote (fingerprints,
    ``data_dir``, card ``info`` and rows, ``splits``, the package version)."""

    clips: dict[str, ClipRecord] = field(default_factory=dict)
    sources: dict[str, SourceRecord] = field(default_factory=dict)
    selected: list[str] | None = None
    origin: dict | None = None
    release_fingerprint: str | None = None
    release_version: str | None = None
    render_fingerprint: str | None = None
    data_dir: str | None = None
    info: dict | None = None
    card_rows: list | None = None
    splits: list[str] = field(default_factory=list)
    package_version: str | None = None
    failures: dict[str, FailureRecord] = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_json(cls, data: Mapping) -> "ConfigRecord":
        known, extra = _fields_of(cls, data)
        known["clips"] = {k: ClipRecord.from_json(v) for k, v in known.get("clips", {}).items()}
        known["sources"] = {k: SourceRecord.from_json(v) for k, v in known.get("sources", {}).items()}
        known["failures"] = {k: FailureRecord.from_json(v) for k, v in known.get("failures", {}).items()}
        return cls(**known, extra=extra)

    def to_json(self) -> dict:
        out = {**self.extra, "clips": {k: v.to_json() for k, v in self.clips.items()},
               "sources": {k: v.to_json() for k, v in self.sources.items()}}
        if self.failures:
            out["failures"] = {k: v.to_json() for k, v in self.failures.items()}
        for f in dataclasses.fields(self):
            if f.name not in ("clips", "sources", "failures", "extra") and getattr(self, f.name) is not None:
                out[f.name] = getattr(self, f.name)
        return out


_SOURCE_FIELDS = {f.name for f in dataclasses.fields(SourceRecord)} - {"extra"}


class Manifest:
    """``DIR/.orbit/manifest.json``: for each config (release) its :class:`ConfigRecord`.

    On disk: ``{"layout": 1, "configs": {name: ConfigRecord.to_json()}}`` (the JSON of today's
    and of older builds reads the same; keys this version does not know are kept). Saved atomically.
    """

    def __init__(self, root: Path, configs: dict[str, ConfigRecord] | None = None, layout: int = LAYOUT_VERSION):
        self.root = Path(root)
        self.path = state_dir(root) / MANIFEST_NAME
        self.configs: dict[str, ConfigRecord] = configs or {}
        self.layout = layout

    @classmethod
    def load(cls, root: Path, must_exist: bool = False) -> "Manifest":
        path = state_dir(root) / MANIFEST_NAME
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            if must_exist:
                what = ("does not exist" if not Path(root).exists() else
                        f"is not an ORBIT dataset folder built by `orbit build` (no {STATE_DIR}/{MANIFEST_NAME})")
                raise NotABuildError(f"{root} {what}; build one with `orbit build RELEASE --out {root}` "
                                     "(RELEASE: mini, a release folder or hf://ORG/REPO@REVISION)") from None
            return cls(root)
        except ValueError as exc:
            raise NotABuildError(f"{path} is corrupt ({exc}); delete it and rebuild (videos are re-verified)") from None
        try:
            configs = {k: ConfigRecord.from_json(v) for k, v in data.get("configs", {}).items()}
        except (TypeError, AttributeError) as exc:
            raise NotABuildError(f"{path} is corrupt ({exc}); delete it and rebuild (videos are re-verified)") from None
        return cls(root, configs, data.get("layout", LAYOUT_VERSION))

    def config(self, name: str) -> ConfigRecord:
        """The record of config ``name`` (created empty when the folder has none)."""
        return self.configs.setdefault(name, ConfigRecord())

    def to_json(self) -> dict:
        return {"layout": self.layout, "configs": {k: v.to_json() for k, v in self.configs.items()}}

    def save(self) -> None:
        atomic_write_text(self.path, json.dumps(self.to_json(), indent=1, sort_keys=True))


def file_stat(path: Path) -> tuple[int, int]:
    st = Path(path).stat()
    return st.st_size, st.st_mtime_ns


def stored_releases_dir(root: Path) -> Path:
    """The folder of ``root`` where builds keep a copy of each release they built (one folder per name)."""
    return state_dir(root) / "releases"


def stored_release(root: Path, name: str):
    """The release copy a build of ``root`` stored for config ``name``."""
    folder = stored_releases_dir(root) / name
    if not folder.is_dir():
        raise NotABuildError(f"{root} holds no copy of release {name!r} ({folder}); rebuild it with `orbit build`")
    return load_release(folder)


# --------------------------------------------------------------------------- hints that work


def release_ref(root, config: str) -> str:
    """What to pass to ``orbit build`` to rebuild ``config`` of ``root``: the ``hf://…@commit`` or
    release folder its build recorded, the embedded release of that name, else the copy of the
    release the build stored in ``root`` (always a valid release folder)."""
    root = Path(root)
    try:
        cfg = Manifest.load(root).configs.get(config)
    except NotABuildError:
        cfg = None
    origin = (cfg.origin if cfg else None) or {}
    if origin.get("commit"):
        return origin.get("pinned_url") or origin["ref"]
    if origin.get("ref") and (Path(origin["ref"]) / "release.json").is_file():
        return origin["ref"]
    if config in embedded_releases():
        return config
    stored = stored_releases_dir(root) / config
    return str(stored) if stored.is_dir() else config


def build_command(root, config: str, clip_ids=None, *, format: str | None = None) -> str:
    """The ``orbit build`` command line that builds ``clip_ids`` (None: every clip) of ``config``
    into ``root`` (it resumes and accumulates: what is built stays)."""
    cmd = f"orbit build {shlex.quote(release_ref(root, config))} --out {shlex.quote(str(root))}"
    if clip_ids:
        cmd += " --clips " + " ".join(shlex.quote(c) for c in clip_ids)
    if format:
        cmd += f" --format {format}"
    return cmd


def load_hint(root, config: str, split: str | None = "test") -> str:
    """``datasets.load_dataset(...)`` with the **absolute** path of ``root``: a relative name such as
    ``"orbit"`` run from another folder makes ``datasets`` serve an older build from its cache."""
    path = json.dumps(str(Path(root).resolve()), ensure_ascii=False)
    tail = f", split={json.dumps(split)}" if split else ""
    return f"datasets.load_dataset({path}, {json.dumps(config, ensure_ascii=False)}{tail})"


def built_rows(root, config: str | None = None, clip_ids=None) -> tuple[str, list[dict]]:
    """(config, rows) of the clips built in ``root`` (the served parquet rows, sorted by clip id):
    all of ``config`` (default: the only release built there), or only ``clip_ids``.

    Raises:
        NotABuildError: ``root`` is no build, or a clip of ``clip_ids`` is in the release but not
            built (the message gives the ``orbit build`` command that builds it).
        ReleaseLookupError: ``config`` is not built in ``root``, or a clip id is not in the release.
        InvalidInputError: several releases are built and ``config`` is None.
    """
    import pyarrow.parquet as pq  # lazy: heavy optional dependency

    root = Path(root)
    configs = {k: v for k, v in Manifest.load(root, must_exist=True).configs.items() if v.data_dir}
    if config is None:
        if len(configs) != 1:
            raise InvalidInputError(f"{root} holds releases {sorted(configs)}; name one with config= (--config)")
        config = next(iter(configs))
    if config not in configs:
        raise ReleaseLookupError(f"{root} holds no built release {config!r} (it has {sorted(configs)}); "
                                 "name one of those with config= (--config)")
    shards = sorted((root / configs[config].data_dir).glob("*.parquet"))
    # use_threads=False: small reads, and pyarrow's pool can abort the process at exit (apache/arrow#34314)
    rows = [r for s in shards for r in pq.read_table(s, use_threads=False).to_pylist()]
    if clip_ids is not None:
        wanted = set(clip_ids)
        built = sorted(r["clip_id"] for r in rows)
        missing = sorted(wanted - set(built))
        unknown = sorted(set(missing) - {c.id for c in stored_release(root, config).clips}) if missing else []
        if unknown:
            raise ReleaseLookupError(f"release {config!r} has no clip(s) {unknown}; {root} holds "
                                     f"{preview(built)} (`orbit status {root}` lists every clip)")
        if missing:
            raise NotABuildError(f"clip(s) {missing} of release {config!r} are not built in {root} (it holds "
                                 f"{preview(built)}); build them with `{build_command(root, config, missing)}`")
        rows = [r for r in rows if r["clip_id"] in wanted]
    return config, sorted(rows, key=lambda r: r["clip_id"])
