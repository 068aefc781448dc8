"""Reading and writing releases (parquet + release.json + SUMMARY.md), and their summaries.

The public names are re-exported by :mod:`orbit_dataset.release` (use them from there):
:func:`load_release`, :func:`write_release`, :func:`embedded_releases`,
:func:`release_summary`, :func:`format_summary`. The layout is
:mod:`orbit_dataset.release.schema`'s; every field is documented in
``docs/release-format.md``. The dataclasses come from :mod:`orbit_dataset.release`
(imported inside the functions, so either module can be imported first).

Conventions: :mod:`orbit_dataset.conventions`; on disk ``world_from_rig`` keeps the top
three rows of each 4x4 pose (metres, float64, row-major).
"""

from __future__ import annotations

import json
import os
import shutil
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from orbit_dataset.errors import (
    FrameCountError,
    ReleaseExistsError,
    ReleaseFormatError,
    ReleaseIntegrityError,
    ReleaseNotFoundError,
    RotationSpecError,
    SchemaVersionError,
    TimestampError,
)
from orbit_dataset.release.model import Clip, Release, Source
from orbit_dataset.release.schema import (
    CHALLENGE_DESCRIPTIONS,
    CLIP_COLUMNS,
    CLIPS_FILE,
    FORMAT_NAME,
    OPTIONAL_SOURCE_COLUMNS,
    RELEASE_JSON,
    RELEASE_KEYS,
    SCHEMA_VERSION,
    SOURCE_COLUMNS,
    SOURCES_FILE,
    SUMMARY_FILE,
    SUPPORTED_SCHEMA_VERSIONS,
)
from orbit_dataset.release.validate import Plain, fail
from orbit_dataset.views.motion import MODES
from orbit_dataset.views.sampler import FRAME_FORMATS, NOISE_LEVELS_DEG

if TYPE_CHECKING:  # pragma: no cover
    from orbit_dataset.release.model import Clip, Release

#: Folder of the releases shipped inside the package (``load_release("mini")``).
EMBEDDED_RELEASES_DIR = Path(__file__).resolve().parents[1] / "releases"


# ----------------------------------------------------------------------------- summary


def release_summary(release: Release) -> dict:
    """Counts of a release: clips per tag, mode, noise level, frame format, split and source; frames.

    Returns:
        ``{"name", "version", "schema_version", "sources", "clips", "frames", "duration_s",
        "per_tag", "untagged", "per_mode", "per_noise", "per_format", "per_orientation",
        "per_split", "per_source"}`` (every vocabulary tag, mode, noise level and format
        is listed, with 0 where no clip has it).
    """

    clips = release.clips

    def count(values, keys):
        c = Counter(values)
        out = {k: c.get(k, 0) for k in keys}
        out.update({k: v for k, v in c.items() if k not in out})
        return out

    return {
        "name": release.name, "version": release.version, "schema_version": release.schema_version,
        "sources": len(release.sources), "clips": len(clips), "frames": release.n_frames,
        "duration_s": float(sum(c.n_frames / c.fps for c in clips)),
        "per_tag": count([t for c in clips for t in c.tags], release.tag_vocabulary),
        "untagged": sum(1 for c in clips if not c.tags),
        "per_mode": count([c.mode for c in clips], MODES),
        "per_noise": count([c.noise for c in clips], NOISE_LEVELS_DEG),
        "per_format": count([c.frame_format for c in clips], FRAME_FORMATS),
        "per_orientation": count([c.orientation for c in clips], ("landscape", "portrait")),
        "per_split": count([c.split for c in clips], ()),
        "per_source": count([c.source_id for c in clips], release.sources),
    }


def _table(header: Sequence[str], rows: Iterable[Sequence]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(x) for x in row) + " |" for row in rows]
    return lines


