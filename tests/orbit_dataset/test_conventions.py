"""The conventions are declared once in code and quoted verbatim in docs/conventions.md."""

import re

import numpy as np

from orbit_dataset.conventions import (
    CONVENTIONS,
    colmap_principal_point,
    quaternion_wxyz_from_xyzw,
    quaternion_xyzw_from_wxyz,
    world_from_camera_cv,
    world_from_camera_gl,
)
from orbit_dataset.geometry.rotations import make_pose, random_rotations
from tests.support.paths import REPO

README = REPO / "README.md"
CONVENTIONS_DOC = REPO / "docs" / "conventions.md"


def test_docs_quote_the_conventions_verbatim():
    text = CONVENTIONS_DOC.read_text(encoding="utf-8")
    block = re.search(r"<!-- conventions:start -->\n(.*?)<!-- conventions:end -->", text, re.S)
    assert block, "docs/conventions.md lacks the conventions block"
    assert block.group(1) == CONVENTIONS


def test_readme_is_a_front_page():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 250, f"README.md has {len(lines)} lines; move detail to docs/"
    assert ".venv/bin/python -m pytest -q" in "\n".join(lines[:20])  # the two commands come first


def test_opengl_axes_conversion():
    pose = make_pose(random_rotations(1, seed=0)[0], [1.0, 2.0, 3.0])
    gl = world_from_camera_gl(pose)
    # the GL camera looks down its -z: the same world direction as the CV camera's +z
    np.testing.assert_allclose(-gl[:3, 2], pose[:3, 2])
    np.testing.assert_allclose(gl[:3, 1], -pose[:3, 1])  # GL up = CV -down
    np.testing.assert_allclose(gl[:3, 3], pose[:3, 3])
    np.testing.assert_allclose(world_from_camera_cv(gl), pose)


def test_colmap_conversions():
    assert colmap_principal_point(319.5, 179.5) == (320.0, 180.0)
    q = np.array([0.1, 0.2, 0.3, 0.9])
    np.testing.assert_array_equal(quaternion_wxyz_from_xyzw(q), [0.9, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(quaternion_xyzw_from_wxyz(quaternion_wxyz_from_xyzw(q)), q)


def test_readme_and_docs_links_to_local_files_resolve():
    """Every relative link and image in the README and docs/ names a file of the repository."""
    for page in [README, *sorted((REPO / "docs").glob("*.md"))]:
        text = page.read_text(encoding="utf-8")
        targets = [t.split("#")[0] for t in re.findall(r"\]\(([^)\s]+)\)", text)]
        local = [t for t in targets if t and not re.match(r"[a-z]+:", t)]
        if page == README:
            assert local, "no local links found: the pattern is wrong"
        missing = [t for t in local if not (page.parent / t).exists()]
        assert not missing, f"{page.name}: {missing}"


def test_conversions_are_named_result_from_input():
    # docs/conventions.md, "Naming style": y_from_x, never x_to_y, for public functions
    import ast

    bad = []
    for path in sorted((REPO / "orbit_dataset").rglob("*.py")) + sorted((REPO / "builder").rglob("*.py")):
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.FunctionDef) and not node.name.startswith("_") and "_to_" in node.name:
                bad.append(f"{path.relative_to(REPO)}: {node.name}")
    allowed = {"match_to_frames", "outcome_to_json"}  # not conversions between representations
    assert [b for b in bad if b.split(": ")[1] not in allowed] == []
