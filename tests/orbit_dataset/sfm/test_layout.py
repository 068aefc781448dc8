"""CameraLayout (which images each camera reads) and the rig's pose check (rigid_defect's rule)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from orbit_dataset.errors import InvalidInputError, OrbitFileNotFoundError
from orbit_dataset.sfm import CameraSpec, RigSpec
from orbit_dataset.sfm.layout import camera_layout

K = np.array([[50.0, 0, 31.5], [0, 50.0, 31.5], [0, 0, 1]])


def _rig(n=2):
    cams = []
    for k in range(n):
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("y", 90 * k, degrees=True).as_matrix()
        cams.append((f"c{k}", T))
    return RigSpec(cams)


def _folders(root, rig, frames):
    for name in rig.names:
        (root / name).mkdir(parents=True)
        for f in frames:
            (root / name / f).write_bytes(b"")


def test_a_rig_layout_names_every_camera_s_images_in_frame_order(tmp_path):
    rig, frames = _rig(3), ["000.png", "001.png", "002.png", "003.png"]
    _folders(tmp_path, rig, frames)
    specs = [CameraSpec(64, 64, K, fixed=True), CameraSpec(64, 64, K, fixed=False), CameraSpec(64, 64, K, fixed=True)]
    layout = camera_layout(tmp_path, specs, rig, None)
    assert [c.key for c in layout] == ["c0", "c1", "c2"] and [c.prefix for c in layout] == ["c0/", "c1/", "c2/"]
    assert layout.n_frames == 4 and len(layout.image_names) == 12
    assert layout[1].names == tuple(f"c1/{f}" for f in frames)
    assert layout.images_of_frames(1, 3) == [f"c{k}/{f}" for k in range(3) for f in frames[1:3]]
    assert (layout.all_fixed, layout.any_fixed) == (False, True)
    rest = layout.without({"c0/000.png", "c1/000.png", "c1/001.png", "c1/002.png", "c1/003.png"})
    assert [c.key for c in rest] == ["c0", "c2"] and rest[0].names == tuple(f"c0/{f}" for f in frames[1:])
    shared = camera_layout(tmp_path, CameraSpec(64, 64, K, fixed=True), rig, frames[:2])
    assert (shared.all_fixed, shared.any_fixed) == (True, True) and shared.n_frames == 2
    reused = camera_layout(tmp_path, None, rig, frames)  # a model's cameras: no specs
    assert (reused.all_fixed, reused.any_fixed) == (False, False)


def test_a_single_camera_layout_and_missing_images(tmp_path):
    for f in ("a.png", "b.jpg", "notes.txt"):
        (tmp_path / f).write_bytes(b"")
    layout = camera_layout(tmp_path, CameraSpec(64, 64, K), None, None)
    assert len(layout) == 1 and layout[0].key == "camera" and layout[0].names == ("a.png", "b.jpg")
    with pytest.raises(OrbitFileNotFoundError):
        camera_layout(tmp_path, CameraSpec(64, 64, K), None, ["a.png", "c.png"])
    with pytest.raises(InvalidInputError):
        camera_layout(tmp_path, [CameraSpec(64, 64, K)] * 2, None, None)


def test_rig_extrinsics_are_checked_by_the_rigid_rule():
    rng = np.random.default_rng(3)
    for q in Rotation.random(20, random_state=rng):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = q.as_matrix(), rng.normal(size=3)
        ((_name, back),) = RigSpec([("c", T)]).cameras
        np.testing.assert_array_equal(back, T)
    bad = {"reflection": np.diag([-1.0, 1.0, 1.0, 1.0]), "scaled": np.diag([1.0, 1.0, 1.001, 1.0]),
           "last row": np.vstack([np.eye(4)[:3], [0, 0, 1, 1]]), "nan": np.full((4, 4), np.nan),
           "shape": np.eye(3)}
    for T in bad.values():
        with pytest.raises(InvalidInputError):
            RigSpec([("c", T)])