def format_summary(release: Release) -> str:
    """Markdown summary of a release (what SUMMARY.md holds and ``orbit release info`` prints)."""
    s = release_summary(release)
    out = [f"# Release `{release.name}` {release.version}", ""]
    if release.description:
        out += [release.description.strip(), ""]
    out += [f"Schema version {release.schema_version}; {s['sources']} sources, {s['clips']} clips, "
            f"{s['frames']} frames ({s['duration_s']:.1f} s of video). Content fingerprint "
            f"`{release.fingerprint()[:16]}`.", ""]
    descriptions = {**CHALLENGE_DESCRIPTIONS}
    out += ["## Clips per challenge tag", ""]
    out += _table(["tag", "clips", "meaning"], [(t, n, descriptions.get(t, "")) for t, n in s["per_tag"].items()])
    if s["untagged"]:
        out += [f"| (none) | {s['untagged']} | |"]
    for title, key in (("rotation mode", "per_mode"), ("noise level", "per_noise"), ("frame format", "per_format"),
                       ("split", "per_split")):
        out += ["", f"## Clips per {title}", ""]
        out += _table([title, "clips"], s[key].items())
    out += ["", "## Sources", ""]
    out += _table(["id", "url", "licence", "size", "fps", "duration (s)", "clips"],
                  [(src.id, f"`{src.url}`", src.license, f"{src.width}x{src.height}", f"{src.fps:g}",
                    f"{src.duration_s:.2f}", s["per_source"].get(src.id, 0)) for src in release.sources.values()])
    out += ["", "## Clips", ""]
    out += _table(["id", "source", "split", "frames", "source time (s)", "mode", "noise", "format", "HFOV",
                   "base face", "tags"],
                  [(c.id, c.source_id, c.split, c.n_frames, f"{c.source_start_s:.3f}-{c.source_end_s:.3f}", c.mode,
                    c.noise, c.frame_format, f"{c.hfov_deg:.1f}", c.base_face, ", ".join(c.tags) or "-")
                   for c in release.clips])
    if release.citation:
        out += ["", "## Citation", "", "```", release.citation.strip(), "```"]
    return "\n".join(out) + "\n"


# ----------------------------------------------------------------------------- parquet I/O


def _arrow_types():
    import pyarrow as pa  # lazy: heavy optional dependency

    return {"string": pa.string(), "int32": pa.int32(), "int64": pa.int64(), "uint64": pa.uint64(),
            "double": pa.float64(), "list<double>": pa.list_(pa.float64()), "list<string>": pa.list_(pa.string())}


def _schema(columns: Mapping[str, tuple[str, str]], table: str):
    import pyarrow as pa  # lazy: heavy optional dependency

    types = _arrow_types()
    nullable = {"sha256", *OPTIONAL_SOURCE_COLUMNS}
    fields = [pa.field(name, types[t], nullable=name in nullable, metadata={"description": d})
              for name, (t, d) in columns.items()]
    return pa.schema(fields, metadata={"orbit.schema_version": str(SCHEMA_VERSION), "orbit.table": table})


def _source_rows(release: Release) -> dict:
    srcs = list(release.sources.values())
    return {"id": [s.id for s in srcs], "url": [s.url for s in srcs], "license": [s.license for s in srcs],
            "attribution": [s.attribution for s in srcs], "projection": [s.projection for s in srcs],
            "width": [int(s.width) for s in srcs], "height": [int(s.height) for s in srcs],
            "fps": [float(s.fps) for s in srcs], "duration_s": [float(s.duration_s) for s in srcs],
            "fingerprint_times": [list(s.fingerprint_times) for s in srcs],
            "fingerprints": [list(s.fingerprints) for s in srcs], "sha256": [s.sha256 for s in srcs],
            "size_bytes": [None if s.size_bytes is None else int(s.size_bytes) for s in srcs]}


def _clip_rows(release: Release) -> dict:
    cols: dict[str, list] = {name: [] for name in CLIP_COLUMNS}
    for c in release.clips:
        spec = c.spec
        row = {"id": c.id, "source_id": c.source_id, "split": c.split, "source_start_s": c.source_start_s,
               "source_end_s": c.source_end_s, "n_frames": c.n_frames, "fps": float(c.fps),
               "source_times": c.source_times.tolist(), "world_from_rig": c.world_from_rig[:, :3, :].ravel().tolist(),
               "scale_factor": float(c.scale_factor), "rotation_seed": int(spec.seed),
               "sampler_version": int(spec.sampler_version), "mode": spec.mode, "noise_level": spec.noise_level,
               "hfov_deg": float(spec.hfov_deg), "frame_format": spec.frame_format, "width": int(spec.width),
               "height": int(spec.height), "orientation": c.orientation, "base_face": spec.base_face,
               "rotation_spec": json.dumps(c.rotation, sort_keys=True, allow_nan=False),
               "trajectory_hash": c.trajectory_hash, "tags": list(c.tags),
               "frame_fingerprints": list(c.frame_fingerprints)}
        for k, v in row.items():
            cols[k].append(v)
    return cols


