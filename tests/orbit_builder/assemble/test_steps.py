"""The build's plan (pure) and its typed manifest records, on a folder whose manifest was written by
the code before the records existed (tests/orbit_builder/assemble/samples/: written by commit 4728484)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from orbit_builder.assemble.runner import build
from orbit_builder.assemble.status import config_status
from orbit_builder.assemble.steps import plan, record_plan
from orbit_builder.assemble.verify import verify_folder
from orbit_dataset.dataset.layout import ClipRecord, ClipState, Manifest, SourceRecord
from tests.support.tiny_release import tiny

SAMPLE = Path(__file__).parent / "samples" / "manifest_4728484_tiny.json"


@pytest.fixture(scope="module")
def old_folder(tmp_path_factory):
    """A folder whose videos were rendered by this code and whose manifest is the one today's main
    wrote for the same release (the render is deterministic, so the recorded bytes must match)."""
    rel, work = tiny()
    out = tmp_path_factory.mktemp("old") / "orbit"
    assert build(rel, out, cache_dir=work / "cache").ok
    shutil.copy(SAMPLE, out / ".orbit" / "manifest.json")
    return rel, work, out


def snapshot(folder: Path) -> dict:
    return {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in folder.rglob("*") if p.is_file() and p.name != ".lock"}


def test_an_old_manifest_reads_into_typed_records_and_writes_back_the_same_json(old_folder):
    _, _, out = old_folder
    m = Manifest.load(out)
    cfg = m.config("tiny")
    assert all(isinstance(r, ClipRecord) for r in cfg.clips.values()) and len(cfg.clips) == 4
    assert all(isinstance(r, SourceRecord) and r.ok for r in cfg.sources.values())
    assert cfg.sources["street-a"].get("width") == 256 and cfg.sources["street-a"].clips_selected == 3
    assert cfg.selected == ["a-crowd", "a-light", "a-plain", "b-fluid"]
    assert m.to_json() == json.loads(SAMPLE.read_text())  # nothing lost, nothing renamed


def test_plan_reads_and_never_writes(old_folder):
    rel, _, out = old_folder
    before = snapshot(out)
    work = plan(rel, rel.clips, out)
    assert snapshot(out) == before
    # the videos have new mtimes but the bytes today's main recorded: complete, mtimes to refresh
    assert sorted(work.skipped) == sorted(c.id for c in rel.clips) and work.todo == {} and work.damaged == []
    assert sorted(work.moved) == sorted(work.skipped)
    assert {c.id: Manifest.load(out).config("tiny").clips[c.id].state(out) for c in rel.clips} == {
        c.id: ClipState.MOVED for c in rel.clips}


def test_a_build_on_an_old_folder_keeps_every_clip_and_its_fingerprint(old_folder):
    rel, work, out = old_folder
    old_fp = json.loads(SAMPLE.read_text())["configs"]["tiny"]["render_fingerprint"]
    report = build(rel, out, cache_dir=work / "cache")
    assert report.ok and len(report.skipped) == 4 and report.render_fingerprint == old_fp
    assert config_status(out, "tiny").complete and all(v.ok for v in verify_folder(out, decode=False))
    m = Manifest.load(out)
    assert all(r.state(out) == ClipState.COMPLETE for r in m.config("tiny").clips.values())  # mtimes recorded


def test_record_plan_drops_the_record_of_a_damaged_clip_and_says_so(old_folder, tmp_path):
    rel, work, out = old_folder
    copy = tmp_path / "orbit"
    shutil.copytree(out, copy)
    video = copy / "videos" / "tiny" / "a-light.mp4"
    video.write_bytes(video.read_bytes()[: video.stat().st_size // 2])
    m = Manifest.load(copy)
    work_plan = plan(rel, rel.clips, copy, manifest=m)
    assert work_plan.damaged == ["a-light"] and [c.id for c in work_plan.todo["street-a"]] == ["a-light"]
    assert record_plan(m, work_plan) and "a-light" not in m.config("tiny").clips
    assert not record_plan(m, work_plan)  # applied once: nothing changes a second time
