"""The steps of a build around the rendering: :func:`plan` (pure: what to do), and recording (what was done).

:func:`plan` reads the folder's manifest and the clips' videos and decides, per selected clip,
whether it is complete (skipped), needs only its image folder, or must be rendered; it writes
nothing. :func:`record_plan` then applies to the manifest what the plan found out (the
selection, mtimes refreshed after a copy, records that no longer hold), and
:func:`record_group` records what a source group built. The runner
(:mod:`orbit_builder.assemble.runner`) executes the plan between them; it is the only writer.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orbit_builder.render.group import video_rel
from orbit_builder.render.outcome import GroupOutcome
from orbit_dataset.dataset.layout import ClipRecord, ClipState, FailureRecord, Manifest, SourceRecord, file_stat
from orbit_dataset.dataset.render_keys import RenderSettings, clip_key


@dataclass
class BuildPlan:
    """What a build of the ``selected`` clips of a release into a folder will do.

    Attributes:
        skipped: ids of clips complete and verified before (nothing to do).
        todo: source id -> the clips to render from it.
        frames_only: source id -> clips built before that need only their image folder.
        moved: clip id -> its video's mtime now, for videos with other mtimes but the recorded bytes
            (a copied folder): complete; the record's mtime is refreshed.
        damaged: ids of clips whose video changed since its build (rendered again).
        dropped: ids of records that no longer hold (the clip is rendered again).
        selection: the clips builds of this folder were asked for, this build's included.
    """

    release: object
    selected: list
    skipped: list[str] = field(default_factory=list)
    todo: dict[str, list] = field(default_factory=dict)
    frames_only: dict[str, list] = field(default_factory=dict)
    moved: dict[str, int] = field(default_factory=dict)
    damaged: list[str] = field(default_factory=list)
    dropped: list[str] = field(default_factory=list)
    selection: list[str] = field(default_factory=list)

    @property
    def n_work(self) -> int:
        return sum(map(len, self.todo.values())) + sum(map(len, self.frames_only.values()))

    def sources(self) -> list[str]:
        """The sources with work, the largest first (they start first)."""
        return sorted(set(self.todo) | set(self.frames_only), key=lambda k: -_cost(self.release, k, self.todo.get(k, [])))


def plan(release, selection, folder, *, settings: RenderSettings | None = None, want_frames: bool = False,
         prune: bool = False, manifest: Manifest | None = None) -> BuildPlan:
    """What building the clips ``selection`` of ``release`` into ``folder`` has to do (reads, never writes).

    ``manifest``: the folder's manifest if the caller has loaded it (it is not changed).
    """
    settings = settings or RenderSettings()
    root = Path(folder)
    cfg = (manifest or Manifest.load(root)).configs.get(release.name)
    records = cfg.clips if cfg else {}
    asked_before = cfg.selected if cfg else None
    # Every clip a build of this folder was asked for (orbit status tells "not selected" from
    # "missing"); an older manifest without the list: the clips it has built were asked for.
    asked = {c.id for c in selection} | (set() if prune else set(records if asked_before is None else asked_before))
    out = BuildPlan(release, list(selection), selection=sorted(asked))
    for clip in selection:
        rec = records.get(clip.id)
        state = rec.state(root) if rec is not None and rec.key == clip_key(release, clip, settings) else None
        if state in (ClipState.COMPLETE, ClipState.MOVED):
            if state == ClipState.MOVED:
                out.moved[clip.id] = file_stat(root / rec.video)[1]
            if not want_frames or rec.has_frames(root):
                out.skipped.append(clip.id)
            else:
                out.frames_only.setdefault(clip.source_id, []).append(clip)
            continue
        if state == ClipState.DAMAGED:
            out.damaged.append(clip.id)
        if rec is not None:
            out.dropped.append(clip.id)
        out.todo.setdefault(clip.source_id, []).append(clip)
    return out


def record_plan(manifest: Manifest, build_plan: BuildPlan) -> bool:
    """Apply to ``manifest`` what ``build_plan`` found (selection, refreshed mtimes, dropped
    records); returns whether anything changed (then save it)."""
    cfg = manifest.config(build_plan.release.name)
    before = copy.deepcopy(cfg)
    cfg.selected = list(build_plan.selection)
    for cid, mtime in build_plan.moved.items():
        cfg.clips[cid].video_mtime_ns = mtime
    for cid in build_plan.dropped:
        cfg.clips.pop(cid, None)
    return cfg != before


def record_group(manifest: Manifest, release, settings: RenderSettings, group: GroupOutcome, *, n_selected: int,
                 checked: str) -> None:
    """Record in ``manifest`` a source group's verified clips and its source's availability
    (``n_selected``: the selected clips of that source; ``checked``: when)."""
    cfg = manifest.config(release.name)
    if group.source:
        rec = SourceRecord.from_json(group.source)
        rec.url, rec.checked, rec.clips_selected = release.sources[group.source_id].url, checked, n_selected
        cfg.sources[group.source_id] = rec
    for o in group.outcomes:
        if not o.status.ok:
            c = o.cause
            cfg.failures[o.clip_id] = FailureRecord(
                str(o.status), *(() if c is None else (c.stage, c.error_type, c.message, c.exit_code, c.signal,
                                                       None if c.source_status is None else str(c.source_status))),
                checked=checked)
            continue
        cfg.failures.pop(o.clip_id, None)
        check = o.check
        cfg.clips[o.clip_id] = ClipRecord(
            key=clip_key(release, release.clip(o.clip_id), settings), video=video_rel(release.name, o.clip_id),
            video_size=o.video_size, video_mtime_ns=o.video_mtime_ns, video_sha256=o.video_sha256,
            n_frames=check.n_frames, frames_dir=o.frames_dir, match_fraction=check.match_fraction,
            max_distance=check.max_distance)


def _cost(release, source_id: str, clips: list) -> float:
    """Rough work of a source group (pixels decoded + rendered), to start the largest first."""
    s = release.sources[source_id]
    n_src = len(np.unique(np.concatenate([c.source_times for c in clips]))) if clips else 0
    return n_src * s.width * s.height + sum(c.n_frames * c.width * c.height * 8 for c in clips)
