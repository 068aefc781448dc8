"""orbit_builder.assemble.gallery: the clip gallery every ``orbit build`` writes, opened in headless
Chromium (tests/support/browser.py): its cards say what the release says, its images are the
clip's own frames, the tag filter works; ``orbit verify`` and ``load_dataset`` ignore it."""

from __future__ import annotations

from pathlib import Path

import datasets
import numpy as np
import pytest

import orbit_dataset.cli as cli
from orbit_builder.assemble.gallery import GALLERY_DIR, INDEX_NAME, PREVIEW_FRAMES, write_gallery
from orbit_builder.assemble.runner import build
from orbit_dataset.dataset.frames import decode_frames
from orbit_dataset.evaluation.html import frame_strip, strip_indices
from orbit_dataset.media.images import read_image
from tests.support.browser import browser
from tests.support.tiny_release import tiny


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    rel, work = tiny()
    out = tmp_path_factory.mktemp("gallery") / "orbit"
    build(rel, out, cache_dir=work / "cache")
    return rel, out


@pytest.fixture(scope="module")
def page(built):
    with browser() as b:
        entries = b.open(built[1] / GALLERY_DIR / INDEX_NAME)
        yield b, entries


def test_every_build_writes_a_gallery_linked_from_the_card(built):
    rel, out = built
    assert (out / GALLERY_DIR / INDEX_NAME).is_file()
    assert "(gallery/index.html)" in (out / "README.md").read_text()


def test_gallery_loads_and_says_what_the_release_says(page, built):
    rel, out = built
    b, entries = page
    assert b.console_errors(entries) == []
    images = b.images()
    assert len(images) == 2 * len(rel.clips) and all(i["naturalWidth"] > 0 for i in images), images
    cards = b.js("return Array.from(document.querySelectorAll('#gallery > tbody > tr')).map(function (r) {"
                 " var facts = {}; r.querySelectorAll('.card table tr').forEach(function (t) {"
                 "  facts[t.cells[0].textContent] = t.cells[1].textContent; });"
                 " return [r.getAttribute('data-clip'), r.querySelector('b').textContent, facts,"
                 "  Array.from(r.querySelectorAll('.tag')).map(function (t) { return t.textContent; })]; });")
    assert [c[0] for c in cards] == sorted(c.id for c in rel.clips)
    for cid, title, facts, tags in cards:
        clip, src = rel.clip(cid), rel.sources[rel.clip(cid).source_id]
        assert title == f"tiny / {cid}" and tags == list(clip.tags)
        assert facts["HFOV"] == f"{clip.hfov_deg:.1f}°" and facts["rotation"].startswith(clip.mode)
        assert facts["format"].startswith(f"{clip.frame_format}, {clip.width}x{clip.height}")
        assert facts["licence"] == src.license and facts["attribution"] == src.attribution
    shot = b.screenshot()
    assert shot.std() > 5


def test_tag_filter_hides_the_right_cards(page, built):
    rel, _ = built
    b, _ = page
    for tag in ("crowd", "fluid", "-", ""):
        b.select("gallery-filter", tag)
        shown = {c for c, s in b.rows("gallery") if s}
        assert shown == {c.id for c in rel.clips if tag == "" or (tag == "-" and not c.tags) or tag in c.tags}, tag


def test_images_are_the_clips_own_frames(built):
    rel, out = built
    clip = rel.clip("b-fluid")
    video = out / "videos" / "tiny" / "b-fluid.mp4"
    idx = strip_indices(clip.n_frames, PREVIEW_FRAMES)
    frames = decode_frames(video, idx / clip.fps, clip.fps)
    strip = read_image(out / GALLERY_DIR / "images" / "tiny" / "b-fluid_strip.jpg")
    want = frame_strip(frames, strip.shape[0])
    assert strip.shape == want.shape and np.abs(strip.astype(int) - want).mean() < 4
    poster = read_image(out / GALLERY_DIR / "images" / "tiny" / "b-fluid_poster.jpg")
    mid = decode_frames(video, np.array([clip.n_frames // 2]) / clip.fps, clip.fps)
    assert np.abs(poster.astype(int) - frame_strip(mid, poster.shape[0])).mean() < 4


def test_verify_and_load_ignore_the_gallery_and_unchanged_clips_are_not_decoded_again(built, capsys):
    rel, out = built
    poster = out / GALLERY_DIR / "images" / "tiny" / "a-crowd_poster.jpg"
    before = poster.stat().st_mtime_ns
    (out / GALLERY_DIR / "stray.txt").write_text("not dataset data")
    assert cli.main(["verify", str(out)]) == 0
    ds = datasets.load_dataset(str(out), "tiny", split="test", cache_dir=str(Path(out).parent / "hf-cache"))
    assert sorted(ds["clip_id"]) == sorted(c.id for c in rel.clips)
    write_gallery(out)
    assert poster.stat().st_mtime_ns == before
