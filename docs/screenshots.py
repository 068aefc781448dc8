"""Take the screenshots of docs/images/ that the README and docs show beside the commands that make
them, with the tests' browser helper (tests/support/browser.py: Debian's headless Chromium):

* ``eval_report.jpg``: ``orbit eval ... --html`` (report/index.html, the whole page);
* ``annotate_report.png``: ``orbit annotate``'s report.html;
* ``gallery.png``: the clip gallery of a built folder (gallery/index.html);
* ``show_clip.png``, ``show_annotation.png``: ``orbit show`` recordings in rerun's web viewer
  (served on loopback, software WebGL).

The data are the tests' small synthetic ones: the ``tiny`` release built with ``orbit build``
(tests/support/tiny_release.py) with the eval tests' synthetic predictions, and the annotate
tests' synthetic street. Run from the repository root (a few minutes):

    .venv/bin/python docs/screenshots.py [--out docs/images]
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orbit_builder.assemble.runner import build  # noqa: E402
from orbit_dataset.evaluation.html import write_html  # noqa: E402
from orbit_dataset.evaluation.report import evaluate_predictions, write_report  # noqa: E402
from orbit_dataset.media.images import write_image  # noqa: E402
from orbit_dataset.viewer.annotation import annotation_scene  # noqa: E402
from orbit_dataset.viewer.recording import (  # noqa: E402
    web_viewer_command,
    web_viewer_url,
    write_annotation_recording,
    write_clip_recording,
)
from orbit_dataset.viewer.scene import clip_scene  # noqa: E402
from tests.support.annotate_fixture import run_annotate  # noqa: E402
from tests.support.browser import browser, wait_for_port  # noqa: E402
from tests.support.eval_fixtures import write_predictions  # noqa: E402
from tests.support.tiny_release import tiny  # noqa: E402


def page_shot(page: Path, out: Path, width: int = 1280, height: int = 900, full_page: bool = False) -> None:
    """A screenshot of a local page (the window, or the whole page), as PNG or JPEG by ``out``'s suffix."""
    with browser(width, height) as b:
        errors = b.console_errors(b.open(page))
        if errors:
            raise SystemExit(f"{page}: console errors {errors}")
        shot = b.screenshot(full_page=full_page)
    write_image(out, shot, jpeg_quality=88)
    print(f"{out}: {shot.shape[1]}x{shot.shape[0]}, pixel std {shot.std():.1f}")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def viewer_shot(rrd: Path, out: Path, settle_s: float = 45.0) -> None:
    web, grpc = free_port(), free_port()
    proc = subprocess.Popen(web_viewer_command(rrd, web, grpc), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for_port(web)
        wait_for_port(grpc)
        with browser(1280, 800, webgl=True) as b:
            b.driver.get(web_viewer_url(web, grpc))
            b.wait_for_drawing(timeout=240)
            time.sleep(settle_s)  # let it load the whole recording and lay it out
            shot = b.screenshot(out)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    print(f"{out}: {shot.shape[1]}x{shot.shape[0]}, pixel std {shot.std():.1f}")


def run(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="orbit-screenshots-"))
    rel, tiny_work = tiny()
    data = work / "orbit"
    build(rel, data, cache_dir=tiny_work / "cache")  # orbit build: rows, card, gallery
    preds = write_predictions(rel, work / "preds")
    # give "partial" and "broken" their failures on this release too (the fixtures' are on clips c0-c4)
    (preds["partial"] / "a-light.txt").unlink()
    lines = (preds["partial"] / "b-fluid.txt").read_text().splitlines(keepends=True)
    (preds["partial"] / "b-fluid.txt").write_text("".join(lines[:4] + lines[8:]))
    (preds["broken"] / "a-plain.txt").write_text("not a trajectory\n")
    report = evaluate_predictions(rel, preds, data_dir=data, keep_trajectories=True)
    write_report(report, work / "report")
    write_html(report, work / "report", data_dir=data)  # orbit eval ... --html
    page_shot(work / "report" / "index.html", out / "eval_report.jpg", full_page=True)
    page_shot(data / "gallery" / "index.html", out / "gallery.png")
    annot = work / "annotated" / "street"
    if run_annotate(annot, "--camera-height", "1.6") != 0:  # orbit annotate
        raise SystemExit("orbit annotate failed")
    page_shot(annot / "report.html", out / "annotate_report.png")
    scene = clip_scene(data, "b-fluid", [f"{m}={p}" for m, p in preds.items() if m in ("good", "drift", "partial")])
    viewer_shot(write_clip_recording(scene, work / "b-fluid.rrd"), out / "show_clip.png")  # orbit show DIR CLIP
    viewer_shot(write_annotation_recording(annotation_scene(annot), work / "review.rrd"), out / "show_annotation.png")
    print(f"work files in {work}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "images")
    run(ap.parse_args().out)
