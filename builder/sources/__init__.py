"""Sources: get the 360° video a release names into a local file (HTTP(S), yt-dlp, the
Hub, ``synthetic://``, ``--source-dir``), keep it in the cache, and prove it is the right
one (checksum, projection, rate, fingerprints, time offset, EAC conversion).
"""


from orbit_builder.sources.check import SourceCheck, check_source
from orbit_builder.sources.fetch import FetchedSource, FetchOptions, fetch_source

__all__ = [
    "FetchOptions", "FetchedSource", "SourceCheck", "check_source", "fetch_source"
]
