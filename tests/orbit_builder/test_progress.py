"""One progress layer: bars only on a terminal; plain, flushed lines everywhere else."""

from __future__ import annotations

import io
import subprocess
import sys

from orbit_builder.progress import LineBar, stage_bars


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


def test_line_bar_writes_plain_lines_at_start_interval_and_end():
    out, now = io.StringIO(), [0.0]
    bar = LineBar(total=10, desc="render a", unit="frame", command="orbit x", stream=out, interval=5.0,
                  clock=lambda: now[0])
    bar.update(3)
    now[0] = 6.0
    bar.update(2)
    bar.close()
    bar.close()
    assert out.getvalue().splitlines() == ["orbit x: render a: started (10 frame)", "orbit x: render a: 5/10 frame",
                                           "orbit x: render a: done, 5/10 frame"]
    assert "\r" not in out.getvalue() and "\x1b" not in out.getvalue()


def test_stage_bars_picks_bars_only_on_a_terminal():
    assert isinstance(stage_bars("orbit x", stream=io.StringIO())(total=3, desc="d", unit="u"), LineBar)
    bar = stage_bars("orbit x", stream=FakeTTY())(total=3, desc="d", unit="u")
    assert not isinstance(bar, LineBar) and hasattr(bar, "update")
    bar.close()


def test_release_author_draws_no_bars_into_a_pipe(tmp_path):
    # a tiny mini: progress goes to stderr as plain lines (no carriage returns, no cursor-up codes)
    out = subprocess.run([sys.executable, "-m", "orbit_dataset", "release", "author", "--recipe", "mini",
                          "--frames", "16", "--height", "64", "--out", str(tmp_path / "rel"),
                          "--cache", str(tmp_path / "cache")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "\r" not in out.stderr and "\x1b[" not in out.stderr
    assert "orbit release author: sources: started" in out.stderr
