"""Export the ground truth of built clips as COLMAP, TUM or nerfstudio files.

Each writer converts from the package conventions with the helpers of
:mod:`orbit_dataset.conventions` (nothing is restated here):

* COLMAP text model (``cameras.txt``, ``images.txt``, empty ``points3D.txt``): one PINHOLE
  camera, ``cam_from_world = inverse(world_from_camera)`` with (w, x, y, z) quaternions
  (``quaternion_wxyz_from_xyzw``) and the principal point at ``colmap_principal_point``;
  image names ``FRAME_NAME`` as in the clip's image folder (``orbit build --format frames``).
* TUM: ``timestamp tx ty tz qx qy qz qw`` of ``world_from_camera``, clip time in seconds
  (:func:`orbit_dataset.trajectories.write_tum`).
* nerfstudio ``transforms.json``: ``transform_matrix = world_from_camera_gl`` (OpenGL camera
  axes), intrinsics fl_x, fl_y and the principal point as COLMAP's (nerfstudio takes the
  COLMAP values unchanged: pixel centres at +0.5).

Rows come from a dataset folder (``orbit build``) or any iterable of loader rows.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Iterable

import numpy as np

from orbit_dataset.conventions import colmap_principal_point, quaternion_wxyz_from_xyzw, world_from_camera_gl
from orbit_dataset.dataset.layout import FRAME_NAME, build_command, built_rows
from orbit_dataset.errors import InvalidInputError, OrbitFileNotFoundError
from orbit_dataset.geometry.rotations import invert_pose, quaternion_from_rotation
from orbit_dataset.messages import preview
from orbit_dataset.trajectories.container import Trajectory
from orbit_dataset.trajectories.files import write_tum

FORMATS = ("colmap", "tum", "nerfstudio")


def _poses(row) -> np.ndarray:
    return np.asarray(row["world_from_camera"], dtype=np.float64).reshape(-1, 4, 4)


def _intrinsics(row) -> tuple[float, float, float, float]:
    K = np.asarray(row["K"], dtype=np.float64).reshape(3, 3)
    return float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])


def _frame_names(row) -> list[str]:
    idx = row.get("frame_indices")
    idx = range(len(row["timestamps"])) if idx is None else [int(i) for i in idx]
    return [FRAME_NAME.format(i) for i in idx]


def write_colmap(row, folder) -> Path:
    """Write ``cameras.txt``, ``images.txt`` and ``points3D.txt`` of one clip row into ``folder``.

    Camera 1 is ``PINHOLE W H fx fy cx cy`` (COLMAP principal point); image i is
    ``i+1 QW QX QY QZ TX TY TZ 1 NAME`` with cam_from_world, then an empty POINTS2D line.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fx, fy, cx, cy = _intrinsics(row)
    ccx, ccy = colmap_principal_point(cx, cy)
    (folder / "cameras.txt").write_text(
        "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
        f"# Number of cameras: 1\n1 PINHOLE {int(row['width'])} {int(row['height'])} "
        f"{fx:.17g} {fy:.17g} {ccx:.17g} {ccy:.17g}\n")
    cam_from_world = invert_pose(_poses(row))
    q = quaternion_wxyz_from_xyzw(quaternion_from_rotation(cam_from_world[:, :3, :3]))
    t = cam_from_world[:, :3, 3]
    lines = ["# Image list with two lines of data per image:",
             "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME", "#   POINTS2D[] as (X, Y, POINT3D_ID)",
             f"# Number of images: {len(q)}, mean observations per image: 0"]
    for i, (qi, ti, name) in enumerate(zip(q, t, _frame_names(row))):
        lines.append(f"{i + 1} " + " ".join(f"{v:.17g}" for v in (*qi, *ti)) + f" 1 {name}")
        lines.append("")
    (folder / "images.txt").write_text("\n".join(lines) + "\n")
    (folder / "points3D.txt").write_text("# 3D point list with one line of data per point:\n"
                                         "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, X, Y)\n"
                                         "# Number of points: 0, mean track length: 0\n")
    return folder


def write_tum_row(row, path) -> Path:
    """Write one clip row as a TUM trajectory (clip timestamps, world_from_camera)."""

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_tum(path, Trajectory(np.asarray(row["timestamps"], dtype=np.float64), _poses(row), name=row["clip_id"]))
    return path


