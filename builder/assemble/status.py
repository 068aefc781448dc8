"""``orbit status DIR``: what a dataset folder holds, what is missing and why (read-only, no lock).

For each config (release) built into ``DIR``: the clips with a verified local render
(the same rule ``orbit eval --data DIR`` uses: :func:`orbit_dataset.evaluation.report.local_renders`),
each source's availability record from the build (status ``ok`` or why it could not be
used, with the downloader's or server's error text), the clips missing with their reason
(a build was asked for them and did not build them), the clips no build was asked for
(``not_selected``: a partial build by choice, not missing; needs the selection the build
records in the manifest), and the :func:`~orbit_dataset.evaluation.scoring.clip_set_signature` of the clip subset evaluation
will report for the split — next to the signature of the full split, so a reader sees at
once whether a published number was computed on the whole benchmark.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

from orbit_builder.assemble.state import lock_holder
from orbit_dataset.dataset.layout import (
    ClipState,
    Manifest,
    SourceRecord,
    build_command,
    load_hint,
    stored_release,
    stored_releases_dir,
)
from orbit_dataset.dataset.renders import NOT_BUILT, VIDEO_MISSING, local_renders
from orbit_dataset.errors import BuildLockedError, NotABuildError, ReleaseLookupError
from orbit_dataset.evaluation.scoring import clip_set_signature
from orbit_dataset.messages import preview
from orbit_dataset.release.io import embedded_releases

#: Statuses ``orbit status`` gives a source the builds have no availability record of (they are
#: not build outcomes): none of its clips was asked for by a build of the folder, or some were but
#: no build has fetched it yet (an interrupted build; a folder built before selections were recorded).
NOT_SELECTED = "not-selected"
NOT_FETCHED = "not-fetched"
#: Why a built clip is missing: its video is gone, or it changed since its build (damaged).
VIDEO_GONE, DAMAGED = "video_missing", "video_damaged_since_build"


@dataclass
class SourceStatus:
    """One source of a config: its availability ``status`` and ``error`` (the build's record;
    without one "ok" when all its clips are built, else :data:`NOT_SELECTED` or :data:`NOT_FETCHED`),
    how many of its clips are in the split and how many are built."""

    source_id: str
    url: str
    status: str
    error: str | None
    clips: int
    built: int
    record: SourceRecord | None = None


@dataclass
class ConfigStatus:
    """One config: ``built`` / ``missing`` clip ids of ``split`` (missing: id -> reason; clips a
    build was asked for and did not build), ``not_selected``: clips no build of the folder was
    asked for (a partial build by choice: not missing), the signatures of the built subset (what
    ``orbit eval --data`` reports) and of the whole split; ``building``: the pid of a build running
    on the folder now (the counts may be changing); ``root``: the folder, absolute."""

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
    not_selected: list[str] = field(default_factory=list)
    root: str = ""

    @property
    def complete(self) -> bool:
        return not self.missing


def config_status(root, config: str, split: str | None = "test") -> ConfigStatus:
    """The :class:`ConfigStatus` of ``config`` in the dataset folder ``root``.

    Raises:
        NotABuildError: ``root`` is no build folder, or holds no build of ``config`` although
            ``config`` is a release (the message gives the build command).
        ReleaseLookupError: ``root`` holds no build of ``config`` and ``config`` names no release
            either (a typo; the message lists what the folder holds).
        BuildLockedError: the first build of ``config`` (or of the folder) is running and has
            recorded nothing yet (the message names its pid).
    """


    root = Path(root)
    holder = lock_holder(root)
    cfg = _manifest(root, holder).configs.get(config)
    if cfg is None:
        raise _no_such_config(root, config, holder)
    if not (stored_releases_dir(root) / config).is_dir() and holder:
        raise _first_build(root, holder, f"the first build of release {config!r}")
    release = stored_release(root, config)
    clips = [c for c in release.clips if split is None or c.split == split]
    renders = local_renders(root, release, clips)
    records = cfg.sources
    asked = set(cfg.selected) if cfg.selected is not None else None  # None: an older build
    missing: dict[str, str] = {}
    not_selected: list[str] = []
    for clip in clips:
        reason = renders[clip.id]
        if reason is None:
            continue
        if reason == NOT_BUILT and asked is not None and clip.id not in asked:
            not_selected.append(clip.id)
            continue
        rec = records.get(clip.source_id)
        failure = cfg.failures.get(clip.id)
        if reason == NOT_BUILT and rec and not rec.ok:
            reason = f"source {clip.source_id} {rec.status}"
        elif reason == NOT_BUILT and failure is not None:  # what the last build that tried it found
            reason = failure.status + (f" ({failure.signal})" if failure.signal else "")
        elif reason == VIDEO_MISSING:  # which of the two: gone, or changed since its build
            reason = VIDEO_GONE if cfg.clips[clip.id].state(root) == ClipState.MISSING else DAMAGED
        missing[clip.id] = reason
    built = [c.id for c in clips if renders[c.id] is None]
    sources = []
    for sid, src in release.sources.items():
        mine = [c for c in clips if c.source_id == sid]
        if not mine:
            continue
        rec = records.get(sid)
        n_built = sum(renders[c.id] is None for c in mine)
        if rec is not None:
            status, error, record = rec.status, rec.error, rec
        else:  # no availability record: no build of this folder has fetched it
            status = ("ok" if n_built == len(mine) else
                      NOT_SELECTED if asked is not None and not any(c.id in asked for c in mine) else NOT_FETCHED)
            error, record = None, SourceRecord(status)
        sources.append(SourceStatus(sid, src.url, status, error, len(mine), n_built, record))
    return ConfigStatus(config, str(release.version), release.fingerprint(), split, len(clips), built, missing,
                        sources, clip_set_signature(built), clip_set_signature(c.id for c in clips),
                        cfg.origin, holder, not_selected, str(root.resolve()))


def folder_status(root, configs: list[str] | None = None, split: str | None = "test") -> list[ConfigStatus]:
    """:func:`config_status` of every config in ``root`` (or of ``configs``); raises as it does."""

    holder = lock_holder(root)
    names = configs or sorted(_manifest(root, holder).configs)
    if not names:
        if holder:
            raise _first_build(Path(root), holder, "its first build")
        raise NotABuildError(f"{root} has a manifest but no config has been built yet; build one with "
                             f"`orbit build RELEASE --out {root}` (RELEASE: mini, a release folder or hf://…)")
    return [config_status(root, name, split) for name in names]


def _manifest(root: Path, holder: str | None):
    """The folder's manifest; a folder whose first build is running (lock held, nothing recorded
    yet) is reported as such, not as "not an ORBIT dataset folder"."""

    try:
        return Manifest.load(root, must_exist=True)
    except NotABuildError:
        if holder and Path(root).is_dir():
            raise _first_build(Path(root), holder, "its first build") from None
        raise


def _first_build(root: Path, holder: str, what: str):
    return BuildLockedError(f"{root}: {what} is running now (pid {holder}) and has recorded no clip yet; run "
                            f"`orbit status {root}` again in a moment (the build records each source as it "
                            "finishes), or wait for it to end")


def _no_such_config(root: Path, config: str, holder: str | None):
    """The error for a config the folder holds no build of: a release (suggest building it) or a typo."""


    held = sorted(Manifest.load(root).configs)
    has = f"it holds {preview(held)}" if held else "it holds no build yet"
    if config in embedded_releases() or (Path(config) / "release.json").is_file():
        running = f"; a build (pid {holder}) is running on it now" if holder else ""
        return NotABuildError(f"{root} holds no build of release {config!r} ({has}{running}); build it with "
                              f"`{build_command(root, config)}`")
    return ReleaseLookupError(f"{root} holds no release {config!r} ({has}), and {config!r} is no embedded "
                              "release or release folder either; name a release the folder holds with --config")


def status_dict(st: ConfigStatus) -> dict:
    """JSON-able form of a :class:`ConfigStatus`."""
    d = asdict(st)
    for src, out in zip(st.sources, d["sources"]):
        out["record"] = src.record.to_json() if src.record is not None else {}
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
    if st.not_selected:
        n = len(st.not_selected)
        lines.append(f"  {n} clip{'s' * (n != 1)} of {split} not selected: no build of this folder asked for "
                     f"{'them' if n != 1 else 'it'} (not missing; `{build_command(st.root, st.config)}` adds "
                     f"{'them' if n != 1 else 'it'})")
    whole = len(st.built) == st.total
    subset = "the full set" if whole else f"a subset of {len(st.built)} clip{'s' * (len(st.built) != 1)}"
    lines.append(f"  orbit eval --data will report {subset}: clip-set signature {st.signature}")
    if not whole:
        lines.append(f"  (all of {split} has signature {st.full_signature})")
    if st.built:
        lines.append(f"  load: {load_hint(st.root, st.config, st.split)}")
    width = max((len(s.source_id) for s in st.sources), default=6)
    lines.append("  sources:")
    for s in st.sources:
        extra = ""
        r = s.record or SourceRecord(s.status)
        if s.status == "ok" and r.get("width"):
            extra = f"  {r.get('provider')}, {r.get('width')}x{r.get('height')} @ {r.get('fps'):g} fps"
            if r.get("projection") not in (None, "equirectangular"):
                extra += f", converted from {r.get('projection')}"
            if r.get("time_offset_s"):
                extra += f", time offset {r.get('time_offset_s'):+.3f} s corrected"
            kept = r.get("provider") in ("http", "yt-dlp", "hub") and not r.get("deleted")
            if r.get("file") and (r.get("provider") in ("source-dir", "local") or kept):
                extra += f", {'kept at' if kept else 'from'} {r.get('file')}"
        elif s.error:
            extra = "  " + s.error.splitlines()[0]
        elif s.status == NOT_SELECTED:
            extra = "  none of its clips was asked for by a build of this folder"
        elif s.status == NOT_FETCHED and st.building:
            extra = "  not fetched yet (the build running now has not reached it)"
        elif s.status == NOT_FETCHED:
            extra = "  no build of this folder has fetched it (an interrupted build, or clips not asked for)"
        lines.append(f"    {s.source_id:<{width}}  {s.status:<18} {s.built}/{s.clips} clips{extra}")
    if st.missing:
        lines.append(f"  missing clips ({len(st.missing)}):")
        lines += [f"    {cid}: {why}" for cid, why in sorted(st.missing.items())]
    return "\n".join(lines)


__all__ = ["NOT_FETCHED", "NOT_SELECTED", "ConfigStatus", "SourceStatus", "config_status", "folder_status",
           "format_status", "status_dict", "NotABuildError"]
