"""Where the repository and the reference media in ../shared are (never copied into the repo)."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared"
REAL360 = SHARED / "data" / "real360"
TRAJECTORIES = SHARED / "data" / "trajectories"


def shared_file(*parts: str) -> Path:
    """Path of a file in ../shared/data. CI always has ../shared beside the repository, so a
    missing file fails the test (it never skips) with what to do."""
    path = SHARED.joinpath("data", *parts)
    if not path.exists():
        pytest.fail(f"reference media {path} not found: the tests read ../shared/data (the project's shared "
                    f"folder, next to the repository at {REPO}); put it there and rerun", pytrace=False)
    return path
