"""orbit_dataset.dataset.export: COLMAP (read back by pycolmap), TUM and nerfstudio files follow the conventions."""

from __future__ import annotations

import json
import shlex
import shutil

import numpy as np
import pytest

from orbit_builder.assemble.runner import build
from orbit_dataset.cli import main
from orbit_dataset.conventions import CV_FROM_GL
from orbit_dataset.dataset.export import export, export_rows
from orbit_dataset.errors import InvalidInputError, NotABuildError, OrbitFileNotFoundError, ReleaseLookupError
from orbit_dataset.geometry.rotations import invert_pose
from orbit_dataset.release.io import load_release
from orbit_dataset.trajectories.files import read_trajectory
from orbit_dataset.trajectories.readers import read_colmap_images
from tests.support.tiny_release import tiny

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
    import pycolmap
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


@pytest.fixture
def frames_folder(folder, tmp_path):
    """A copy of the module's folder with an image folder added for a-crowd (`--format frames`)."""
    rel, out = folder
    copy = tmp_path / "with-frames"
    shutil.copytree(out, copy)
    report = build(rel, copy, clip_ids=["a-crowd"], format="frames", cache_dir=tiny()[1] / "cache")
    assert [r.status for r in report.results] == ["frames"]
    return rel, copy


def test_nerfstudio_transforms(frames_folder, tmp_path):
    rel, out = frames_folder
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
    # file_path points into the clip's image folder (--format frames), relative to transforms.json
    assert doc["frames"][3]["file_path"].endswith("frames/tiny/a-crowd/000003.png")
    assert all((tmp_path / "a-crowd" / f["file_path"]).is_file() for f in doc["frames"])


def test_nerfstudio_refuses_a_clip_without_images(folder, tmp_path, capsys):
    rel, out = folder
    with pytest.raises(OrbitFileNotFoundError, match="--format frames") as exc:
        export(out, "nerfstudio", tmp_path / "ns", clip_ids=["b-fluid"])
    assert "clip b-fluid of" in str(exc.value) and not (tmp_path / "ns").exists()  # nothing written
    assert main(["export", str(out), "--to", "nerfstudio", "--out", str(tmp_path / "ns")]) == 1
    assert "clips a-crowd, b-fluid of" in capsys.readouterr().err  # every clip lacking images, at once
    # the command it suggests adds the images (run here on a copy of the folder), then the export works
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    cmd = shlex.split(str(exc.value).split("`")[1].replace(str(out), str(copy)))
    assert cmd[:2] == ["orbit", "build"] and "--format" in cmd
    assert main(cmd[1:] + ["--cache-dir", str(tiny()[1] / "cache"), "--quiet"]) == 0
    export(copy, "nerfstudio", tmp_path / "ns", clip_ids=["b-fluid"])
    doc = json.loads((tmp_path / "ns" / "b-fluid" / "transforms.json").read_text())
    assert all((tmp_path / "ns" / "b-fluid" / f["file_path"]).is_file() for f in doc["frames"])


def test_unknown_and_unbuilt_clips_are_told_apart(folder, tmp_path):
    rel, out = folder
    with pytest.raises(ReleaseLookupError, match=r"release 'tiny' has no clip\(s\) \['nope'\]") as exc:
        export(out, "tum", tmp_path, clip_ids=["nope", "a-crowd"])
    assert "a-crowd, b-fluid" in str(exc.value) and "orbit build" not in str(exc.value)  # what it holds
    with pytest.raises(NotABuildError, match="not built") as exc:
        export(out, "tum", tmp_path, clip_ids=["a-plain"])
    # the suggested build names a release that exists (the copy the build stored: "tiny" is no embedded name)
    cmd = shlex.split(str(exc.value).split("`")[1])
    assert cmd[:2] == ["orbit", "build"] and cmd[cmd.index("--clips") + 1:] == ["a-plain"]
    assert load_release(cmd[2]).name == "tiny" and cmd[cmd.index("--out") + 1] == str(out)
    with pytest.raises(ReleaseLookupError, match="name one of those"):
        export(out, "tum", tmp_path, config="nope")


def test_export_errors(folder, tmp_path):
    rel, out = folder
    with pytest.raises(NotABuildError, match="a-plain"):
        export(out, "tum", tmp_path, clip_ids=["a-plain"])
    with pytest.raises(NotABuildError):
        export(tmp_path, "tum")
    with pytest.raises(InvalidInputError, match="colmap"):
        export_rows([], "ply", tmp_path)
