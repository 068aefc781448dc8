"""Source checks remembered in the cache (``verified/<path hash>.json``): a passed check runs once per file.

A record holds what the check was asked (the release's expectations, the times the clips need)
and the file's size and mtime when it passed; :func:`checked` reuses it while both match, and
:func:`changed_since_checked` tells a cache entry that changed since it passed (damaged, if it
now fails) from one never checked.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from orbit_builder.sources.check import SourceCheck, check_source
from orbit_builder.sources.options import FetchOptions
from orbit_dataset.files import atomic_write_text


def marker_path(path: Path, cache_dir: Path) -> Path:
    """Where the remembered check of the file ``path`` lives in ``cache_dir``."""
    key = hashlib.sha256(str(Path(path).resolve()).encode()).hexdigest()[:24]
    return Path(cache_dir) / "verified" / f"{key}.json"


def changed_since_checked(path: Path, cache_dir: Path) -> bool:
    """Whether ``path`` passed a check before (a record in ``verified/``) and has another size
    or mtime now: a damaged cache entry if it fails its check again."""
    try:
        saved = json.loads(marker_path(path, cache_dir).read_text())["expected"]
        st = Path(path).stat()
    except (OSError, ValueError, KeyError, TypeError):
        return False
    return (saved.get("size"), saved.get("mtime_ns")) != (st.st_size, st.st_mtime_ns)


def _expectations(source, path: Path, needed_until_s, options: FetchOptions) -> dict:
    st = path.stat()
    return {"url": source.url, "sha256": source.sha256, "times": list(source.fingerprint_times),
            "fingerprints": list(source.fingerprints), "width": source.width, "height": source.height,
            "fps": source.fps, "duration_s": source.duration_s, "needed_until_s": needed_until_s,
            "max_offset_frames": options.max_offset_frames, "size": st.st_size, "mtime_ns": st.st_mtime_ns}


def checked(source, path: Path, cache_dir: Path, needed, options: FetchOptions) -> SourceCheck:
    """:func:`~orbit_builder.sources.check.check_source` of ``path`` for ``source``, or the
    remembered result when the file and what is asked (``needed``: first and last source time
    the clips need) are the same as when it passed."""
    path = Path(path)
    needed_from_s, needed_until_s = needed
    expected = _expectations(source, path, list(needed), options)
    marker = marker_path(path, cache_dir)
    try:
        saved = json.loads(marker.read_text())
        if saved["expected"] == expected:
            check = SourceCheck.from_dict(saved["check"])
            if Path(check.path).is_file():
                return check
    except (OSError, ValueError, KeyError, TypeError):
        pass
    work = Path(cache_dir) / "converted"
    check = check_source(source, path, work_dir=work, needed_until_s=needed_until_s, needed_from_s=needed_from_s,
                         max_offset_frames=options.max_offset_frames)

    atomic_write_text(marker, json.dumps({"expected": expected, "check": check.to_dict()}))
    return check
