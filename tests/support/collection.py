"""Which test files the README's test command really collects.

pytest silently skips folders it treats as artifacts (its default ``norecursedirs``: ``build``,
``dist``, ``venv``, ``*.egg``, ``.*``, ...) and files a conftest lists in ``collect_ignore``. A test
file skipped that way never fails: it just stops running. :func:`uncollected` runs the collection
the way CI does (``python -m pytest`` from the repository root, its own configuration) and returns
every ``tests/**/test_*.py`` on disk that it did not collect.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def files_on_disk(root: Path) -> list[Path]:
    """Every ``test_*.py`` under ``root/tests`` (hidden and artifact-named folders included),
    relative to ``root``."""
    tests = root / "tests"
    return sorted(p.relative_to(root) for p in tests.rglob("test_*.py") if "__pycache__" not in p.parts)


def collected_files(root: Path, python: str = sys.executable) -> set[Path]:
    """The files holding at least one test that ``python -m pytest`` (the README's command,
    collection only) collects when run from ``root``, relative to ``root``."""
    out = subprocess.run([python, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider"],
                         cwd=root, capture_output=True, text=True, timeout=600)
    if out.returncode not in (0, 5):  # 5: nothing collected
        raise RuntimeError(f"pytest --collect-only failed in {root} (exit {out.returncode}):\n"
                           f"{out.stdout[-3000:]}\n{out.stderr[-3000:]}")
    return {Path(line.split("::", 1)[0]) for line in out.stdout.splitlines() if "::" in line}


def uncollected(root: Path, python: str = sys.executable) -> list[Path]:
    """The ``tests/**/test_*.py`` files under ``root`` that the README's command does not collect."""
    seen = collected_files(root, python)
    return [p for p in files_on_disk(root) if p not in seen]
