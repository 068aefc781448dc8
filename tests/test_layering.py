"""The architecture, enforced: the library never imports the builder (but for one lazy,
named place), no module imports itself back through others, and every package folder is
installed."""

from __future__ import annotations

import subprocess
import sys

from tests.support.imports import PACKAGES, REPO, cycles, edges, internal_graph, modules

#: The only library modules that may import ``orbit_builder``: the CLI (the layer above both).
#: ``orbit_dataset.load(..., build=True)`` finds the builder through an entry point instead.
BUILDER_ALLOWED = ("orbit_dataset.cli",)
#: Internal imports inside a function body that are allowed, with why.
LAZY_INTERNAL = {
    ("orbit_dataset", "orbit_dataset.dataset.loading"): "orbit_dataset.load on first use: `import orbit_dataset` stays light",
}


def _is_cli(module: str) -> bool:
    return any(module == p or module.startswith(p + ".") for p in BUILDER_ALLOWED)


def test_the_library_never_imports_the_builder():
    bad = [f"{e.path.relative_to(REPO)}:{e.lineno} imports {e.target}" for e in edges()
           if e.importer.startswith("orbit_dataset") and e.target.split(".")[0] == "orbit_builder"
           and not _is_cli(e.importer)]
    assert not bad, "the library must not import the builder:\n" + "\n".join(bad)


def test_load_finds_the_builder_through_its_entry_point():
    # the installed package declares it (pyproject.toml); the library names no builder module
    from orbit_builder.assemble import runner
    from orbit_dataset.dataset.loading import builder

    assert builder() is runner and callable(runner.build) and callable(runner.resolve_release)


def test_no_import_cycle_between_modules():
    graph = internal_graph()
    for (importer, target) in LAZY_INTERNAL:
        graph[importer].discard(target)
    found = cycles(graph)
    assert not found, "import cycles (imports inside functions count):\n" + "\n".join(" -> ".join(c) for c in found)


def test_internal_imports_inside_functions_are_only_the_listed_lazy_ones():
    mods = modules()
    bad = [f"{e.path.relative_to(REPO)}:{e.lineno} {e.importer} imports {e.target} inside a function"
           for e in edges() if e.in_function and e.target.split(".")[0] in PACKAGES
           and not _is_cli(e.importer) and (e.importer, e.target) not in LAZY_INTERNAL and e.target in mods]
    assert not bad, "\n".join(bad)


def test_every_package_folder_is_installed():
    # setup.py derives the list; every folder with an __init__.py must be in it
    out = subprocess.run([sys.executable, "-c", "import setup; print('\\n'.join(setup.orbit_packages()))"],
                         cwd=REPO, capture_output=True, text=True, check=True, )
    installed = set(out.stdout.split())
    folders = {m for m, p in modules().items() if p.name == "__init__.py"}
    assert folders == installed


def test_the_scanner_sees_imports_inside_functions(tmp_path):
    # a positive control: the AST scan counts an import in a function body
    from tests.support import imports

    fake = tmp_path / "orbit_dataset"
    (fake / "sub").mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "sub" / "__init__.py").write_text("")
    (fake / "sub" / "a.py").write_text("def f():\n    from orbit_dataset.sub import b\n")
    (fake / "sub" / "b.py").write_text("from orbit_dataset.sub.a import f\n")
    saved = dict(imports.PACKAGES)
    try:
        imports.PACKAGES.clear()
        imports.PACKAGES["orbit_dataset"] = fake
        assert imports.cycles(imports.internal_graph()) == [["orbit_dataset.sub.a", "orbit_dataset.sub.b"]]
    finally:
        imports.PACKAGES.clear()
        imports.PACKAGES.update(saved)
