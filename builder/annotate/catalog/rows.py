"""The catalogue of ``orbit annotate --catalog``: one row per video, read and checked before any work.

A catalogue is a CSV file with a header row, or the same as JSON (a list of objects, or
``{"videos": [...]}``). Columns (docs/catalogue.md):

=============== ======================================================================
``video``       a file path (relative: to the catalogue's folder) or any URL ``orbit annotate``
                takes (``https://``, ``synthetic://``); required
``sha256``      the file's SHA-256 (64 hex digits), checked once it is fetched
``start, end``  the source time range in seconds (default: the whole video)
``license``     the video's licence (SPDX id or text); ``attribution`` its credit line
``camera_height`` the camera's height above the ground in metres, or ``scale`` a factor
                (not both; neither: SfM scale, which ``orbit release author`` refuses
                without ``--accept-unscaled``)
``mask``        a feature-mask image (relative: to the catalogue's folder)
``tags``        challenge tags (:data:`~orbit_dataset.release.schema.CHALLENGE_TAGS`),
                separated by spaces, commas or ``;`` (JSON: also a list)
``name``        the video's name: its folder in ``DIR`` and the prefix of its recipe ids
                (default: from the file name); unique in the catalogue
=============== ======================================================================

Empty cells (and JSON ``null``) take the defaults (:class:`~orbit_builder.annotate.config.AnnotateConfig`'s).
Every row is checked at once, before anything is fetched: a bad one raises
:class:`CatalogueRowError` naming the row (its 1-based number among the data rows, and the
line of a CSV file), the column and the fix.
"""

from __future__ import annotations

import csv
import json
import re
from dataclasses import dataclass
from pathlib import Path

from orbit_builder.annotate.config import AnnotateConfig
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.release.schema import CHALLENGE_TAGS, id_problem
from orbit_dataset.synthetic.spec import is_synthetic_url, parse_synthetic_url

COLUMNS = ("video", "sha256", "start", "end", "license", "attribution", "camera_height", "scale", "mask", "tags",
           "name")
#: Longest video name: its recipe ids ``<name>-kNN-sNN-c00`` stay within the release's 64 characters.
MAX_NAME = 52
_HEX64 = re.compile(r"^[0-9a-fA-F]{64}$")


class CatalogueRowError(InvalidInputError):
    """A catalogue row that cannot be annotated; ``row`` (1-based data row), ``column`` and ``value``
    say where, the message says what to write instead."""

    def __init__(self, message: str, *, row: int, column: str, value=None):
        super().__init__(message)
        self.row, self.column, self.value = row, column, value


@dataclass(frozen=True)
class CatalogueRow:
    """One checked video of a catalogue.

    Attributes:
        row: its 1-based number among the data rows.
        video: what ``annotate`` is given (a resolved file path, or the URL as written).
        name: its folder and id prefix (safe as a release id).
        sha256: the expected file SHA-256 (lower case), or None.
        options: the :class:`AnnotateConfig` fields this row sets (start, end, license, ...).
        tags: its challenge tags.
    """

    row: int
    video: str
    name: str
    sha256: str | None
    options: dict
    tags: tuple[str, ...] = ()

    def config(self, base: AnnotateConfig) -> AnnotateConfig:
        """``base`` (the command's options) with this row's on top."""
        return AnnotateConfig.from_options(base, self.options)

    def to_dict(self) -> dict:
        return {"row": self.row, "video": self.video, "name": self.name, "sha256": self.sha256,
                "options": dict(self.options), "tags": list(self.tags)}


