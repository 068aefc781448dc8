"""The conventions are declared once in code and quoted verbatim in the README."""

import re
from pathlib import Path

import numpy as np

from orbit_dataset.conventions import (
    CONVENTIONS,
    colmap_principal_point,
    quaternion_wxyz_to_xyzw,
    quaternion_xyzw_to_wxyz,
    world_from_camera_cv,
    world_from_camera_gl,
)
from orbit_dataset.rotations import make_pose, random_rotations

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_quotes_the_conventions_verbatim():
    text = README.read_text(encoding="utf-8")
    block = re.search(r"<!-- conventions:start -->\n(.*?)<!-- conventions:end -->", text, re.S)
    assert block, "README.md lacks the conventions block"
    assert block.group(1) == CONVENTIONS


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
    np.testing.assert_array_equal(quaternion_xyzw_to_wxyz(q), [0.9, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(quaternion_wxyz_to_xyzw(quaternion_xyzw_to_wxyz(q)), q)


def test_readme_links_to_local_files_resolve():
    """Every relative link and image in the README names a file of the repository."""
    import re

    text = README.read_text(encoding="utf-8")
    targets = [t.split("#")[0] for t in re.findall(r"\]\(([^)\s]+)\)", text)]
    local = [t for t in targets if t and not re.match(r"[a-z]+:", t)]
    assert local, "no local links found: the pattern is wrong"
    missing = [t for t in local if not (README.parent / t).exists()]
    assert not missing, missing
