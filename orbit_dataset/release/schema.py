"""The release schema: versions, vocabularies, id and URL rules, and the parquet column layout.

A *release* is what the package distributes instead of videos (see
``docs/release-format.md`` for every field). This module holds the constants and
small pure helpers shared by :mod:`orbit_dataset.release` (dataclasses, load,
write) and :mod:`orbit_dataset.release.validate` (the rules). It imports
neither PyAV nor pyarrow.

Conventions: :mod:`orbit_dataset.conventions` (poses ``world_from_rig`` 4x4 in
metres, times in seconds on the source timeline, angles in degrees).
"""

from __future__ import annotations

import re
from urllib.parse import parse_qs, urlsplit

from orbit_dataset.synthetic.spec import parse_synthetic_url

#: Version of the release layout this module describes. Bump it on any change a
#: reader of the previous version would misread; additive columns keep it.
SCHEMA_VERSION = 1
#: Schema versions this installation reads.
SUPPORTED_SCHEMA_VERSIONS = (1,)

#: The core challenge vocabulary (paper Sec. 3.4). A release may extend it
#: (``tag_vocabulary``); clips may use only tags of their release's vocabulary.
CHALLENGE_TAGS = ("speed", "crowd", "ego", "fluid", "light", "texture")
#: What each core tag means (written into SUMMARY.md and the docs).
CHALLENGE_DESCRIPTIONS = {
    "speed": "high camera speed (vehicles, skiing, paragliding)",
    "crowd": "crowded scene: moving people occlude much of the view",
    "ego": "egocentric: an object moves rigidly with the camera (car, boat)",
    "fluid": "fluid texture: large bodies of moving water",
    "light": "dark, low-contrast scene (night, caves)",
    "texture": "low texture in static regions (snow, desert, sky, bare walls)",
}

#: Projections a source may declare: the whole sphere, equirectangular, stored at any W x H
#: (:data:`orbit_dataset.conventions.EQUIRECTANGULAR`).
PROJECTIONS = ("equirectangular",)
#: The benchmark's split; others are allowed (any safe id).
DEFAULT_SPLIT = "test"
ORIENTATIONS = ("landscape", "portrait")

#: Safe ids: lower-case letters, digits, '_', '.', '-', starting with a letter or
#: digit, at most 64 characters, never '..' (so every id is a safe file name on
#: every OS).
ID_PATTERN = r"^[a-z0-9][a-z0-9_.-]{0,63}$"
ID_RE = re.compile(ID_PATTERN)
#: Device names Windows refuses as file names (with or without an extension).
_RESERVED = {"con", "prn", "aux", "nul", *(f"com{i}" for i in range(10)), *(f"lpt{i}" for i in range(10))}
#: Tag names: a lower-case letter, then letters, digits, '_' or '-' (at most 32).
TAG_PATTERN = r"^[a-z][a-z0-9_-]{0,31}$"
TAG_RE = re.compile(TAG_PATTERN)
#: Release versions: e.g. "1.0.0", "2025.06", "1.0.0-rc1".
VERSION_RE = re.compile(r"^[0-9A-Za-z][0-9A-Za-z.+-]{0,31}$")
#: Trajectory hashes (orbit_dataset.views.sampler.trajectory_hash) and file digests.
SHA256_RE = re.compile(r"^[0-9a-f]{64}$")

#: URL kinds a source may use (``url_kind`` maps a URL to one of them).
URL_KINDS = ("https", "youtube", "hf", "file", "synthetic")
#: Hosts plain ``http://`` URLs may name (a local mirror, the tests' servers); they count as kind "https".
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
_YOUTUBE_HOSTS = {"www.youtube.com", "youtube.com", "m.youtube.com", "youtu.be"}
_YOUTUBE_ID_RE = re.compile(r"^[A-Za-z0-9_-]{11}$")


def id_problem(value) -> str | None:
    """Why ``value`` is not a safe id (None if it is one). See :data:`ID_PATTERN`."""
    if not isinstance(value, str):
        return f"must be a string, not {type(value).__name__}"
    if not ID_RE.match(value):
        return (f"must match {ID_PATTERN} (lower-case letters, digits, '_', '.', '-'; starting with a letter or "
                "digit; at most 64 characters; no '/', '\\' or spaces)")
    if ".." in value:
        return "must not contain '..'"
    if value.split(".")[0] in _RESERVED:
        return "is a device name Windows cannot use as a file name"
    if value.endswith("."):
        return "must not end with '.' (Windows drops it)"
    return None