def read_catalogue(path, base: AnnotateConfig | None = None) -> list[CatalogueRow]:
    """Every row of the catalogue at ``path`` (CSV, or JSON by its ``.json`` suffix), checked.

    Raises:
        CatalogueRowError: a bad row (the first one, in order), naming row and column.
        InvalidInputError: the file cannot be read, has no ``video`` column, an unknown column, or no row.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise InvalidInputError(f"catalogue {path}: cannot be read ({exc})") from exc
    records, lines = (_json_records(path, text) if path.suffix.lower() == ".json" else _csv_records(path, text))
    if not records:
        raise InvalidInputError(f"catalogue {path}: no video rows; write a header ({','.join(COLUMNS)}) and one "
                                "row per video")
    base = base or AnnotateConfig()
    rows, names = [], {}
    for k, (record, line) in enumerate(zip(records, lines), start=1):
        row = check_row(record, k, path.parent, base, where=f"catalogue {path}, row {k}"
                        + (f" (line {line})" if line else ""))
        if row.name in names:
            raise CatalogueRowError(f"catalogue {path}, row {k}, column name: {row.name!r} is also row "
                                    f"{names[row.name]}'s name; give each video its own name", row=k,
                                    column="name", value=row.name)
        names[row.name] = k
        rows.append(row)
    return rows


def _csv_records(path: Path, text: str) -> tuple[list[dict], list[int]]:
    reader = csv.DictReader(text.splitlines())
    header = [h.strip() for h in (reader.fieldnames or [])]
    _check_header(path, header)
    reader.fieldnames = header
    records, lines = [], []
    for rec in reader:
        if None in rec:
            raise CatalogueRowError(f"catalogue {path}, row {len(records) + 1} (line {reader.line_num}): more cells "
                                    f"than the header's {len(header)} columns (quote a cell that holds a comma)",
                                    row=len(records) + 1, column="", value=rec[None])
        if not any((v or "").strip() for v in rec.values()):
            continue  # a blank line
        records.append(rec)
        lines.append(reader.line_num)
    return records, lines


def _json_records(path: Path, text: str) -> tuple[list[dict], list[int | None]]:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidInputError(f"catalogue {path}: not JSON ({exc})") from exc
    if isinstance(data, dict) and set(data) == {"videos"}:
        data = data["videos"]
    if not isinstance(data, list) or not all(isinstance(r, dict) for r in data):
        raise InvalidInputError(f"catalogue {path}: must be a list of objects (one per video) or "
                                '{"videos": [...]}')
    for r in data:
        _check_header(path, list(r))
    return data, [None] * len(data)


def _check_header(path: Path, header: list[str]) -> None:
    unknown = [h for h in header if h not in COLUMNS]
    if unknown:
        raise InvalidInputError(f"catalogue {path}: unknown columns {unknown}; the columns are {list(COLUMNS)}")
    if "video" not in header:
        raise InvalidInputError(f"catalogue {path}: no 'video' column (the file or URL of each video)")


def _cell(record: dict, column: str):
    v = record.get(column)
    if isinstance(v, str):
        v = v.strip()
        return v or None
    return v


def check_row(record: dict, k: int, folder: Path, base: AnnotateConfig, where: str) -> CatalogueRow:
    """One record (column -> cell) as a :class:`CatalogueRow`, or :class:`CatalogueRowError`."""

    def bad(column: str, value, fix: str):
        return CatalogueRowError(f"{where}, column {column}: {value!r} {fix}", row=k, column=column, value=value)

    video = _cell(record, "video")
    if video is None:
        raise bad("video", video, "is empty; give the video's file or URL")
    video = str(video)
    if is_synthetic_url(video):
        try:
            parse_synthetic_url(video)
        except InvalidInputError as exc:
            raise bad("video", video, f"is not a valid synthetic:// URL: {exc}") from exc
    elif "://" not in video:
        file = (folder / video).expanduser()
        if not file.is_file():
            raise bad("video", video, f"is no file (looked for {file}); fix the path (relative paths are relative "
                                      "to the catalogue's folder)")
        video = str(file.resolve())
    sha = _cell(record, "sha256")
    if sha is not None and not (isinstance(sha, str) and _HEX64.match(sha)):
        raise bad("sha256", sha, "is not a SHA-256 (64 hexadecimal digits); leave it empty to skip the check")
    options: dict = {}
    for column in ("start", "end", "camera_height", "scale"):
        v = _cell(record, column)
        if v is None:
            continue
        try:
            num = float(v)
        except (TypeError, ValueError):
            raise bad(column, v, "is not a number") from None
        options["scale_factor" if column == "scale" else column] = num
    if "camera_height" in options and "scale_factor" in options:
        raise bad("scale", record.get("scale"), "is given with camera_height; give one of them, not both")
    for column in ("license", "attribution"):
        v = _cell(record, column)
        if v is not None:
            options[column] = str(v)
    mask = _cell(record, "mask")
    if mask is not None:
        file = (folder / str(mask)).expanduser()
        if not file.is_file():
            raise bad("mask", mask, f"is no file (looked for {file})")
        options["mask"] = str(file.resolve())
    tags = _tags(_cell(record, "tags"), bad)
    name = _cell(record, "name")
    if name is None:
        name = _default_name(video, k)
    name = str(name)
    problem = id_problem(name)
    if problem or len(name) > MAX_NAME:
        raise bad("name", name, f"{problem or f'is longer than {MAX_NAME} characters'}; it names the video's "
                                "folder and recipe ids")
    options["name"] = name
    _check_config(options, base, k, where, record)
    return CatalogueRow(k, video, name, sha.lower() if sha else None, options, tags)


def _tags(value, bad) -> tuple[str, ...]:
    if value is None:
        return ()
    items = value if isinstance(value, list) else re.split(r"[\s,;]+", str(value))
    tags = tuple(t for t in (str(i).strip() for i in items) if t)
    unknown = [t for t in tags if t not in CHALLENGE_TAGS]
    if unknown:
        raise bad("tags", value, f"holds unknown tags {unknown}; use {list(CHALLENGE_TAGS)}")
    return tags


#: Catalogue column -> the :class:`AnnotateConfig` field it sets, in the order they are checked.
_FIELDS = (("start", "start"), ("end", "end"), ("camera_height", "camera_height"), ("scale", "scale_factor"),
           ("license", "license"), ("attribution", "attribution"), ("mask", "mask"), ("name", "name"))


def _check_config(options: dict, base: AnnotateConfig, k: int, where: str, record: dict) -> None:
    """Build the config one column at a time, so the first refusal names its column."""
    given: dict = {}
    for column, field in _FIELDS:
        if field not in options:
            continue
        given[field] = options[field]
        try:
            AnnotateConfig.from_options(base, given)
        except InvalidInputError as exc:
            raise CatalogueRowError(f"{where}, column {column}: {exc}", row=k, column=column,
                                    value=record.get(column)) from exc


def _default_name(video: str, k: int) -> str:
    if is_synthetic_url(video):
        stem = video.split("://", 1)[1].split("?")[0] or f"video{k}"
    else:
        stem = Path(video.split("?")[0]).stem
    name = re.sub(r"[^a-z0-9._-]+", "-", stem.lower()).strip("-._")[:MAX_NAME].rstrip("-._")
    return name or f"video{k:03d}"
