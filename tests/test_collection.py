"""Every test file runs: the README's test command collects each ``tests/**/test_*.py``.

pytest skips artifact-named folders (``build``, ``dist``, ``venv``, ``node_modules``, ``.*``)
and a conftest's ``collect_ignore`` without a word; 47 tests under ``tests/orbit_builder/build/``
went unrun that way. The guard compares the files on disk with what the collection really holds.
"""

from __future__ import annotations

import shutil

from tests.support.collection import collected_files, files_on_disk, uncollected
from tests.support.imports import REPO


def test_the_readme_command_collects_every_test_file():
    missing = uncollected(REPO)
    assert not missing, ("test files the README's test command never runs (rename the folder: pytest skips "
                         "build/, dist/, venv/, node_modules/ and hidden folders; or drop the collect_ignore):\n"
                         + "\n".join(str(p) for p in missing))


def test_the_guard_names_files_a_new_user_would_lose(tmp_path):
    # positive control: the project's own pytest configuration, and test files where a user might put them
    shutil.copy(REPO / "pyproject.toml", tmp_path / "pyproject.toml")
    body = "def test_it():\n    assert True\n"
    for rel in ("tests/ok/test_kept.py", "tests/orbit_builder/build/test_x.py", "tests/.cache/test_hidden.py",
                "tests/dist/test_d.py", "tests/node_modules/test_n.py", "tests/ignored/test_listed.py"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(body)
    (tmp_path / "tests" / "conftest.py").write_text('collect_ignore = ["ignored/test_listed.py"]\n')

    assert len(files_on_disk(tmp_path)) == 6
    assert {str(p) for p in collected_files(tmp_path)} == {"tests/ok/test_kept.py"}
    assert {str(p) for p in uncollected(tmp_path)} == {
        "tests/orbit_builder/build/test_x.py", "tests/.cache/test_hidden.py", "tests/dist/test_d.py",
        "tests/node_modules/test_n.py", "tests/ignored/test_listed.py"}
