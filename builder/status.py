"""``orbit status DIR``: what a dataset folder holds, what is missing and why (read-only, no lock).

For each config (release) built into ``DIR``: the clips with a verified local render
(the same rule ``orbit eval --data DIR`` uses: :func:`orbit_dataset.report.local_renders`),
each source's availability record from the build (status ``ok`` or why it could not be
used, with the downloader's or server's error text), the clips missing with their reason,
and the :func:`~orbit_dataset.evaluation.clip_set_signature` of the clip subset evaluation
will report for the split — next to the signature of the full split, so a reader sees at
once whether a published number was computed on the whole benchmark.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

from orbit_dataset.errors import NotABuildError


@dataclass
class SourceStatus:
    """One source of a config: its availability ``status`` and ``error`` (the build's record;
    without one "ok" when all its clips are built, else "not-fetched"), how many of its clips
    are in the split and how many are built."""

    source_id: str
    url: str
    status: str
    error: str | None
    clips: int
    built: int
    record: dict = field(default_factory=dict)


@dataclass
class ConfigStatus:
    """One config: ``built`` / ``missing`` clip ids of ``split`` (missing: id -> reason), the
    signatures of the built subset (what ``orbit eval --data`` reports) and of the whole split;
    ``building``: the pid of a build running on the folder now (the counts may be changing)."""

    config: str
    release_version: str
    release_fingerprint: str
    split: str | None
    total: int
    built: list[str]
    missing: dict[str, str]
    sources: list[SourceStatus]
    signature: str
    full_signature: str
    origin: dict | None = None
    building: str | None = None

    @property
    def complete(self) -> bool:
        return not self.missing


def config_status(root, config: str, split: str | None = "test") -> ConfigStatus:
    """The :class:`ConfigStatus` of ``config`` in the dataset folder ``root``.

    Raises:
        NotABuildError: ``root`` is no build folder, or holds no copy of ``config``.
    """
    from orbit_dataset.evaluation import clip_set_signature
    from orbit_dataset.report import NOT_BUILT, local_renders

    from .build import stored_release
    from .state import Manifest, lock_holder

    root = Path(root)
    cfg = Manifest.load(root, must_exist=True).data["configs"].get(config)
    if cfg is None:
        raise NotABuildError(f"{root} holds no build of release {config!r}; build it with `orbit build {config} "
                             f"--out {root}`")
    release = stored_release(root, config)
    clips = [c for c in release.clips if split is None or c.split == split]
    renders = local_renders(root, release, clips)
    records = cfg.get("sources", {})
    missing: dict[str, str] = {}
    for clip in clips:
        reason = renders[clip.id]
        if reason is None:
            continue
        rec = records.get(clip.source_id)
        if reason == NOT_BUILT and rec and rec.get("status") != "ok":
            reason = f"source {clip.source_id} {rec['status']}"
        missing[clip.id] = reason
    built = [c.id for c in clips if renders[c.id] is None]
    sources = []
    for sid, src in release.sources.items():
        mine = [c for c in clips if c.source_id == sid]
        if not mine:
            continue
        rec = records.get(sid, {})
        n_built = sum(renders[c.id] is None for c in mine)
        status = rec.get("status") or ("ok" if n_built == len(mine) else "not-fetched")  # no record: older build
        sources.append(SourceStatus(sid, src.url, status, rec.get("error"), len(mine), n_built, rec))
    return ConfigStatus(config, str(release.version), release.fingerprint(), split, len(clips), built, missing,
                        sources, clip_set_signature(built), clip_set_signature(c.id for c in clips),
                        cfg.get("origin"), lock_holder(root))


def folder_status(root, configs: list[str] | None = None, split: str | None = "test") -> list[ConfigStatus]:
    """:func:`config_status` of every config in ``root`` (or of ``configs``)."""
    from .state import Manifest

    names = configs or sorted(Manifest.load(root, must_exist=True).data["configs"])
    if not names:
        raise NotABuildError(f"{root} has a manifest but no config has been built yet")
    return [config_status(root, name, split) for name in names]


def status_dict(st: ConfigStatus) -> dict:
    """JSON-able form of a :class:`ConfigStatus`."""
    d = asdict(st)
    d["complete"] = st.complete
    return d


def format_status(st: ConfigStatus) -> str:
    """Human-readable lines for ``orbit status``."""
    split = f"split {st.split}" if st.split else "all splits"
    lines = [f"{st.config} (release v{st.release_version}, {st.release_fingerprint[:12]}): "
             f"{len(st.built)} of {st.total} clips of {split} built"]
    if st.building:
        lines.append(f"  a build (pid {st.building}) is running on this folder now: these counts may change")
    if st.origin:
        o = st.origin
        pin = "" if o.get("pinned", True) else f" (not pinned: rebuild exactly this with {o.get('pinned_url')})"
        lines.append(f"  release from {o.get('ref')}" + (f" at commit {o['commit']}" if o.get("commit") else "") + pin)
    subset = "the full set" if st.complete else f"a subset of {len(st.built)} clip{'s' * (len(st.built) != 1)}"
    lines.append(f"  orbit eval --data will report {subset}: clip-set signature {st.signature}")
    if not st.complete:
        lines.append(f"  (all of {split} has signature {st.full_signature})")
    width = max((len(s.source_id) for s in st.sources), default=6)
    lines.append("  sources:")
    for s in st.sources:
        extra = ""
        r = s.record
        if s.status == "ok" and r.get("width"):
            extra = f"  {r.get('provider')}, {r['width']}x{r['height']} @ {r['fps']:g} fps"
            if r.get("projection") not in (None, "equirectangular"):
                extra += f", converted from {r['projection']}"
            if r.get("time_offset_s"):
                extra += f", time offset {r['time_offset_s']:+.3f} s corrected"
            kept = r.get("provider") in ("http", "yt-dlp", "hub") and not r.get("deleted")
            if r.get("file") and (r.get("provider") in ("source-dir", "local") or kept):
                extra += f", {'kept at' if kept else 'from'} {r['file']}"
        elif s.error:
            extra = "  " + s.error.splitlines()[0]
        lines.append(f"    {s.source_id:<{width}}  {s.status:<18} {s.built}/{s.clips} clips{extra}")
    if st.missing:
        lines.append(f"  missing clips ({len(st.missing)}):")
        lines += [f"    {cid}: {why}" for cid, why in sorted(st.missing.items())]
    return "\n".join(lines)


__all__ = ["ConfigStatus", "SourceStatus", "config_status", "folder_status", "format_status", "status_dict",
           "NotABuildError"]
