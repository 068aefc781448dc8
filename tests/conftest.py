"""Shared fixtures: paths to the reference media in ../shared (never copied into the repo)."""

from __future__ import annotations

import pytest

from tests.support.paths import shared_file

#: Session fixtures shared by several test folders (built only when a test asks for them).
#: tests.support.scheduling: every test must leave the process's scheduling as it found it.
pytest_plugins = ["tests.support.annotate_fixture", "tests.support.scheduling"]


@pytest.fixture(scope="session")
def real360():
    """Return a function mapping a file name in ../shared/data/real360 to its path."""
    return lambda name: shared_file("real360", name)


@pytest.fixture(scope="session")
def trajectories():
    """Return a function mapping a file name in ../shared/data/trajectories to its path."""
    return lambda name: shared_file("trajectories", name)
