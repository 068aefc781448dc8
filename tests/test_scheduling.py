"""No test may change the test process's scheduling (tests/support/scheduling.py), because every
process a later test starts inherits it. SVT-AV1, the AV1 encoder the storage tests use, does this
as root, and the web-viewer check then hung (tests/orbit_dataset/viewer/test_web_viewer.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

from tests.support.paths import REPO

ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def test_the_guard_fails_the_test_that_changed_scheduling_and_restores_it(tmp_path):
    """Positive control. An inner test moves itself to SCHED_BATCH (allowed without privileges). The
    guard fails exactly that test, naming the policy, and the next test runs on the policy from before."""
    (tmp_path / "test_inner.py").write_text(textwrap.dedent("""
        import os
        START = os.sched_getscheduler(0)

        def test_a_changes_it():
            os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))

        def test_b_sees_it_restored():
            assert os.sched_getscheduler(0) == START
    """))
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "tests.support.scheduling", "-p",
                          "no:cacheprovider", str(tmp_path / "test_inner.py")],
                         cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=120)
    out = run.stdout + run.stderr
    assert run.returncode == 1, out
    assert "2 passed, 1 error" in out, out
    assert "ERROR at teardown of test_a_changes_it" in out and "SCHED_BATCH priority 0" in out, out


SVT_AV1 = textwrap.dedent("""
    import os, sys
    from pathlib import Path
    import numpy as np
    from tests.support.storage_media import encode
    start = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    frames = [np.full((64, 128, 3), 40 * i, np.uint8) for i in range(3)]
    encode(Path(sys.argv[1]) / "kept.webm", frames, codec="av1")
    kept = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    import av
    with av.open(str(Path(sys.argv[1]) / "raw.webm"), "w", format="webm") as c:
        s = c.add_stream("libsvtav1", rate=10)
        s.width, s.height, s.pix_fmt = 128, 64, "yuv420p"
        s.options = {"preset": "12"}
        for f in frames:
            for p in s.encode(av.VideoFrame.from_ndarray(f, format="rgb24")):
                c.mux(p)
        for p in s.encode(None):
            c.mux(p)
    raw = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    import json
    print(json.dumps([start, kept, raw, os.SCHED_FIFO]))
""")


def test_av1_test_media_keep_the_scheduling_that_raw_svt_av1_changes_as_root(tmp_path):
    """In a fresh interpreter, :func:`tests.support.storage_media.encode` with AV1 leaves the policy
    as it was. A raw SVT-AV1 encode in the same process moves it to SCHED_FIFO when run as root: that is
    the cause, shown, where the tests run as root (CI does)."""
    run = subprocess.run([sys.executable, "-c", SVT_AV1, str(tmp_path)], cwd=REPO, env=ENV,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-3000:]
    start, kept, raw, fifo = (tuple(v) if isinstance(v, list) else v for v in json.loads(run.stdout.splitlines()[-1]))
    assert kept == start
    if os.geteuid() == 0:
        assert raw == (fifo, 99), f"raw SVT-AV1 as root left {raw}: the cause may have changed"