def write_nerfstudio(row, folder, image_dir: str | os.PathLike | None = None) -> Path:
    """Write ``folder/transforms.json`` for one clip row.

    ``file_path`` of frame i is ``<image_dir>/<FRAME_NAME>`` relative to ``folder`` (default
    ``images/``); point ``image_dir`` at the clip's image folder from ``--format frames``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fx, fy, cx, cy = _intrinsics(row)
    ccx, ccy = colmap_principal_point(cx, cy)
    if image_dir is None:
        prefix = "images"
    else:
        prefix = os.path.relpath(Path(image_dir).resolve(), folder.resolve())
    gl = world_from_camera_gl(_poses(row))
    frames = [{"file_path": f"{Path(prefix).as_posix()}/{name}", "transform_matrix": m.tolist(), "time": float(t)}
              for name, m, t in zip(_frame_names(row), gl, row["timestamps"])]
    doc = {"camera_model": "OPENCV", "w": int(row["width"]), "h": int(row["height"]),
           "fl_x": fx, "fl_y": fy, "cx": ccx, "cy": ccy, "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0,
           "orbit_clip_id": row["clip_id"], "frames": frames}
    path = folder / "transforms.json"
    path.write_text(json.dumps(doc, indent=2))
    return path


def export_rows(rows: Iterable[dict], to: str, out, root=None) -> list[Path]:
    """Export every row to ``out`` in format ``to``; returns the files or folders written.

    Layout: ``out/<clip_id>/{cameras,images,points3D}.txt`` (colmap), ``out/<clip_id>.txt`` (tum),
    ``out/<clip_id>/transforms.json`` (nerfstudio; ``file_path`` points into the row's
    ``frames_dir`` under ``root``: with ``root`` given, a row without an image folder raises
    ``OrbitFileNotFoundError``; without ``root``, into ``images/`` beside transforms.json).
    """
    if to not in FORMATS:
        raise InvalidInputError(f"export format must be one of {FORMATS}; got {to!r}")
    out = Path(out)
    written = []
    for row in rows:
        cid = row["clip_id"]
        if to == "colmap":
            written.append(write_colmap(row, out / cid))
        elif to == "tum":
            written.append(write_tum_row(row, out / f"{cid}.txt"))
        else:
            image_dir = _frames_folder(row, root) if root is not None else None
            written.append(write_nerfstudio(row, out / cid, image_dir=image_dir))
    return written


def _frames_folder(row, root) -> Path:
    """The clip's image folder under ``root``; refuse a clip built without one (``file_path`` would
    point at nothing)."""
    _check_frames([row], root)
    return Path(root) / row["frames_dir"]


def _check_frames(rows, root) -> None:
    """Refuse rows whose clip has no image folder under ``root`` (all of them named in one error)."""
    lacking = [r for r in rows if not r.get("frames_dir") or not (Path(root) / r["frames_dir"]).is_dir()]
    if not lacking:
        return

    ids = [r["clip_id"] for r in lacking]
    lost = [r for r in lacking if r.get("frames_dir")]
    what = (f"lost its image folder {Path(root) / lost[0]['frames_dir']}" if lost and len(ids) == 1 else
            "was built without image folders" if len(ids) == 1 else "were built without image folders (or lost them)")
    cmd = build_command(root, lacking[0]["release"], ids, format="frames")
    raise OrbitFileNotFoundError(
        f"clip{'s' * (len(ids) != 1)} {preview(ids)} of {root} {what}: nerfstudio's transforms.json names image "
        f"files (file_path); add them with `{cmd}` (decodes the built videos, not the sources), or export "
        "colmap / tum, which need no images")


def export(root, to: str, out=None, *, config: str | None = None, clip_ids: Iterable[str] | None = None) -> list[Path]:
    """Export the ground truth of clips built in the dataset folder ``root``.

    Args:
        root: folder written by ``orbit build``.
        to: "colmap", "tum" or "nerfstudio".
        out: output folder (default ``root/exports/<to>``).
        config: release name (default: the only one in the folder).
        clip_ids: only these clips (default all).

    Raises:
        NotABuildError: ``root`` is no build, or a clip of ``clip_ids`` is in the release but not
            built (the message gives the ``orbit build`` command that builds it).
        ReleaseLookupError: ``config`` is not built in ``root``, or a clip id is not in the release.
        OrbitFileNotFoundError: nerfstudio, and a clip has no image folder (``--format frames``).
    """
    root = Path(root)
    config, rows = built_rows(root, config, clip_ids)
    if to == "nerfstudio":
        _check_frames(rows, root)  # refuse before anything is written
    return export_rows(rows, to, Path(out) if out is not None else root / "exports" / to, root=root)
