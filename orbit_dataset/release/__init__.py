"""Releases: the metadata the package distributes instead of videos (sources, clips,
ground truth, rotation seeds, render parameters), its schema, validation and files.
"""


from orbit_dataset.release.io import (
    EMBEDDED_RELEASES_DIR,
    embedded_releases,
    format_summary,
    load_release,
    release_summary,
    write_release,
)
from orbit_dataset.release.model import Clip, Release, Source
from orbit_dataset.release.schema import CHALLENGE_TAGS, SCHEMA_VERSION, SUPPORTED_SCHEMA_VERSIONS

__all__ = [
    "CHALLENGE_TAGS", "Clip", "EMBEDDED_RELEASES_DIR", "Release", "SCHEMA_VERSION",
    "SUPPORTED_SCHEMA_VERSIONS", "Source", "embedded_releases", "format_summary", "load_release",
    "release_summary", "write_release"
]
