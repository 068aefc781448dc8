"""orbit_dataset.evaluation.html: the ``orbit eval --html`` page, opened in a real headless
Chromium (tests/support/browser.py) and checked against report.json: no console error, every
image loads, every number's ``data-value`` equals report.json's value at its ``data-json``
place, the tag filter hides the right rows, sorting orders by the full values, and the page is
not blank."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.evaluation.html import (
    INDEX_NAME,
    frame_strip,
    number_cell,
    strip_indices,
    write_html,
)
from orbit_dataset.evaluation.report import JSON_NAME, evaluate_predictions, write_report
from tests.support.browser import browser, json_at
from tests.support.clip_videos import built_with_videos, clip_frame
from tests.support.eval_fixtures import eval_release, fake_build, write_predictions

TEST_IDS = ["c0", "c1", "c2", "c3", "c4", "c5"]


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """(report folder, report.json as loaded, release): every test clip built with a real video."""
    root = tmp_path_factory.mktemp("html")
    rel, data, preds = built_with_videos(root)
    report = evaluate_predictions(rel, preds, data_dir=data, keep_trajectories=True)
    out = root / "report"
    write_report(report, out)
    write_html(report, out, data_dir=data)
    return out, json.loads((out / JSON_NAME).read_text()), rel


@pytest.fixture(scope="module")
def page(made):
    """The browser with the page open, and the console entries logged while loading it."""
    with browser() as b:
        entries = b.open(made[0] / INDEX_NAME)
        yield b, entries


def test_page_loads_without_console_errors_and_every_image_loads(page, made):
    b, entries = page
    assert b.console_errors(entries) == []
    images = b.images()
    srcs = sorted(i["src"] for i in images)
    # the two figures, one thumbnail strip and one top view per clip: all relative, all loaded
    assert srcs == sorted(["plots/ate_sweep.png", "plots/rotation_rpe_r.png"]
                          + [f"thumbs/{c}.jpg" for c in TEST_IDS] + [f"plots/trajectories/{c}.png" for c in TEST_IDS])
    assert all(i["naturalWidth"] > 0 for i in images), images
    html = (made[0] / INDEX_NAME).read_text()
    assert "http://" not in html and "https://" not in html  # nothing from the network


def test_every_number_equals_report_json_exactly(page, made):
    b, _ = page
    d = made[1]
    cells = b.data_values("[data-json]")
    for c in cells:
        want = json_at(d, c["path"])
        assert c["value"] == want and type(c["value"]) is type(want), c
        if want is None:
            assert c["text"] == "-"
        elif isinstance(want, float):  # the text is the rounding of the full value
            assert abs(float(c["text"].rstrip("%")) - want) <= 0.5 * 10 ** -len(c["text"].split(".")[1])
    paths = {tuple(c["path"]) for c in cells}
    # Table 1: all 11 numbers of each method; the clip table: ATE, RPE-T, RPE-R of every result
    assert {p for p in paths if p[0] == "table1"} == {("table1", i, k) for i in range(len(d["table1"]))
                                                      for k in d["table1"][0] if k != "method"}
    assert {p for p in paths if p[0] == "results"} == {("results", i, k) for i in range(len(d["results"]))
                                                       for k in ("ate", "rpe_t", "rpe_r")}
    for key in ("table2", "rotation_patterns"):
        t = d[key]
        want = {(key, "cells", m, g, metric) for m in t["methods"] for g in t["cells"][m] for metric in t["metrics"]}
        assert {p for p in paths if p[0] == key} == want
    # the verdicts shown are report.json's
    verdicts = b.js("return Array.from(document.querySelectorAll('#clips td.failed, #clips td.ok')).length;")
    assert verdicts == len(d["results"])


def test_tag_filter_hides_the_right_rows(page, made):
    b, _ = page
    d = made[1]
    assert all(shown for _, shown in b.rows("clips"))
    for tag in ("crowd", "speed", "-", ""):
        b.select("clips-filter", tag)
        shown = {c for c, s in b.rows("clips") if s}
        tags = d["clip_info"]
        want = {c for c in TEST_IDS if tag == "" or (tag == "-" and not tags[c]["tags"]) or tag in tags[c]["tags"]}
        assert shown == want, tag
    assert shown == set(TEST_IDS)


def test_sorting_by_a_column_orders_rows_by_the_full_values(page, made):
    b, _ = page
    d = made[1]
    methods = [m["name"] for m in d["methods"]]
    col = 5 + methods.index("drift") * 4 + 1  # clip, frames, tags, mode, top view, then ATE, RPE-T, ...
    ate = {r["clip_id"]: r["ate"] for r in d["results"] if r["method"] == "drift"}
    b.click(f"#clips thead tr:last-child th:nth-child({col})")
    assert [c for c, _ in b.rows("clips")] == sorted(TEST_IDS, key=lambda c: ate[c])
    b.click(f"#clips thead tr:last-child th:nth-child({col})")
    assert [c for c, _ in b.rows("clips")] == sorted(TEST_IDS, key=lambda c: -ate[c])
    b.click("#clips thead tr:last-child th:nth-child(1)")
    assert [c for c, _ in b.rows("clips")] == TEST_IDS


def test_screenshot_is_not_blank(page, tmp_path):
    b, _ = page
    shot = b.screenshot(tmp_path / "page.png")
    assert shot.ndim == 3 and shot.shape[0] > 100 and shot.shape[1] > 100
    assert shot.std() > 5
    assert (tmp_path / "page.png").stat().st_size > 0


def test_thumbnail_strip_holds_the_clips_frames(made):
    out, d, rel = made
    strip = cv2.cvtColor(cv2.imread(str(out / "thumbs" / "c3.jpg")), cv2.COLOR_BGR2RGB)
    clip = next(c for c in rel.clips if c.id == "c3")
    idx = strip_indices(clip.n_frames)
    assert list(idx) == [0, 6, 12, 17, 23, 29]
    k = sorted(TEST_IDS).index("c3")
    want = frame_strip(np.stack([clip_frame(i, clip.n_frames, hue=k) for i in idx]))
    assert strip.shape == want.shape
    # JPEG + H.264 round trip of the same frames: close; a strip of other frames is far
    assert np.abs(strip.astype(int) - want).mean() < 6
    other = frame_strip(np.stack([clip_frame(i, clip.n_frames, hue=k) for i in idx[::-1]]))
    assert np.abs(strip.astype(int) - other).mean() > 3 * np.abs(strip.astype(int) - want).mean()


def test_page_without_local_frames_says_so(tmp_path):
    rel = eval_release()
    preds = write_predictions(rel, tmp_path / "preds")
    data = fake_build(rel, tmp_path / "orbit")  # stand-in bytes: nothing to decode
    report = evaluate_predictions(rel, preds, data_dir=data, keep_trajectories=True)
    write_html(report, tmp_path / "r", data_dir=data)
    text = (tmp_path / "r" / INDEX_NAME).read_text()
    assert text.count("no frames") == len(TEST_IDS) and not (tmp_path / "r" / "thumbs").exists()
    with pytest.raises(InvalidInputError, match="keep_trajectories"):
        write_html(evaluate_predictions(rel, preds), tmp_path / "r2")


def test_number_cell_keeps_the_exact_value():
    x = 0.1 + 0.2
    cell = number_cell(x, ["a", 0])
    assert 'data-value="0.30000000000000004"' in cell and ">0.300<" in cell
    assert 'data-value="null"' in number_cell(None) and ">-<" in number_cell(None)
    assert 'data-value="7"' in number_cell(7) and ">7<" in number_cell(7)
    with pytest.raises(InvalidInputError):
        number_cell("0.3")
