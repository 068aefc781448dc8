"""Trajectory file readers, one per format (part of :mod:`orbit_dataset.trajectories`).

Conventions (declared in :mod:`orbit_dataset.conventions`): poses are
``world_from_camera`` 4x4 matrices in metres; timestamps are seconds (float64);
quaternions are (x, y, z, w). Formats that store something else are converted on
read and write:

========  ==================================================  ==========================
format    layout                                              conversion on read
========  ==================================================  ==========================
tum       ``timestamp tx ty tz qx qy qz qw`` (space)          none (world_from_camera)
kitti     12 numbers per row: the 3x4 top of the pose        none; timestamps = frame
                                                              index (or index / fps)
euroc     ``t[ns], px, py, pz, qw, qx, qy, qz, ...`` (comma)  ns -> s, (w,x,y,z) -> (x,y,z,w)
colmap    ``images.txt``: ``ID QW QX QY QZ TX TY TZ CAM NAME``  cam_from_world -> inverse;
          then one POINTS2D line per image                    NAME -> frame index
npy       ``.npy`` (N, 4, 4) or (N, 3, 4); ``.npz`` with      none; timestamps from the
          ``poses`` and optional ``timestamps``               file or the frame index
========  ==================================================  ==========================

Formats without timestamps (KITTI, COLMAP, ``.npy``) number poses by frame index:
their timestamps are ``index / fps`` when ``fps`` is given, else the index itself
(as float64), so match them against frame indices (``np.arange(n_frames)``) or
pass the clip's ``fps``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Callable

import numpy as np

from orbit_dataset.conventions import REFLECTION_ADVICE, quaternion_xyzw_from_wxyz
from orbit_dataset.errors import (
    ConventionError,
    InvalidInputError,
    OrbitFileNotFoundError,
    TrajectoryFormatError,
)
from orbit_dataset.geometry.rotations import (
    invert_pose,
    nearest_rotation,
    pose_from_quaternion_translation,
    rigid_defect,
)
from orbit_dataset.messages import show_value
from orbit_dataset.trajectories.container import PathLike, Trajectory

#: The advice of a NaN/inf / a non-orthonormal error, for the library and the command line.
NONFINITE_HINT = "pass nonfinite='drop' (`orbit metrics --nonfinite drop`)"
ORTHONORMALIZE_HINT = "pass orthonormalize=True (`orbit metrics --orthonormalize`)"


def open_lines(path: PathLike) -> tuple[Path, list[str]]:
    path = Path(path)
    if not path.is_file():
        raise OrbitFileNotFoundError(f"trajectory file {str(path)!r} does not exist")
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError as exc:
        raise TrajectoryFormatError(f"{path}: not a text file ({exc})") from None
    return path, text.splitlines()


def _numeric_rows(path: Path, lines: list[str], n_cols: int, layout: str) -> tuple[np.ndarray, list[int]]:
    """Parse non-comment, non-blank, whitespace-separated lines into an (M, n_cols)
    float array and their line numbers; errors name the bad line."""
    data = [(lineno, s) for lineno, s in ((i, ln.strip()) for i, ln in enumerate(lines, start=1))
            if s and not s.startswith("#")]
    # Fast path: one C-level conversion of every field (the same floats as float()).
    parts = [s.split() for _, s in data]
    if all(len(p) == n_cols for p in parts):
        try:
            values = np.array([x for p in parts for x in p], dtype=np.float64)
            return values.reshape(-1, n_cols), [lineno for lineno, _ in data]
        except ValueError:
            pass  # the slow path below names the bad line
    rows, numbers = [], []
    for lineno, line in enumerate(lines, start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split()
        if len(parts) != n_cols:
            raise TrajectoryFormatError(
                f"{path}:{lineno}: expected {n_cols} values ({layout}); got {len(parts)}: {s[:80]!r}"
            )
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            raise TrajectoryFormatError(f"{path}:{lineno}: not a number in {s[:80]!r} ({layout})") from None
        numbers.append(lineno)
    return np.array(rows, dtype=np.float64).reshape(-1, n_cols), numbers


def _handle_nonfinite(values: np.ndarray, path: Path, linenos: list[int], nonfinite: str) -> np.ndarray:
    """Rows (M, k) with NaN/inf: raise (default) or drop them."""
    if nonfinite not in ("raise", "drop"):
        raise InvalidInputError(f"nonfinite must be 'raise' or 'drop'; got {nonfinite!r}")
    ok = np.isfinite(values).all(axis=1)
    if ok.all():
        return ok
    if nonfinite == "raise":
        lineno = linenos[int(np.argmin(ok))] if linenos else int(np.argmin(ok))
        raise TrajectoryFormatError(
            f"{path}:{lineno}: NaN or inf in a pose; {NONFINITE_HINT} to treat such "
            "rows as dropped frames"
        )
    return ok


def _rigid_from_rows(top: np.ndarray, path: Path, orthonormalize: bool) -> np.ndarray:
    """(N, 3, 4) pose tops -> (N, 4, 4), optionally projecting the rotation on SO(3).

    Only a block that is a rotation times a uniform scale ``s > 0`` (a Sim(3) export),
    up to :data:`ROTATION_SHAPE_TOL`, is projected; a reflection (det < 0) or a block with
    unequal singular values is refused in both modes, because projecting it would score a
    different rotation than the method meant.
    """
    poses = np.zeros((len(top), 4, 4))
    poses[:, :3, :] = top
    poses[:, 3, 3] = 1.0
    if not len(poses):
        return poses
    r = poses[:, :3, :3]
    _check_rotation_blocks(r, path)
    if orthonormalize:
        poses[:, :3, :3] = nearest_rotation(r)
    else:
        defect = rigid_defect(r)
        if defect is not None:
            raise ConventionError(
                f"{path}: the rotation block of pose {defect.index} is not orthonormal (max |R^T R - I| = "
                f"{defect.orthonormal_error:.2e}); the file may hold Sim(3) or scaled poses - {ORTHONORMALIZE_HINT} "
                "to project rotations onto SO(3)"
            )
    return poses


#: Largest relative spread ``(s_max - s_min) / s_max`` of a rotation block's singular values
#: that still counts as a (uniformly scaled) rotation; larger is a shear or a non-uniform scale.
ROTATION_SHAPE_TOL = 1e-2


def _check_rotation_blocks(r: np.ndarray, path: Path) -> None:
    """Refuse (N, 3, 3) blocks that are no rotation up to a uniform scale, naming the first."""
    det = np.linalg.det(r)
    if np.any(det < 0):
        i = int(np.argmax(det < 0))
        raise ConventionError(f"{path}: the rotation block of pose {i} has determinant {float(det[i]):.3g} < 0: "
                              f"{REFLECTION_ADVICE}")
    sv = np.linalg.svd(r, compute_uv=False)
    spread = (sv[:, 0] - sv[:, -1]) / np.maximum(sv[:, 0], np.finfo(float).tiny)
    bad = (spread > ROTATION_SHAPE_TOL) | (sv[:, 0] <= 1e-12)
    if np.any(bad):
        i = int(np.argmax(bad))
        values = ", ".join(f"{float(v):.4g}" for v in sv[i])
        raise ConventionError(
            f"{path}: the rotation block of pose {i} is not a rotation: its singular values are ({values}), "
            f"not equal (a shear or a non-uniform scale; a rotation, or a uniformly scaled one from a Sim(3) "
            f"export, has three equal ones, within {ROTATION_SHAPE_TOL:g}). Write the 3x3 rotation of "
            "world_from_camera in the first three columns of each pose"
        )


def _index_timestamps(n: int, timestamps, fps: float | None, what: str) -> np.ndarray:
    if timestamps is not None:
        t = np.asarray(timestamps, dtype=np.float64).reshape(-1)
        if t.shape != (n,):
            raise InvalidInputError(f"{what}: got {len(t)} timestamps for {n} poses")
        return t
    return _frame_times(np.arange(n, dtype=np.float64), fps)


def _frame_times(index: np.ndarray, fps: float | None) -> np.ndarray:
    if fps is None:
        return index.astype(np.float64)
    if not (np.isfinite(fps) and fps > 0):
        raise InvalidInputError(f"fps must be a positive number; got {show_value(fps)}")
    return index.astype(np.float64) / float(fps)


def read_tum(path: PathLike, *, nonfinite: str = "raise") -> Trajectory:
    """Read a TUM trajectory: one ``timestamp tx ty tz qx qy qz qw`` row per pose.

    ``#`` lines and blank lines are skipped. Quaternions of any non-zero length
    are normalised. The pose is ``world_from_camera`` (TUM's convention), metres.

    Args:
        path: text file.
        nonfinite: ``'raise'`` (default) or ``'drop'`` rows holding NaN/inf.

    Returns:
        :class:`Trajectory` with (N,) timestamps in seconds and (N, 4, 4) poses.

    Raises:
        OrbitFileNotFoundError, TrajectoryFormatError (line number in the message),
        ConventionError (zero-length quaternion).
    """
    path, lines = open_lines(path)
    m, linenos = _numeric_rows(path, lines, 8, "TUM: timestamp tx ty tz qx qy qz qw")
    ok = _handle_nonfinite(m, path, linenos, nonfinite)
    m = m[ok]
    zero = np.linalg.norm(m[:, 4:8], axis=1) < 1e-12
    if zero.any():
        raise TrajectoryFormatError(f"{path}:{np.asarray(linenos)[ok][np.argmax(zero)]}: zero-length quaternion")
    return Trajectory.from_positions_quaternions(m[:, 0], m[:, 1:4], m[:, 4:8], name=path.name)


def read_kitti(path: PathLike, *, timestamps=None, fps: float | None = None, nonfinite: str = "raise",
               orthonormalize: bool = False) -> Trajectory:
    """Read a KITTI pose file: the 3x4 top of ``world_from_camera``, 12 numbers a row.

    Args:
        path: text file; row i is frame i.
        timestamps: optional (N,) seconds; default: frame index / ``fps``, or the
            frame index when ``fps`` is None.
        fps: frames per second used to turn indices into seconds.
        nonfinite: ``'raise'`` or ``'drop'`` (a dropped row keeps its index).
        orthonormalize: project each rotation block onto SO(3) (for uniformly scaled,
            Sim(3)-style, or slightly non-orthonormal output) instead of raising. A
            reflection (det < 0) or a block with unequal singular values always raises
            ConventionError.

    Returns:
        :class:`Trajectory`, poses (N, 4, 4).
    """
    path, lines = open_lines(path)
    m, linenos = _numeric_rows(path, lines, 12, "KITTI: r00 r01 r02 tx r10 r11 r12 ty r20 r21 r22 tz")
    t = _index_timestamps(len(m), timestamps, fps, str(path))
    ok = _handle_nonfinite(m, path, linenos, nonfinite)
    poses = _rigid_from_rows(m[ok].reshape(-1, 3, 4), path, orthonormalize)
    return Trajectory(t[ok], poses, name=path.name)


def _parse_euroc_ns(token: str, path: Path, lineno: int) -> tuple[int, float]:
    try:
        return int(token), 0.0
    except ValueError:
        try:
            return 0, float(token)
        except ValueError:
            raise TrajectoryFormatError(f"{path}:{lineno}: timestamp {token!r} is not a number (EuRoC: ns)") from None


def read_euroc(path: PathLike, *, nonfinite: str = "raise") -> Trajectory:
    """Read a EuRoC ground-truth csv (``state_groundtruth_estimate0/data.csv``).

    Columns: ``#timestamp [ns], p_RS_R_x, p_RS_R_y, p_RS_R_z, q_RS_w, q_RS_x,
    q_RS_y, q_RS_z, ...`` (extra columns ignored). The timestamp is converted
    from integer nanoseconds to seconds exactly (integer split, not a float
    division of a 19-digit number); the quaternion is reordered from (w, x, y, z)
    to (x, y, z, w). The pose is the body (``S``) in the world ``R``:
    ``world_from_camera`` in this package's terms.
    """
    path, lines = open_lines(path)
    stamps, rows, linenos = [], [], []
    for lineno, line in enumerate(lines, start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = [p.strip() for p in s.split(",")]
        if len(parts) < 8:
            raise TrajectoryFormatError(
                f"{path}:{lineno}: expected at least 8 comma-separated values "
                f"(EuRoC: t[ns], px, py, pz, qw, qx, qy, qz); got {len(parts)}"
            )
        ns, sec = _parse_euroc_ns(parts[0], path, lineno)
        stamps.append(ns // 1_000_000_000 + (ns % 1_000_000_000) * 1e-9 if not sec else sec * 1e-9)
        try:
            rows.append([float(p) for p in parts[1:8]])
        except ValueError:
            raise TrajectoryFormatError(f"{path}:{lineno}: not a number in {s[:80]!r}") from None
        linenos.append(lineno)
    m = np.array(rows, dtype=np.float64).reshape(-1, 7)
    t = np.array(stamps, dtype=np.float64)
    ok = _handle_nonfinite(m, path, linenos, nonfinite)
    return Trajectory.from_positions_quaternions(
        t[ok], m[ok, 0:3], quaternion_xyzw_from_wxyz(m[ok, 3:7]), name=path.name
    )


_DIGITS = re.compile(r"(\d+)")


def frame_index_from_name(name: str) -> int:
    """Default COLMAP image-name -> frame-index map: the last run of digits in the
    file's stem (``'clip/frame_000123.jpg'`` -> 123).

    Raises:
        TrajectoryFormatError: the stem has no digits (pass ``frame_from_name``).
    """
    stem = Path(name).stem
    found = _DIGITS.findall(stem)
    if not found:
        raise TrajectoryFormatError(
            f"image name {name!r} has no digits to number its frame; pass "
            "frame_from_name=callable(name) -> int"
        )
    return int(found[-1])


def _colmap_images_file(path: Path) -> Path:
    if path.is_dir():
        for rel in ("images.txt", "sparse/0/images.txt", "0/images.txt", "sparse/images.txt"):
            if (path / rel).is_file():
                return path / rel
        raise OrbitFileNotFoundError(
            f"no images.txt in {str(path)!r} (looked for images.txt, sparse/0/images.txt, 0/images.txt); "
            "export the model as text with `colmap model_converter --output_type TXT`"
        )
    return path


def read_colmap_images(path: PathLike, *, frame_from_name: Callable[[str], int] | None = None,
                       fps: float | None = None, nonfinite: str = "raise") -> Trajectory:
    """Read the registered images of a COLMAP text model (``images.txt``).

    Each image takes two lines: ``IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME``
    and its POINTS2D line (possibly empty). COLMAP stores ``cam_from_world``
    with a (w, x, y, z) quaternion; it is reordered and inverted on read.

    Args:
        path: ``images.txt``, or a model folder holding it (also ``sparse/0``).
        frame_from_name: image NAME -> frame index (int). Default:
            :func:`frame_index_from_name` (last digits of the stem).
        fps: when given, timestamps are ``index / fps`` seconds; else the index.
        nonfinite: ``'raise'`` or ``'drop'``.

    Returns:
        :class:`Trajectory` sorted by frame index; images COLMAP did not register
        are simply absent (they become dropped frames when matched to a clip).

    Raises:
        TrajectoryFormatError: malformed line, or two images with one frame index.
    """
    path = _colmap_images_file(Path(path))
    path, lines = open_lines(path)
    to_index = frame_from_name or frame_index_from_name
    data = [(n, line) for n, line in enumerate(lines, start=1) if not line.lstrip().startswith("#")]
    index, rows, linenos, names = [], [], [], []
    for k in range(0, len(data), 2):  # image line, then its POINTS2D line
        lineno, line = data[k]
        parts = line.split()
        if not parts:
            if all(not rest.strip() for _, rest in data[k:]):
                break
            raise TrajectoryFormatError(f"{path}:{lineno}: empty line where an image line was expected")
        if len(parts) < 10:
            raise TrajectoryFormatError(
                f"{path}:{lineno}: expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME; got {line[:80]!r}"
            )
        try:
            rows.append([float(p) for p in parts[1:8]])
        except ValueError:
            raise TrajectoryFormatError(f"{path}:{lineno}: not a number in {line[:80]!r}") from None
        name = " ".join(parts[9:])
        try:
            index.append(int(to_index(name)))
        except TrajectoryFormatError as exc:
            raise TrajectoryFormatError(f"{path}:{lineno}: {exc}") from None
        names.append(name)
        linenos.append(lineno)
    m = np.array(rows, dtype=np.float64).reshape(-1, 7)
    idx = np.array(index, dtype=np.int64)
    ok = _handle_nonfinite(m, path, linenos, nonfinite)
    m, idx = m[ok], idx[ok]
    order = np.argsort(idx, kind="stable")
    m, idx = m[order], idx[order]
    dup = np.flatnonzero(np.diff(idx) == 0)
    if len(dup):
        raise TrajectoryFormatError(f"{path}: two images map to frame {idx[dup[0]]}; pass a frame_from_name that "
                                    "tells them apart")
    if len(m) == 0:
        return Trajectory(np.zeros(0), np.zeros((0, 4, 4)), name=path.name)
    cam_from_world = pose_from_quaternion_translation(quaternion_xyzw_from_wxyz(m[:, 0:4]), m[:, 4:7])
    return Trajectory(_frame_times(idx, fps), invert_pose(cam_from_world), name=path.parent.name or path.name)


def read_numpy(path: PathLike, *, fps: float | None = None, nonfinite: str = "raise",
               orthonormalize: bool = False) -> Trajectory:
    """Read poses saved with numpy.

    ``.npy``: an (N, 4, 4) or (N, 3, 4) ``world_from_camera`` array; timestamps
    are the frame index (or index / ``fps``). ``.npz``: key ``poses`` as above and
    optional ``timestamps`` (N,) seconds. ``nonfinite`` and ``orthonormalize`` are
    those of :func:`read_kitti` (reflections and non-uniform scales always raise).
    """
    path = Path(path)
    if not path.is_file():
        raise OrbitFileNotFoundError(f"trajectory file {str(path)!r} does not exist")
    try:
        loaded = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise TrajectoryFormatError(f"{path}: not a numpy .npy/.npz file ({exc})") from None
    stamps = None
    if isinstance(loaded, np.lib.npyio.NpzFile):
        with loaded:
            if "poses" not in loaded.files:
                raise TrajectoryFormatError(f"{path}: .npz must hold 'poses' (N, 4, 4); has {loaded.files}")
            poses = np.asarray(loaded["poses"], dtype=np.float64)
            if "timestamps" in loaded.files:
                stamps = np.asarray(loaded["timestamps"], dtype=np.float64)
    else:
        poses = np.asarray(loaded, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] not in ((4, 4), (3, 4)):
        raise TrajectoryFormatError(f"{path}: poses must have shape (N, 4, 4) or (N, 3, 4); got {poses.shape}")
    if poses.shape[1] == 4 and len(poses):
        last = np.abs(poses[:, 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max()
        if last > 1e-9:
            raise ConventionError(f"{path}: poses must have last row (0, 0, 0, 1)")
    t = _index_timestamps(len(poses), stamps, fps, str(path))
    ok = _handle_nonfinite(np.concatenate([poses.reshape(len(poses), -1), t[:, None]], axis=1),
                           path, [], nonfinite)
    return Trajectory(t[ok], _rigid_from_rows(poses[ok, :3, :], path, orthonormalize), name=path.name)
