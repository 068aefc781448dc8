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

import json
import shlex
from pathlib import Path

from orbit_dataset.errors import InvalidInputError, NotABuildError, ReleaseLookupError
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


class Manifest:
    """``DIR/.orbit/manifest.json``: for each config, the clips that are complete and verified.

    ``data = {"layout": 1, "configs": {name: {"release_fingerprint", "release_version",
    "render_fingerprint", "data_dir", "clips": {clip_id: entry}}}}``; an entry holds the
    clip's render ``key``, ``video`` (relative path), ``video_size``, ``video_mtime_ns``,
    ``video_sha256``, ``n_frames``, ``frames_dir`` and the verification result. Saved atomically.
    """

    def __init__(self, root: Path, data: dict | None = None):
        self.root = Path(root)
        self.path = state_dir(root) / MANIFEST_NAME
        self.data = data or {"layout": LAYOUT_VERSION, "configs": {}}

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
            data = None
        except ValueError as exc:
            raise NotABuildError(f"{path} is corrupt ({exc}); delete it and rebuild (videos are re-verified)") from None
        return cls(root, data)

    def config(self, name: str) -> dict:
        return self.data["configs"].setdefault(name, {"clips": {}})

    def save(self) -> None:
        atomic_write_text(self.path, json.dumps(self.data, indent=1, sort_keys=True))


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
        cfg = Manifest.load(root).data["configs"].get(config) or {}
    except NotABuildError:
        cfg = {}
    origin = cfg.get("origin") or {}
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
    configs = {k: v for k, v in Manifest.load(root, must_exist=True).data["configs"].items() if v.get("data_dir")}
    if config is None:
        if len(configs) != 1:
            raise InvalidInputError(f"{root} holds releases {sorted(configs)}; name one with config= (--config)")
        config = next(iter(configs))
    if config not in configs:
        raise ReleaseLookupError(f"{root} holds no built release {config!r} (it has {sorted(configs)}); "
                                 "name one of those with config= (--config)")
    shards = sorted((root / configs[config]["data_dir"]).glob("*.parquet"))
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