def suggest_id(value: str) -> str:
    """A safe id close to ``value`` (lower-cased, other characters replaced by '-')."""
    text = re.sub(r"[^a-z0-9_.-]+", "-", str(value).lower()).strip("-._")
    text = re.sub(r"\.{2,}", ".", text)[:64].rstrip(".") or "id"
    return text if ID_RE.match(text) else f"x{text}"[:64]


def url_kind(url: str) -> str:
    """The kind of a source URL: one of :data:`URL_KINDS`.

    * ``synthetic://<name>?...``: the built-in synthetic world
      (:func:`orbit_dataset.synthetic.parse_synthetic_url`);
    * ``youtube://<11-character id>`` or ``https://www.youtube.com/watch?v=<id>`` /
      ``https://youtu.be/<id>``: a YouTube video (downloaded with yt-dlp);
    * ``hf://<repo id>/<path>`` (optionally ``hf://datasets/...``): a file on the Hugging Face Hub;
    * ``file://<path>``: a local file (absolute, or relative to the release folder);
    * ``https://<host>/<path>``: any other download (a video file, or a page yt-dlp knows);
      plain ``http://`` only from :data:`LOOPBACK_HOSTS` (a local mirror), also kind "https".

    Raises:
        ValueError: the scheme is none of these, or the URL is malformed (the
            message says why; :mod:`orbit_dataset.release.validate` wraps it in
            :class:`~orbit_dataset.errors.SourceURLError`).
    """
    if not isinstance(url, str) or not url or url != url.strip() or any(c.isspace() for c in url):
        raise ValueError("must be a non-empty string without whitespace")
    scheme, sep, rest = url.partition("://")
    if not sep:
        raise ValueError(f"has no scheme; use one of {', '.join(k + '://' for k in URL_KINDS)}")
    scheme = scheme.lower()
    if scheme == "synthetic":
        parse_synthetic_url(url)
        return "synthetic"
    if scheme == "youtube":
        if not _YOUTUBE_ID_RE.match(rest):
            raise ValueError("youtube:// must be followed by an 11-character video id")
        return "youtube"
    if scheme == "hf":
        if rest.count("/") < 2 or "" in rest.split("/"):
            raise ValueError("hf:// must name <owner>/<repo>/<path> (optionally datasets/<owner>/<repo>/<path>)")
        return "hf"
    if scheme == "file":
        if not rest:
            raise ValueError("file:// must be followed by a path")
        return "file"
    if scheme == "https":
        parts = urlsplit(url)
        if not parts.hostname:
            raise ValueError("https URL has no host")
        host = parts.hostname.lower()
        if host in _YOUTUBE_HOSTS:
            video = parts.path.lstrip("/") if host == "youtu.be" else (parse_qs(parts.query).get("v") or [""])[0]
            if not _YOUTUBE_ID_RE.match(video):
                raise ValueError("YouTube URLs must be https://www.youtube.com/watch?v=<11-character id> "
                                 "or https://youtu.be/<id>")
            return "youtube"
        if not parts.path or parts.path == "/":
            raise ValueError("https URL names no file")
        return "https"
    if scheme == "http":
        parts = urlsplit(url)
        if (parts.hostname or "").lower() not in LOOPBACK_HOSTS:
            raise ValueError("plain http is accepted only from loopback hosts (a local mirror); use the https:// URL")
        if not parts.path or parts.path == "/":
            raise ValueError("http URL names no file")
        return "https"
    raise ValueError(f"scheme {scheme!r} is not supported; use one of {', '.join(k + '://' for k in URL_KINDS)}")


def orientation_of(width: int, height: int) -> str:
    """"portrait" when ``height > width``, else "landscape"."""
    return "portrait" if height > width else "landscape"


