"""The package as installed from a wheel (not the editable checkout): every module imports,
the embedded release and the card template are inside it."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile

import pytest

from tests.support.imports import REPO

CHECK = """
import importlib, pkgutil, sys
import orbit_dataset, orbit_builder
assert orbit_dataset.__file__.startswith(sys.argv[1]), orbit_dataset.__file__
assert orbit_builder.__file__.startswith(sys.argv[1]), orbit_builder.__file__
names = [m.name for p in (orbit_dataset, orbit_builder) for m in pkgutil.walk_packages(p.__path__, p.__name__ + ".")
         if not m.name.endswith("__main__")]
for n in names:
    importlib.import_module(n)
from orbit_dataset.release import load_release
from orbit_builder.assemble.card import TEMPLATE_CANDIDATES
assert load_release("mini").clips
assert TEMPLATE_CANDIDATES[0].is_file(), TEMPLATE_CANDIDATES
print(len(names))
"""


@pytest.mark.slow
def test_wheel_installs_every_module(tmp_path):
    # build from a copy: setuptools writes build/ and *.egg-info next to the sources
    src = tmp_path / "src"
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(".git", ".venv", "build", "*.egg-info", "__pycache__",
                                                             "tests", "orbit", ".orbit-cache"))
    out = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                          "-w", str(tmp_path / "wheel"), str(src)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    (wheel,) = (tmp_path / "wheel").glob("*.whl")
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    run = subprocess.run([sys.executable, "-c", CHECK, str(site)], cwd=tmp_path, capture_output=True, text=True,
                         env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"})
    assert run.returncode == 0, run.stderr[-3000:]
    assert int(run.stdout.split()[-1]) > 60
