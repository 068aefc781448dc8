"""A pytest plugin (registered in tests/conftest.py): every test must leave the process's
scheduling policy and priority as it found them.

SVT-AV1, PyAV's AV1 encoder, moves the thread that opens it to real-time ``SCHED_FIFO``
priority 99 when the process runs as root. Every process started from that thread afterwards
inherits it: rerun's web viewer and Chromium, started by a later test, then spun at full CPU
and never drew (tests/orbit_dataset/viewer/test_web_viewer.py). The fixture below makes such
a test fail where the policy changed, names it, and restores the policy, so later tests run normally.
Encode through :func:`tests.support.storage_media.kept_scheduling`."""

from __future__ import annotations

import os

import pytest


def snapshot() -> tuple[int, int] | None:
    """(policy, priority) of the calling thread; None where the OS has no such call."""
    if not hasattr(os, "sched_getscheduler"):
        return None
    return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority


def restore(state: tuple[int, int] | None) -> None:
    if state is not None and snapshot() != state:
        os.sched_setscheduler(0, state[0], os.sched_param(state[1]))


def describe(state: tuple[int, int] | None) -> str:
    names = {getattr(os, n): n for n in ("SCHED_OTHER", "SCHED_BATCH", "SCHED_IDLE", "SCHED_FIFO", "SCHED_RR")
             if hasattr(os, n)}
    return "unknown" if state is None else f"{names.get(state[0], state[0])} priority {state[1]}"


@pytest.fixture(autouse=True)
def scheduling_unchanged():
    """Fail the test (at teardown) that changed the process's scheduling, and restore it."""
    before = snapshot()
    yield
    after = snapshot()
    if after != before:
        restore(before)
        pytest.fail(f"this test left the test process on {describe(after)} (it was {describe(before)}); processes "
                    "started afterwards would inherit it. SVT-AV1 does this when run as root: encode inside "
                    "tests.support.storage_media.kept_scheduling()", pytrace=False)