def _write_parquet(columns: dict, schema, path: Path) -> None:
    import pyarrow as pa  # lazy: heavy optional dependency
    import pyarrow.parquet as pq  # lazy: heavy optional dependency

    table = pa.Table.from_pydict(columns, schema=schema)
    doubles = [f"{n}.list.element" if str(f.type).startswith("list") else n
               for n, f in zip(schema.names, schema) if "double" in str(f.type)]
    pq.write_table(table, path, compression="zstd", compression_level=9, use_byte_stream_split=doubles,
                   use_dictionary=[n for n, f in zip(schema.names, schema) if str(f.type) == "string"],
                   write_statistics=False, store_schema=True)


def _release_json(release: Release) -> dict:
    return {"format": FORMAT_NAME, "schema_version": int(release.schema_version), "name": release.name,
            "version": release.version, "description": release.description, "citation": release.citation,
            "tag_vocabulary": list(release.tag_vocabulary), "provenance": release.provenance,
            "counts": {"sources": len(release.sources), "clips": len(release.clips), "frames": release.n_frames},
            "files": {"sources": SOURCES_FILE, "clips": CLIPS_FILE, "summary": SUMMARY_FILE},
            "content_fingerprint": release.fingerprint()}


def write_release(release: Release, folder, *, overwrite: bool = False) -> Path:
    """Write ``release`` to ``folder`` (sources.parquet, clips.parquet, release.json, SUMMARY.md), atomically.

    The files are written to a temporary sibling folder that then replaces
    ``folder``, so a reader never sees a half-written release. The same release
    gives the same bytes (with the same pyarrow version).

    Args:
        release: a :class:`Release` (valid by construction).
        folder: output folder.
        overwrite: replace an existing release folder (one holding release.json, or empty);
            a folder holding anything else is never replaced.

    Returns:
        The folder, as a Path.

    Raises:
        ReleaseExistsError: ``folder`` exists and ``overwrite`` is False, or it is not a release folder.
    """

    if not isinstance(release, Release):
        raise ReleaseFormatError(f"write_release needs a Release; got {type(release).__name__}")
    folder = Path(folder)
    if folder.exists():
        is_release = (folder / RELEASE_JSON).is_file() or (folder.is_dir() and not any(folder.iterdir()))
        if not overwrite or not is_release:
            why = "pass overwrite=True to replace it" if is_release else "it is not a release folder; choose another"
            raise ReleaseExistsError(f"release folder {folder} already exists: {why}")
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = folder.parent / f".{folder.name}.tmp-{os.getpid()}"
    old = folder.parent / f".{folder.name}.old-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        _write_parquet(_source_rows(release), _schema(SOURCE_COLUMNS, "sources"), tmp / SOURCES_FILE)
        _write_parquet(_clip_rows(release), _schema(CLIP_COLUMNS, "clips"), tmp / CLIPS_FILE)
        (tmp / RELEASE_JSON).write_text(json.dumps(_release_json(release), indent=2, ensure_ascii=False,
                                                   allow_nan=False) + "\n", encoding="utf-8")
        (tmp / SUMMARY_FILE).write_text(format_summary(release), encoding="utf-8")
        if folder.exists():
            os.replace(folder, old)
        os.replace(tmp, folder)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.rmtree(old, ignore_errors=True)
    return folder


def embedded_releases() -> list[str]:
    """Names of the releases shipped inside the package (e.g. ``["mini"]``)."""
    if not EMBEDDED_RELEASES_DIR.is_dir():
        return []
    return sorted(p.name for p in EMBEDDED_RELEASES_DIR.iterdir() if (p / RELEASE_JSON).is_file())


def _resolve(name_or_path) -> Path:
    text = os.fspath(name_or_path)
    if isinstance(name_or_path, str) and "/" not in text and os.sep not in text and text in embedded_releases():
        return EMBEDDED_RELEASES_DIR / text
    path = Path(text)
    if path.is_file() and path.name == RELEASE_JSON:
        path = path.parent
    if not (path / RELEASE_JSON).is_file():
        names = ", ".join(embedded_releases()) or "none"
        where = ("the folder does not exist" if not path.exists() else f"{path} holds no {RELEASE_JSON}")
        bare = "/" not in text and os.sep not in text
        raise ReleaseNotFoundError(
            f"no release at {text!r}: it is neither an embedded release (embedded: {names}) nor a release folder "
            f"({where}). Fix: give a release folder (e.g. one written by `orbit release author`) or "
            f"hf://ORG/REPO@REVISION" + (f", or write ./{text} to mean a local folder of that name" if bare else ""))
    return path


