"""builder/annotate/catalog/state.py: a chunk's folder appears complete or not at all; finished chunks are found."""

from __future__ import annotations

import json

import pytest

from orbit_builder.annotate.catalog.state import (chunk_dir, clear_partials, finished, partial_dir, publish,
                                                  run_lock)
from orbit_dataset.errors import BuildLockedError


def _partial(out, key, pid, status="done", identity=None, text="new"):
    p = partial_dir(out, key, pid)
    p.mkdir(parents=True)
    (p / "trajectory.tum").write_text(text)
    (p / "chunk.json").write_text(json.dumps({"status": status, "identity": identity or {"a": 1}}))
    return p


def test_publish_replaces_the_final_folder_whole(tmp_path):
    publish(_partial(tmp_path, "v/k00", 1, text="old"), chunk_dir(tmp_path, "v/k00"))
    publish(_partial(tmp_path, "v/k00", 2, text="new"), chunk_dir(tmp_path, "v/k00"))
    assert (tmp_path / "v" / "k00" / "trajectory.tum").read_text() == "new"
    assert sorted(p.name for p in (tmp_path / "v").iterdir()) == ["k00"]


def test_finished_needs_a_final_status_and_the_same_identity(tmp_path):
    publish(_partial(tmp_path, "v/k00", 1), chunk_dir(tmp_path, "v/k00"))
    publish(_partial(tmp_path, "v/k01", 1, status="refused"), chunk_dir(tmp_path, "v/k01"))
    publish(_partial(tmp_path, "v/k02", 1, status="failed"), chunk_dir(tmp_path, "v/k02"))
    assert finished(tmp_path, "v/k00", {"a": 1})["status"] == "done"
    assert finished(tmp_path, "v/k01", {"a": 1})["status"] == "refused"
    assert finished(tmp_path, "v/k02", {"a": 1}) is None  # failed: redone
    assert finished(tmp_path, "v/k00", {"a": 2}) is None  # other options: redone
    assert finished(tmp_path, "v/k03", {"a": 1}) is None
    _partial(tmp_path, "v/k03", 7)  # killed before its rename: not finished, and cleared
    assert finished(tmp_path, "v/k03", {"a": 1}) is None
    assert [p.name for p in clear_partials(tmp_path, ["v", "w"])] == [".k03.partial-7"]
    assert sorted(p.name for p in (tmp_path / "v").iterdir()) == ["k00", "k01", "k02"]


def test_two_runs_cannot_hold_one_folder(tmp_path):
    with run_lock(tmp_path):
        with pytest.raises(BuildLockedError):
            with run_lock(tmp_path):
                pass
    with run_lock(tmp_path):
        pass
