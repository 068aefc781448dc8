"""Which clips of a release a built dataset folder holds a usable render of (read-only, no lock):
what ``orbit eval --data`` scores, and why the others are left out."""

from __future__ import annotations

from pathlib import Path

from orbit_dataset.dataset.layout import ConfigRecord, Manifest
from orbit_dataset.dataset.render_keys import RenderSettings, clip_key, entry_is_complete
from orbit_dataset.errors import OrbitFileNotFoundError

#: Why a clip has no local render (:func:`local_renders`).
NOT_BUILT, VIDEO_MISSING, STALE = "not_built", "video_missing_or_changed", "rendered_from_other_metadata"


def local_renders(data_dir, release, clips=None, *, release_fingerprint: str | None = None) -> dict[str, str | None]:
    """Which clips have a local render in a dataset folder written by ``orbit build``.

    A clip has one when the build's manifest (``DIR/.orbit/manifest.json``, config
    ``release.name``) lists it as verified, its video is still there with the recorded size and
    mtime, and it was rendered from this clip's metadata: its render key equals
    ``clip_key(release, clip)`` with default settings, or the folder's rows were written from
    this very release (same content fingerprint) and serve the clip.

    ``release_fingerprint``: ``release.fingerprint()`` if the caller has it (it takes a while on
    a large release).

    Returns:
        clip id -> None (rendered) or the reason it is not: :data:`NOT_BUILT`,
        :data:`VIDEO_MISSING`, :data:`STALE`; for ``clips`` (default: all of the release's).

    Raises:
        OrbitFileNotFoundError: ``data_dir`` does not exist. NotABuildError: it holds no manifest.
    """

    root = Path(data_dir)
    if not root.is_dir():
        raise OrbitFileNotFoundError(f"dataset folder {str(root)!r} does not exist; build it with `orbit build "
                                     f"{release.name} --out {root}`, or leave out --data to score every clip")
    cfg = Manifest.load(root, must_exist=True).configs.get(release.name) or ConfigRecord()
    entries = cfg.clips
    fingerprint = release_fingerprint or release.fingerprint()
    served = _served_ids(root, cfg) if cfg.release_fingerprint == fingerprint else set()
    settings, out = RenderSettings(), {}
    for clip in release.clips if clips is None else clips:
        entry = entries.get(clip.id)
        if not entry:
            out[clip.id] = NOT_BUILT
        elif not entry_is_complete(root, entry, entry.key):
            out[clip.id] = VIDEO_MISSING
        elif entry.key != clip_key(release, clip, settings) and clip.id not in served:
            out[clip.id] = STALE
        else:
            out[clip.id] = None
    return out


def _served_ids(root: Path, cfg: ConfigRecord) -> set[str]:
    files = sorted((root / cfg.data_dir).glob("*.parquet")) if cfg.data_dir else []
    if not files:
        return set()
    import pyarrow.parquet as pq  # lazy: heavy optional dependency

    # use_threads=False: small reads, and pyarrow's pool can abort the process at exit (apache/arrow#34314)
    return {c for f in files for c in pq.read_table(f, columns=["clip_id"], use_threads=False)
            .column("clip_id").to_pylist()}


# --------------------------------------------------------------------------- the report