def _read_json(path: Path) -> dict:
    file = path / RELEASE_JSON
    try:
        meta = json.loads(file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ReleaseFormatError(f"{file}: cannot be read as JSON ({exc}). Fix: restore the file",
                                 where=str(file)) from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise ReleaseFormatError(f"{file}: 'format' must be {FORMAT_NAME!r}; got {_get(meta, 'format')!r}. Fix: "
                                 "point at an orbit release folder", where=str(file), field="format")
    version = meta.get("schema_version")
    if isinstance(version, bool) or not isinstance(version, int) or version not in SUPPORTED_SCHEMA_VERSIONS:
        fail(SchemaVersionError, f"release {meta.get('name')!r}", "schema_version", version,
             f"is not supported by this orbit-dataset (it reads schema versions {list(SUPPORTED_SCHEMA_VERSIONS)})",
             "upgrade orbit-dataset (pip install -U orbit-dataset), or re-author the release with this version")
    types = {"str": str, "int": int, "list": list, "dict": dict}
    for key, (required, accepted) in RELEASE_KEYS.items():
        if key not in meta:
            if required:
                raise ReleaseFormatError(f"{file}: required key {key!r} is missing. Fix: restore it (see "
                                         "docs/release-format.md)", where=str(file), field=key)
            continue
        if not isinstance(meta[key], tuple(types[a] for a in accepted)) or isinstance(meta[key], bool):
            raise ReleaseFormatError(f"{file}: key {key!r} must be of type {'/'.join(accepted)}; got "
                                     f"{type(meta[key]).__name__}. Fix: restore it", where=str(file), field=key)
    return meta


def _get(meta, key):
    return meta.get(key) if isinstance(meta, dict) else None


def _read_table(path: Path, columns: Mapping[str, tuple[str, str]]):
    import pyarrow as pa  # lazy: heavy optional dependency
    import pyarrow.parquet as pq  # lazy: heavy optional dependency

    try:
        table = pq.read_table(path, use_threads=False)  # no thread pool: apache/arrow#34314
    except (OSError, pa.ArrowException) as exc:
        raise ReleaseFormatError(f"{path}: cannot be read as parquet ({exc}). Fix: restore the file",
                                 where=str(path)) from exc
    types = _arrow_types()
    for name, (type_name, _) in columns.items():
        if name in OPTIONAL_SOURCE_COLUMNS and columns is SOURCE_COLUMNS and name not in table.column_names:
            continue  # written before the column existed
        if name not in table.column_names:
            raise ReleaseFormatError(f"{path}: column {name!r} is missing. Fix: re-write the release with "
                                     "orbit_dataset.release.write_release", where=str(path), field=name)
        actual = table.schema.field(name).type
        if not actual.equals(types[type_name]):
            raise ReleaseFormatError(f"{path}: column {name!r} has type {actual}, expected {type_name}. Fix: "
                                     "re-write the release with write_release", where=str(path), field=name)
        if name not in ("sha256", *OPTIONAL_SOURCE_COLUMNS) and table.column(name).null_count:
            raise ReleaseFormatError(f"{path}: column {name!r} has null values. Fix: fill them",
                                     where=str(path), field=name)
    return table


def _list_column(table, name: str, numeric: bool) -> list:
    arr = table.column(name).combine_chunks()
    offsets = arr.offsets.to_numpy()
    values = arr.values.to_numpy(zero_copy_only=False) if numeric else arr.values.to_pylist()
    return [values[offsets[i]:offsets[i + 1]] for i in range(len(arr))]


def _check_columns(c: Clip, row: dict) -> None:
    """The redundant, human-readable clips.parquet columns must agree with the rotation spec and times."""
    where = f"clip {c.id!r}"
    if row["n_frames"] != c.n_frames:
        fail(FrameCountError, where, "n_frames", row["n_frames"], f"differs from the {c.n_frames} source_times",
             "store n_frames = len(source_times)")
    for col, value in (("source_start_s", c.source_start_s), ("source_end_s", c.source_end_s)):
        if row[col] != value:
            fail(TimestampError, where, col, row[col], f"differs from the clip's source_times ({value!r})",
                 "store the first and last source time")
    spec = c.spec
    for col, value in (("rotation_seed", spec.seed), ("sampler_version", spec.sampler_version), ("mode", spec.mode),
                       ("noise_level", spec.noise_level), ("hfov_deg", spec.hfov_deg),
                       ("frame_format", spec.frame_format), ("width", spec.width), ("height", spec.height),
                       ("orientation", c.orientation), ("base_face", spec.base_face)):
        if row[col] != value:
            fail(RotationSpecError, where, col, row[col], f"disagrees with rotation_spec ({value!r})",
                 "re-write the release with write_release (the column is derived from rotation_spec)")


def load_release(name_or_path, *, verify_trajectories: bool = False) -> Release:
    """Load and validate a release.

    Args:
        name_or_path: the name of an embedded release (``"mini"``; see
            :func:`embedded_releases`), a release folder, its release.json, or a
            :class:`Release` (returned as is). A bare name of an embedded release
            always means the embedded one; write ``./mini`` for a local folder.
        verify_trajectories: also re-synthesize every clip's view rotations and check
            their trajectory hashes (:class:`~orbit_dataset.errors.TrajectoryMismatchError`).

    Returns:
        The :class:`Release`.

    Raises:
        ReleaseNotFoundError, ReleaseFormatError, SchemaVersionError, ... : one
        :class:`~orbit_dataset.errors.ReleaseError` subclass per rule (see
        :mod:`orbit_dataset.release.validate`); ReleaseIntegrityError when the
        content does not match release.json's content fingerprint.
    """

    if isinstance(name_or_path, Release):
        if verify_trajectories:
            name_or_path.validate(verify_trajectories=True)
        return name_or_path
    path = _resolve(name_or_path)
    meta = _read_json(path)
    src_table = _read_table(path / SOURCES_FILE, SOURCE_COLUMNS)
    clip_table = _read_table(path / CLIPS_FILE, CLIP_COLUMNS)
    where = f"release {meta['name']!r}"

    src_rows = src_table.select([n for n in SOURCE_COLUMNS if n in src_table.column_names]).to_pylist()
    sources = [Source(**row) for row in src_rows]
    names = [c for c in CLIP_COLUMNS if c not in ("source_times", "world_from_rig", "frame_fingerprints")]
    rows = clip_table.select(names).to_pylist()
    times = _list_column(clip_table, "source_times", numeric=True)
    poses = _list_column(clip_table, "world_from_rig", numeric=True)
    fingerprints = _list_column(clip_table, "frame_fingerprints", numeric=False)
    clips = []
    for row, t, p, fp in zip(rows, times, poses, fingerprints):
        cw = f"clip {row['id']!r}"
        if p.size != 12 * t.size:
            fail(FrameCountError, cw, "world_from_rig", Plain(f"{p.size} values"),
                 f"are not 12 per frame for {t.size} source_times", "store the top 3 rows of one 4x4 pose per frame")
        pose = np.zeros((t.size, 4, 4))
        pose[:, :3, :] = p.reshape(-1, 3, 4)
        pose[:, 3, 3] = 1.0
        try:
            rotation = json.loads(row["rotation_spec"])
        except json.JSONDecodeError as exc:
            fail(RotationSpecError, cw, "rotation_spec", row["rotation_spec"], f"is not JSON ({exc})",
                 "store json.dumps(ClipSpec.to_dict())")
        clips.append(Clip(id=row["id"], source_id=row["source_id"], split=row["split"], source_times=t,
                          world_from_rig=pose, scale_factor=row["scale_factor"], rotation=rotation,
                          trajectory_hash=row["trajectory_hash"], tags=tuple(row["tags"]),
                          frame_fingerprints=tuple(fp), fps=row["fps"]))
    release = Release(name=meta["name"], version=meta["version"], schema_version=meta["schema_version"],
                      description=meta["description"], citation=meta["citation"],
                      tag_vocabulary=tuple(meta["tag_vocabulary"]), sources=sources, clips=tuple(clips),
                      provenance=meta.get("provenance", {}))
    for clip, row in zip(release.clips, rows):
        _check_columns(clip, row)
    if verify_trajectories:
        release.validate(verify_trajectories=True)
    actual = release.fingerprint()
    if actual != meta["content_fingerprint"]:
        fail(ReleaseIntegrityError, where, "content_fingerprint", meta["content_fingerprint"],
             f"does not match the content ({actual}): a file was edited or mixed from two releases",
             "restore the release, or re-write it with write_release after a deliberate edit")
    return release
