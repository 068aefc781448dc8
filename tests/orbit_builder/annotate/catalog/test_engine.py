"""builder/annotate/catalog/engine.py: the local engine's workers never outlive the driver.

Evidence the code did not produce: the kernel's process table (/proc) and signals sent from here. Each test
starts ``orbit annotate --catalog`` in a child interpreter on one synthetic video of 120 frames (one chunk
that takes ~13 s), waits until the worker's hidden partial folder names its pid, signals the *driver*
only, and then asks /proc whether the worker still runs. Without the engine's clean-up (SIGTERM) or its
``die_with_parent`` (SIGKILL) the worker runs on, orphaned, and finishes its chunk.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc, prctl")]

VIDEO = "synthetic://street?seed=7&w=512&h=256&fps=6&frames=120&tags=none"


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has exited; only its entry is left


def _start(tmp_path):
    csv = tmp_path / "videos.csv"
    csv.write_text("video,sha256,camera_height,license,attribution,tags,name\n"
                   f"{VIDEO},,1.6,CC0-1.0,orbit synthetic,,street\n")
    out = tmp_path / "gt"
    driver = subprocess.Popen([sys.executable, "-m", "orbit_dataset", "annotate", "--catalog", str(csv), "--out",
                               str(out), "--face-size", "128", "--stride", "2", "--workers", "1",
                               "--no-cross-validation", "--chunk-frames", "120", "--quiet"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    pattern = re.compile(r"^\.k00\.partial-(\d+)$")
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        names = os.listdir(out / "street") if (out / "street").is_dir() else []
        pids = [int(m.group(1)) for m in map(pattern.match, names) if m]
        if pids and _alive(pids[0]):
            return driver, pids[0], out
        if driver.poll() is not None:
            break
        time.sleep(0.02)
    driver.kill()
    pytest.fail(f"no worker was seen at work; the driver said: {driver.communicate()[1].decode()[-2000:]}")


def _gone_within(pid: int, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not _alive(pid):
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_a_signalled_driver_takes_its_worker_with_it_and_the_chunk_is_redone(sig, tmp_path):
    driver, worker, out = _start(tmp_path)
    try:
        assert _alive(worker) and int(Path(f"/proc/{worker}/stat").read_text().rsplit(")", 1)[1].split()[1]) == driver.pid
        driver.send_signal(sig)
        assert driver.wait(30) == (143 if sig == signal.SIGTERM else -signal.SIGKILL)
        assert _gone_within(worker, 10), f"worker {worker} still runs after the driver got {sig.name}"
    finally:
        if _alive(worker):
            os.kill(worker, signal.SIGKILL)
        if driver.poll() is None:
            driver.kill()
    assert not (out / "street" / "k00" / "chunk.json").exists()  # stopped mid-chunk, not finished
    # the next run redoes the chunk (its hidden partial folder is not taken for a done chunk)
    done = subprocess.run([sys.executable, "-m", "orbit_dataset", "annotate", "--catalog", str(tmp_path / "videos.csv"),
                           "--out", str(out), "--face-size", "128", "--stride", "2", "--workers", "1",
                           "--no-cross-validation", "--chunk-frames", "120", "--quiet"], capture_output=True, timeout=300)
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    assert (out / "street" / "k00" / "chunk.json").is_file()


def test_a_worker_whose_driver_is_already_gone_does_not_start():
    # in a child interpreter: the request would otherwise apply to this test process
    code = ("import ctypes, os, signal; from orbit_dataset.processes import die_with_parent; "
            "libc = ctypes.CDLL(None); v = ctypes.c_int(0); die_with_parent(os.getppid()); "
            "libc.prctl(2, ctypes.byref(v), 0, 0, 0); print('asked', v.value == signal.SIGKILL, flush=True); "  # PR_GET_PDEATHSIG
            "die_with_parent(os.getppid() + 10**7); print('started')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert (out.returncode, out.stdout.split()) == (1, ["asked", "True"]), out.stderr
