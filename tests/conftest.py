"""Shared fixtures: paths to the reference media in ../shared (never copied into the repo)."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
REAL360 = SHARED / "data" / "real360"
TRAJECTORIES = SHARED / "data" / "trajectories"


def shared_file(*parts: str) -> Path:
    """Path of a file in ../shared/data; skips the test (with the reason) if ../shared is absent."""
    path = SHARED.joinpath("data", *parts)
    if not path.exists():
        pytest.skip(f"reference media {path} not found: run the tests with ../shared beside the repo")
    return path


@pytest.fixture(scope="session")
def real360():
    """Return a function mapping a file name in ../shared/data/real360 to its path."""
    return lambda name: shared_file("real360", name)
