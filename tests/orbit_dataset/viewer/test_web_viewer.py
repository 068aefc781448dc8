"""A recording of ``orbit show`` opens in rerun's web viewer, served on loopback
(:func:`~orbit_dataset.viewer.recording.web_viewer_command`, what ``orbit show --serve`` runs), and
its canvas draws the scene in headless Chromium with software WebGL (tests/support/browser.py). The
check runs in a fresh interpreter with a hard limit (tests/support/web_viewer_check.py): a hang fails.
(In the full suite the viewer server and Chromium once spun at full CPU without drawing: an earlier
AV1 encode had left the test process on real-time scheduling, which they inherited; tests/test_scheduling.py.)"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys

import pytest

from tests.support.paths import REPO

pytestmark = pytest.mark.slow  # the viewer's WebAssembly on a software rasterizer

#: The whole check's limit (s): it passes in under a minute on 2 cores.
LIMIT_S = 420


def test_the_web_viewer_draws_the_recording(tmp_path):
    try:
        run = subprocess.run([sys.executable, "-m", "tests.support.web_viewer_check", str(tmp_path / "check")],
                             cwd=REPO, capture_output=True, text=True, timeout=LIMIT_S)
    except subprocess.TimeoutExpired as exc:
        pgid = tmp_path / "check" / "rerun.pgid"
        if pgid.is_file():  # the check was killed before its own clean-up: stop the viewer it started
            with contextlib.suppress(ProcessLookupError):
                os.killpg(int(pgid.read_text()), signal.SIGKILL)
        pytest.fail(f"the web-viewer check did not finish in {LIMIT_S} s: {str(exc.stderr or '')[-3000:]}")
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert "web viewer drew the recording" in run.stdout
