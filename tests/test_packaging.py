"""The package as a fresh clone installs it from a wheel: every module of the checkout is in the
wheel and imports from it, with the embedded releases and the card template inside.

The wheel is built from the files a fresh clone has (``git ls-files``: tracked plus untracked and
not ignored), with no name-based filter that could drop a package. The import check runs in an
interpreter that cannot see the checkout or the editable install (``python -I -S``: no ``site``,
so no ``.pth`` file installs the editable finder; no current directory, no ``PYTHONPATH``); it is
given the wheel's files and the virtual environment's dependencies only.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from tests.support.imports import REPO, modules

CHECK = """
import importlib, json, sys
site, deps, names = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
sys.path[:0] = [site, deps]
bad = []
for n in names:
    try:
        m = importlib.import_module(n)
    except Exception as e:
        bad.append(f"{n}: {type(e).__name__}: {e}")
        continue
    if not (m.__file__ or "").startswith(site):
        bad.append(f"{n}: imported from {m.__file__}, not from the wheel")
if bad:
    sys.exit("modules missing from the wheel or failing to import from it:\\n" + "\\n".join(bad))
from orbit_dataset.release import load_release
from orbit_builder.assemble.card import TEMPLATE_CANDIDATES
assert load_release("mini").clips and load_release("controls").clips
assert TEMPLATE_CANDIDATES[0].is_file(), TEMPLATE_CANDIDATES
print(len(names))
"""


def _module_names() -> list[str]:
    """Every module of the checkout (the source of truth, not the wheel's own listing)."""
    return sorted(n for n in modules() if not n.endswith("__main__"))


def _check(site: Path, cwd: Path) -> subprocess.CompletedProcess:
    import json

    deps = sysconfig.get_paths()["purelib"]
    return subprocess.run([sys.executable, "-I", "-S", "-c", CHECK, str(site), deps, json.dumps(_module_names())],
                          cwd=cwd, capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"})


@pytest.fixture(scope="module")
def wheel_site(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=REPO,
                            capture_output=True, check=True).stdout.decode().split("\0")
    for rel in filter(None, listed):
        if (REPO / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / rel, src / rel)
    out = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                          "-w", str(tmp / "dist-out"), str(src)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    (wheel,) = (tmp / "dist-out").glob("*.whl")
    site = tmp / "site"
    zipfile.ZipFile(wheel).extractall(site)
    return site


@pytest.mark.slow
def test_wheel_installs_every_module(wheel_site, tmp_path):
    run = _check(wheel_site, tmp_path)
    assert run.returncode == 0, run.stderr[-3000:]
    assert int(run.stdout.split()[-1]) == len(_module_names()) > 60


@pytest.mark.slow
def test_a_module_missing_from_the_wheel_fails(wheel_site, tmp_path):
    # positive control: the same check on the wheel's files less one module must name it
    site = tmp_path / "site"
    shutil.copytree(wheel_site, site)
    (site / "orbit_builder" / "assemble" / "card.py").unlink()
    run = _check(site, tmp_path)
    assert run.returncode != 0
    assert "orbit_builder.assemble.card: ModuleNotFoundError" in run.stderr
