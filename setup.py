"""Package discovery (the rest of the metadata is in pyproject.toml).

`builder/` installs as `orbit_builder`, which setuptools' `packages.find` cannot map on
its own: every folder with an ``__init__.py`` under ``orbit_dataset/`` and ``builder/``
is installed, so a new subpackage is never silently left out (tests/test_packaging.py).
"""

from setuptools import find_packages, setup


def orbit_packages() -> list[str]:
    library = find_packages(include=["orbit_dataset", "orbit_dataset.*"])
    builder = ["orbit_builder" + name[len("builder"):] for name in find_packages(include=["builder", "builder.*"])]
    return library + builder


if __name__ == "__main__":  # setuptools runs this file as __main__; tests import orbit_packages()
    setup(packages=orbit_packages())
