"""The web-viewer check of tests/orbit_dataset/viewer/test_web_viewer.py, run in a fresh interpreter:

    python -m tests.support.web_viewer_check DIR

A fresh interpreter keeps the viewer and the browser apart from whatever the rest of the suite did to
the test process (an AV1 encode once left it on real-time scheduling, which they inherited and then
spun on: tests/test_scheduling.py); the check refuses to start on such a policy. Exit status 0 when the
check holds; an AssertionError (status 1) names what failed."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from orbit_dataset.viewer.recording import GT_COLOUR, web_viewer_command, web_viewer_url, write_clip_recording
from orbit_dataset.viewer.scene import ClipScene, frustum_indices
from tests.support.browser import browser, wait_for_port


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def check(tmp_path: Path) -> None:
    """The recording of a small clip, served by rerun's web viewer, draws the ground-truth path."""
    n, fps = 60, 30.0
    t = np.arange(n) / fps
    gt = np.tile(np.eye(4), (n, 1, 1))
    gt[:, 0, 3], gt[:, 2, 3] = np.cos(t), np.sin(t) * 2
    K = np.array([[40.0, 0, 31.5], [0, 40.0, 23.5], [0, 0, 1]])
    frames = lambda idx: np.stack([np.full((48, 64, 3), (40 * (i % 6), 200, 90), np.uint8) for i in idx])  # noqa: E731
    scene = ClipScene("web", "test", fps, t, gt, K, 64, 48, frames=frames, frustums=frustum_indices(n, 6))
    if hasattr(os, "sched_getscheduler"):
        policy = os.sched_getscheduler(0)
        assert policy == os.SCHED_OTHER, f"started on scheduling policy {policy}, not SCHED_OTHER: the viewer would inherit it"
    path = write_clip_recording(scene, tmp_path / "web.rrd")
    web, grpc = free_port(), free_port()
    cmd = web_viewer_command(path, web, grpc)
    assert "127.0.0.1" in cmd and cmd[cmd.index("--bind") + 1] == "127.0.0.1"  # loopback only
    # its own process group: `python -m rerun` starts the viewer binary as a child, which must go too
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    (tmp_path / "rerun.pgid").write_text(str(proc.pid))  # the caller stops the group if this process is killed
    try:
        wait_for_port(web, 120)
        wait_for_port(grpc, 120)
        with browser(1280, 800, webgl=True) as b:
            b.driver.get(web_viewer_url(web, grpc))
            b.wait_for_drawing(timeout=240)
            assert b.js("return document.querySelectorAll('canvas').length;") >= 1
            # the 3D view (left, under the top bar) draws the ground-truth path in its colour (none of
            # the viewer's own interface is that orange)
            deadline, orange = time.monotonic() + 240, 0
            while orange < 30 and time.monotonic() < deadline:
                time.sleep(1)
                view = b.screenshot()[60:480, :760].astype(int)
                orange = int(np.sum((np.abs(view - GT_COLOUR) < 40).all(axis=-1)))
            assert orange >= 30, f"{orange} pixels of the ground-truth colour in the 3D view"
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=20)


if __name__ == "__main__":
    folder = Path(sys.argv[1])
    folder.mkdir(parents=True, exist_ok=True)
    check(folder)
    print("web viewer drew the recording")
