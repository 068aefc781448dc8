"""orbit_builder.annotate.report: ``report.html`` of the shared annotated street
(tests/support/annotate_fixture.py), opened in headless Chromium (tests/support/browser.py): no
console error, every image loads, every number equals report.json's, the verdict filter hides the
right rows, not blank; and the mask overlay of the face thumbnails."""

from __future__ import annotations

import numpy as np
import pytest

from orbit_builder.annotate.report import HTML_NAME, THUMB_PX, face_thumbnail
from tests.support.browser import browser, json_at


@pytest.fixture(scope="module")
def page(annotated):
    with browser() as b:
        entries = b.open(annotated.out / HTML_NAME)
        yield b, entries


def test_report_html_loads_with_its_images(page, annotated):
    b, entries = page
    assert b.console_errors(entries) == []
    images = b.images()
    srcs = {i["src"] for i in images}
    assert {"top_view.png", "reprojection.png", "scale.png"} <= srcs
    faces = [s for s in srcs if s.startswith("report-images/")]
    # 3 frames x (4 rig faces + 3 cross-validation crops)
    assert len(faces) == 3 * 7
    assert all(i["naturalWidth"] > 0 for i in images), images
    for s in faces:
        assert (annotated.out / s).is_file()
    assert "http" not in (annotated.out / HTML_NAME).read_text().replace('href="report.json"', "")


def test_numbers_equal_report_json(page, annotated):
    b, _ = page
    cells = b.data_values("[data-json]")
    assert len(cells) >= 5 + 7 + 6 * 3
    for c in cells:
        want = json_at(annotated.report, c["path"])
        assert c["value"] == want and type(c["value"]) is type(want), c
    faces = {tuple(c["path"][3:5]) for c in cells if c["path"][2:3] == ["cross_validation"]}
    assert faces == {(f, k) for f in annotated.report["cross_validation"] for k in
                     ("ate", "rpe_r", "rpe_t", "tau", "n_frames", "thresholds")}


def test_verdict_filter_and_screenshot(page, annotated, tmp_path):
    b, _ = page
    cv = annotated.report["segments"][0]["cross_validation"]
    for tag in ("passed", "failed", ""):
        b.select("crops-filter", tag)
        shown = {f for f, s in b.rows("crops", "data-face") if s}
        assert shown == {f for f, e in cv.items() if tag == "" or (e["passed"] == (tag == "passed"))}
    shot = b.screenshot(tmp_path / "annotate.png")
    assert shot.std() > 5


def test_face_thumbnail_tints_the_masked_pixels_red():
    rng = np.random.default_rng(0)
    face = rng.integers(0, 256, (256, 256), dtype=np.uint8)
    mask = np.full((256, 256), 255, np.uint8)
    mask[128:] = 0  # no feature in the lower half
    t = face_thumbnail(face, mask)
    plain = face_thumbnail(face, None)
    assert t.shape == plain.shape == (THUMB_PX, THUMB_PX, 3)
    half = THUMB_PX // 2
    np.testing.assert_array_equal(t[:half], plain[:half])  # unmasked: the face as it is
    assert np.all(t[half:, :, 0] >= plain[half:, :, 0]) and np.all(t[half:, :, 1] <= plain[half:, :, 1] * 0.46 + 1)
    np.testing.assert_array_equal(plain[..., 0], plain[..., 1])  # grey in, grey out