# ------------------------------------------------------------------ file layout
RELEASE_JSON = "release.json"
SOURCES_FILE = "sources.parquet"
CLIPS_FILE = "clips.parquet"
SUMMARY_FILE = "SUMMARY.md"
#: Value of release.json's "format" key.
FORMAT_NAME = "orbit-release"

#: Keys of release.json: name -> (required, JSON type names accepted).
RELEASE_KEYS = {
    "format": (True, ("str",)),
    "schema_version": (True, ("int",)),
    "name": (True, ("str",)),
    "version": (True, ("str",)),
    "description": (True, ("str",)),
    "citation": (True, ("str",)),
    "tag_vocabulary": (True, ("list",)),
    "content_fingerprint": (True, ("str",)),
    "provenance": (False, ("dict",)),
    "files": (False, ("dict",)),
    "counts": (False, ("dict",)),
}

#: sources.parquet columns, in order: name -> arrow type (as ``str(pa type)``), description.
SOURCE_COLUMNS = {
    "id": ("string", "source id, safe as a file name"),
    "url": ("string", "where to get the 360° video (https, youtube, hf, file, synthetic)"),
    "license": ("string", "licence of the source video (SPDX id or text)"),
    "attribution": ("string", "credit line to show with renders of it"),
    "projection": ("string", "expected projection: equirectangular"),
    "width": ("int32", "expected stored frame width, pixels (longitude spans it)"),
    "height": ("int32", "expected stored frame height, pixels (latitude spans it; any ratio, 2:1 or not)"),
    "fps": ("double", "expected frame rate, frames per second"),
    "duration_s": ("double", "expected duration, seconds"),
    "fingerprint_times": ("list<double>", "source times (s) of the fingerprinted frames, increasing"),
    "fingerprints": ("list<string>", "frame_fingerprint of the decoded RGB source frame at each time"),
    "sha256": ("string", "SHA-256 of the expected file, or null (re-encoded downloads differ)"),
    "size_bytes": ("int64", "byte size of the authored file, or null; optional column (older releases lack it)"),
}
#: sources.parquet columns that may be absent (releases written before them) and hold nulls.
OPTIONAL_SOURCE_COLUMNS = ("size_bytes",)

#: clips.parquet columns, in order: name -> arrow type, description.
CLIP_COLUMNS = {
    "id": ("string", "clip id, safe as a file name"),
    "source_id": ("string", "id of the source it is cut from"),
    "split": ("string", "split (the benchmark is 'test')"),
    "source_start_s": ("double", "source time of the first frame, seconds"),
    "source_end_s": ("double", "source time of the last frame, seconds"),
    "n_frames": ("int32", "number of frames N"),
    "fps": ("double", "output frame rate; clip frame i is at i / fps"),
    "source_times": ("list<double>", "N source times (s), strictly increasing: frames match by time"),
    "world_from_rig": ("list<double>",
                       "12 N floats: the top 3 rows of each 4x4 world_from_rig, row-major, metres"),
    "scale_factor": ("double", "SfM-to-metric factor already applied to the translations (1 for synthetic)"),
    "rotation_seed": ("uint64", "rotation seed of the view trajectory"),
    "sampler_version": ("int32", "orbit_dataset.views.sampler.SAMPLER_VERSION that draws it"),
    "mode": ("string", "rotation mode (original, cinematic, scan, waypoints, roll, orbit)"),
    "noise_level": ("string", "handheld noise level (none, medium, large)"),
    "hfov_deg": ("double", "horizontal field of view, degrees"),
    "frame_format": ("string", "16:9-landscape, 16:9-portrait, 4:3-landscape or 4:3-portrait"),
    "width": ("int32", "output width, pixels"),
    "height": ("int32", "output height, pixels"),
    "orientation": ("string", "landscape or portrait"),
    "base_face": ("string", "cube face of the first view (where cross-validation failed, else front)"),
    "rotation_spec": ("string", "JSON of ClipSpec.to_dict(): every resolved parameter"),
    "trajectory_hash": ("string", "trajectory_hash of the synthesized rig_from_view rotations"),
    "tags": ("list<string>", "challenge tags, from the release's tag vocabulary"),
    "frame_fingerprints": ("list<string>", "frame_fingerprint of each rendered RGB frame (N)"),
}
