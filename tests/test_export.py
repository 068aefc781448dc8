"""orbit_dataset.export: COLMAP (read back by pycolmap), TUM and nerfstudio files follow the conventions."""

from __future__ import annotations

import json

import numpy as np
import pytest

from orbit_builder.build import build
from orbit_dataset.conventions import CV_FROM_GL
from orbit_dataset.errors import InvalidInputError, NotABuildError
from orbit_dataset.export import export, export_rows
from orbit_dataset.rotations import invert_pose
from orbit_dataset.trajectory_io import read_colmap_images, read_trajectory
from tiny_release import tiny

IDS = ["a-crowd", "b-fluid"]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    rel, work = tiny()
    out = tmp_path_factory.mktemp("export") / "orbit"
    build(rel, out, clip_ids=IDS, cache_dir=work / "cache")
    return rel, out


def test_tum_round_trip(folder, tmp_path):
    rel, out = folder
    files = export(out, "tum", tmp_path, clip_ids=["a-crowd"])
    assert [f.name for f in files] == ["a-crowd.txt"]
    traj = read_trajectory(files[0], "tum")
    clip = rel.clip("a-crowd")
    np.testing.assert_allclose(traj.timestamps, clip.timestamps)
    np.testing.assert_allclose(traj.poses, clip.world_from_camera(), atol=1e-12)


def test_colmap_model_read_by_pycolmap(folder, tmp_path):
    rel, out = folder
    export(out, "colmap", tmp_path)
    clip = rel.clip("b-fluid")
    model = tmp_path / "b-fluid"
    # our own reader (inverts cam_from_world, reorders w-first quaternions)
    back = read_colmap_images(model)
    np.testing.assert_allclose(back.poses, clip.world_from_camera(), atol=1e-12)
    pycolmap = pytest.importorskip("pycolmap")
    rec = pycolmap.Reconstruction(str(model))
    cam = rec.cameras[1]
    K = clip.K
    assert (cam.width, cam.height) == (clip.width, clip.height) and cam.model.name == "PINHOLE"
    np.testing.assert_allclose(cam.params, [K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5])
    assert len(rec.images) == clip.n_frames
    for image_id, image in rec.images.items():
        i = int(image.name.split(".")[0])
        cam_from_world = np.eye(4)
        cam_from_world[:3, :] = image.cam_from_world().matrix()
        np.testing.assert_allclose(cam_from_world, invert_pose(clip.world_from_camera()[i]), atol=1e-9)
        assert image_id == i + 1


def test_nerfstudio_transforms(folder, tmp_path):
    rel, out = folder
    export(out, "nerfstudio", tmp_path, clip_ids=["a-crowd"])
    doc = json.loads((tmp_path / "a-crowd" / "transforms.json").read_text())
    clip = rel.clip("a-crowd")
    K = clip.K
    assert (doc["w"], doc["h"]) == (clip.width, clip.height)
    assert doc["fl_x"] == pytest.approx(K[0, 0]) and doc["cx"] == pytest.approx(K[0, 2] + 0.5)
    gl = np.array([f["transform_matrix"] for f in doc["frames"]])
    np.testing.assert_allclose(gl @ CV_FROM_GL, clip.world_from_camera(), atol=1e-12)
    # OpenGL camera looks down -z: the GL -z axis is the OpenCV +z (optical) axis
    np.testing.assert_allclose(-gl[:, :3, 2], clip.world_from_camera()[:, :3, 2], atol=1e-12)
    assert doc["frames"][3]["file_path"] == "images/000003.png"


def test_export_errors(folder, tmp_path):
    rel, out = folder
    with pytest.raises(NotABuildError, match="a-plain"):
        export(out, "tum", tmp_path, clip_ids=["a-plain"])
    with pytest.raises(NotABuildError):
        export(tmp_path, "tum")
    with pytest.raises(InvalidInputError, match="colmap"):
        export_rows([], "ply", tmp_path)
