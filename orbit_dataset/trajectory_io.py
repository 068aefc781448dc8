"""Camera trajectories: the :class:`Trajectory` container, file readers and
writers, and timestamp association (evo-compatible, plus ORBIT's fill rule).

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

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .conventions import quaternion_wxyz_to_xyzw
from .errors import (
    AssociationError,
    ConventionError,
    InvalidInputError,
    OrbitFileNotFoundError,
    TrajectoryFormatError,
)
from .rotations import (
    ORTHONORMAL_TOL,
    check_pose,
    invert_pose,
    nearest_rotation,
    pose_from_quaternion_translation,
    quaternion_translation_from_pose,
)

#: Trajectory formats the readers understand (``read_trajectory(format=...)``).
FORMATS = ("tum", "kitti", "euroc", "colmap", "npy")

#: Default time tolerance for associating timestamps, seconds (evo's default).
DEFAULT_MAX_DIFF = 0.01

PathLike = str | os.PathLike


# --------------------------------------------------------------------------- #
# The container
# --------------------------------------------------------------------------- #


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A timed sequence of camera poses.

    Attributes:
        timestamps: (N,) float64 seconds, finite and non-decreasing (duplicates
            are allowed: real estimates contain them). For formats without time
            these are frame indices or ``index / fps`` (see the module docstring).
        poses: (N, 4, 4) float64 ``world_from_camera`` rigid transforms, metres.
        name: free text (file name, method), used in messages only.

    The arrays are copied and made read-only. ``N = 0`` is allowed (a method
    that wrote an empty file); metrics need N >= 2.

    Raises:
        ConventionError: a pose is not finite, not rigid (rotation block not
            orthonormal within ``rotations.ORTHONORMAL_TOL``, or det -1), or has
            a wrong last row; the message gives the first bad index.
        InvalidInputError: wrong shapes, or timestamps not finite / decreasing.
    """

    timestamps: np.ndarray
    poses: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        label = f" of trajectory {self.name!r}" if self.name else ""
        poses = np.array(self.poses, dtype=np.float64)
        if poses.ndim != 3 or poses.shape[1:] != (4, 4):
            raise InvalidInputError(f"poses{label} must have shape (N, 4, 4); got {poses.shape}")
        stamps = np.array(self.timestamps, dtype=np.float64).reshape(-1) if np.ndim(self.timestamps) else None
        if stamps is None or stamps.shape != (len(poses),):
            raise InvalidInputError(
                f"timestamps{label} must have shape ({len(poses)},) to match the poses; "
                f"got {np.shape(self.timestamps)}"
            )
        bad = ~np.isfinite(stamps)
        if bad.any():
            raise InvalidInputError(f"timestamp{label} at index {int(np.argmax(bad))} is {stamps[bad][0]}")
        if len(stamps) > 1 and np.any(np.diff(stamps) < 0):
            i = int(np.argmax(np.diff(stamps) < 0))
            raise InvalidInputError(
                f"timestamps{label} must be non-decreasing; index {i + 1} ({stamps[i + 1]!r}) comes "
                f"after {stamps[i]!r}. Sort the poses by time first"
            )
        _check_poses(poses, f"pose{label}")
        poses.flags.writeable = False
        stamps.flags.writeable = False
        object.__setattr__(self, "poses", poses)
        object.__setattr__(self, "timestamps", stamps)

    @classmethod
    def _trusted(cls, timestamps: np.ndarray, poses: np.ndarray, name: str = "") -> "Trajectory":
        """Build without validation, from arrays derived from validated ones."""
        obj = object.__new__(cls)
        timestamps = np.asarray(timestamps, dtype=np.float64)
        poses = np.asarray(poses, dtype=np.float64)
        object.__setattr__(obj, "timestamps", timestamps)
        object.__setattr__(obj, "poses", poses)
        object.__setattr__(obj, "name", name)
        return obj

    @classmethod
    def from_positions_quaternions(cls, timestamps, positions, quaternions_xyzw, name: str = "") -> "Trajectory":
        """Build from (N,) times, (N, 3) camera centres and (N, 4) quaternions (x, y, z, w).

        Quaternions of any non-zero length are normalised; they describe the
        rotation block of ``world_from_camera``.
        """
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        quats = np.asarray(quaternions_xyzw, dtype=np.float64).reshape(-1, 4)
        if len(positions) == 0:
            return cls(np.zeros(0), np.zeros((0, 4, 4)), name)
        return cls(timestamps, pose_from_quaternion_translation(quats, positions), name)

    def __len__(self) -> int:
        return len(self.poses)

    @property
    def positions(self) -> np.ndarray:
        """(N, 3) camera centres in the world, metres (the translation column)."""
        return self.poses[:, :3, 3]

    @property
    def rotations(self) -> np.ndarray:
        """(N, 3, 3) ``world_from_camera`` rotation blocks."""
        return self.poses[:, :3, :3]

    def subset(self, indices) -> "Trajectory":
        """The poses at ``indices`` (int array or boolean mask), in that order."""
        idx = np.asarray(indices)
        stamps = self.timestamps[idx]
        if len(stamps) > 1 and np.any(np.diff(stamps) < 0):
            raise InvalidInputError("subset indices must keep the timestamps non-decreasing")
        return Trajectory._trusted(stamps, self.poses[idx], self.name)

    def with_timestamps(self, timestamps) -> "Trajectory":
        """The same poses with new (N,) timestamps (e.g. frame index -> seconds)."""
        return Trajectory(timestamps, self.poses, self.name)


def _check_poses(poses: np.ndarray, label: str) -> None:
    """check_pose on a stack, with the index of the first offender in the message."""
    if len(poses) == 0:
        return
    finite = np.isfinite(poses).all(axis=(1, 2))
    if not finite.all():
        i = int(np.argmin(finite))
        raise ConventionError(
            f"{label} at index {i} contains NaN or inf; drop those rows "
            "(readers: nonfinite='drop') so that the frame counts as dropped"
        )
    try:
        check_pose(poses, name=label)
    except ConventionError as exc:
        r = poses[:, :3, :3]
        err = np.abs(np.swapaxes(r, 1, 2) @ r - np.eye(3)).max(axis=(1, 2))
        det_err = np.abs(np.linalg.det(r) - 1.0)
        row_err = np.abs(poses[:, 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
        worst = int(np.argmax(np.maximum(np.maximum(err, det_err), row_err)))
        raise ConventionError(f"{exc} (first bad pose: index {worst})") from None


# --------------------------------------------------------------------------- #
# Readers
# --------------------------------------------------------------------------- #


def _open_lines(path: PathLike) -> tuple[Path, list[str]]:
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
            f"{path}:{lineno}: NaN or inf in a pose; pass nonfinite='drop' to treat such "
            "rows as dropped frames"
        )
    return ok


def _rigid_from_rows(top: np.ndarray, path: Path, orthonormalize: bool) -> np.ndarray:
    """(N, 3, 4) pose tops -> (N, 4, 4), optionally projecting the rotation on SO(3)."""
    poses = np.zeros((len(top), 4, 4))
    poses[:, :3, :] = top
    poses[:, 3, 3] = 1.0
    if orthonormalize and len(poses):
        poses[:, :3, :3] = nearest_rotation(poses[:, :3, :3])
    elif len(poses):
        r = poses[:, :3, :3]
        err = np.abs(np.swapaxes(r, 1, 2) @ r - np.eye(3)).max(axis=(1, 2))
        if err.max() > ORTHONORMAL_TOL:
            i = int(np.argmax(err))
            raise ConventionError(
                f"{path}: the rotation block of pose {i} is not orthonormal (max |R^T R - I| = "
                f"{err[i]:.2e}); the file may hold Sim(3) or scaled poses - pass "
                "orthonormalize=True to project rotations onto SO(3)"
            )
    return poses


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
        raise InvalidInputError(f"fps must be a positive number; got {fps!r}")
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
    path, lines = _open_lines(path)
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
        orthonormalize: project each rotation block onto SO(3) (for scaled or
            slightly non-orthonormal output) instead of raising.

    Returns:
        :class:`Trajectory`, poses (N, 4, 4).
    """
    path, lines = _open_lines(path)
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
    path, lines = _open_lines(path)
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
        t[ok], m[ok, 0:3], quaternion_wxyz_to_xyzw(m[ok, 3:7]), name=path.name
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
    path, lines = _open_lines(path)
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
    cam_from_world = pose_from_quaternion_translation(quaternion_wxyz_to_xyzw(m[:, 0:4]), m[:, 4:7])
    return Trajectory(_frame_times(idx, fps), invert_pose(cam_from_world), name=path.parent.name or path.name)


def read_numpy(path: PathLike, *, fps: float | None = None, nonfinite: str = "raise",
               orthonormalize: bool = False) -> Trajectory:
    """Read poses saved with numpy.

    ``.npy``: an (N, 4, 4) or (N, 3, 4) ``world_from_camera`` array; timestamps
    are the frame index (or index / ``fps``). ``.npz``: key ``poses`` as above and
    optional ``timestamps`` (N,) seconds.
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


def detect_format(path: PathLike) -> str:
    """Guess the format of ``path`` from its name and first data line.

    ``.csv`` -> euroc; ``.npy``/``.npz`` -> npy; a folder or ``images.txt`` ->
    colmap; other text -> tum (8 columns) or kitti (12 columns).
    """
    path = Path(path)
    if path.is_dir() or path.name == "images.txt":
        return "colmap"
    suffix = path.suffix.lower()
    if suffix in (".npy", ".npz"):
        return "npy"
    if suffix == ".csv":
        return "euroc"
    path, lines = _open_lines(path)
    for line in lines:
        s = line.strip()
        if s and not s.startswith("#"):
            n = len(s.split())
            if n == 8:
                return "tum"
            if n == 12:
                return "kitti"
            if "," in s:
                return "euroc"
            raise TrajectoryFormatError(
                f"{path}: cannot tell the format from a first row of {n} values "
                "(TUM has 8, KITTI 12); pass format="
            )
    return "tum"


def read_trajectory(path: PathLike, format: str | None = None, *, fps: float | None = None, **kwargs) -> Trajectory:
    """Read any supported trajectory file.

    Args:
        path: file (or COLMAP model folder).
        format: one of :data:`FORMATS`, or None to :func:`detect_format`.
        fps: frames per second for the formats numbered by frame index (kitti,
            colmap, npy without timestamps); ignored by tum and euroc, which
            carry their own time.
        kwargs: passed to the format's reader (``nonfinite``, ``orthonormalize``,
            ``frame_from_name``, ``timestamps``).
    """
    fmt = detect_format(path) if format is None else format.lower()
    readers = {"tum": read_tum, "kitti": read_kitti, "euroc": read_euroc,
               "colmap": read_colmap_images, "npy": read_numpy}
    if fmt not in readers:
        raise InvalidInputError(f"unknown trajectory format {format!r}; choose one of {', '.join(FORMATS)}")
    if fmt in ("kitti", "colmap", "npy"):
        kwargs["fps"] = fps
    try:
        return readers[fmt](path, **kwargs)
    except TypeError as exc:  # an option the chosen reader does not take
        raise InvalidInputError(f"{fmt} reader: {exc}") from None


def find_predictions(pred_dir: PathLike) -> dict[str, Path]:
    """Map clip id -> prediction path in a method's predictions folder.

    A clip's prediction is ``<clip_id>.txt`` (TUM or KITTI), ``<clip_id>.csv``,
    ``<clip_id>.npy``/``.npz``, or a folder ``<clip_id>/`` holding a COLMAP text
    model (``images.txt``, ``sparse/0/images.txt`` or ``0/images.txt``).
    Hidden files and other names are ignored.

    Raises:
        OrbitFileNotFoundError: ``pred_dir`` is not a folder.
        TrajectoryFormatError: two files claim the same clip id.
    """
    root = Path(pred_dir)
    if not root.is_dir():
        raise OrbitFileNotFoundError(f"predictions folder {str(root)!r} does not exist")
    found: dict[str, Path] = {}
    for entry in sorted(root.iterdir()):
        if entry.name.startswith("."):
            continue
        if entry.is_dir():
            if not any((entry / rel).is_file() for rel in ("images.txt", "sparse/0/images.txt", "0/images.txt")):
                continue
            clip = entry.name
        elif entry.suffix.lower() in (".txt", ".csv", ".npy", ".npz"):
            clip = entry.stem
        else:
            continue
        if clip in found:
            raise TrajectoryFormatError(
                f"{root}: clip {clip!r} has two predictions ({found[clip].name}, {entry.name}); keep one"
            )
        found[clip] = entry
    return found


# --------------------------------------------------------------------------- #
# Writers
# --------------------------------------------------------------------------- #


def write_tum(path: PathLike, trajectory: Trajectory) -> None:
    """Write ``timestamp tx ty tz qx qy qz qw`` rows (world_from_camera, w >= 0),
    17 significant digits so that a read gives the same numbers back."""
    q, t = (quaternion_translation_from_pose(trajectory.poses) if len(trajectory)
            else (np.zeros((0, 4)), np.zeros((0, 3))))
    table = np.concatenate([trajectory.timestamps[:, None], t, q], axis=1)
    np.savetxt(path, table, fmt="%.17g", header="timestamp tx ty tz qx qy qz qw", comments="# ")


def write_kitti(path: PathLike, trajectory: Trajectory) -> None:
    """Write the 3x4 top of each world_from_camera pose as 12 numbers a row
    (timestamps are not stored: row i is frame i)."""
    np.savetxt(path, trajectory.poses[:, :3, :].reshape(-1, 12), fmt="%.17g")


# --------------------------------------------------------------------------- #
# Association
# --------------------------------------------------------------------------- #


def matching_time_indices(stamps_1, stamps_2, max_diff: float = DEFAULT_MAX_DIFF,
                          offset_2: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """For each of ``stamps_1``, the nearest of ``stamps_2`` within ``max_diff``.

    A vectorised re-implementation of evo's ``sync.matching_time_indices``
    (sorted case), with the same tie rule: at equal distance the earlier stamp
    of ``stamps_2`` wins, and among duplicates of one stamp the last.

    Args:
        stamps_1: (N,) seconds.
        stamps_2: (M,) seconds, non-decreasing.
        max_diff: largest accepted ``|t1 - (t2 + offset_2)|``, seconds.
        offset_2: added to ``stamps_2`` before matching.

    Returns:
        (idx_1, idx_2): int arrays of equal length K; ``stamps_1[idx_1]`` is
        increasing in ``idx_1``; ``idx_2`` may repeat.
    """
    s1 = np.asarray(stamps_1, dtype=np.float64).reshape(-1)
    s2 = np.asarray(stamps_2, dtype=np.float64).reshape(-1) + offset_2
    if not (np.isfinite(max_diff) and max_diff >= 0):
        raise InvalidInputError(f"max_diff must be a non-negative number of seconds; got {max_diff!r}")
    if len(s1) == 0 or len(s2) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    if np.any(np.diff(s2) < 0):
        raise InvalidInputError("stamps_2 must be non-decreasing")
    inside = (s1 >= s2[0] - max_diff) & (s1 <= s2[-1] + max_diff)
    j = np.minimum(np.searchsorted(s2, s1, side="right"), len(s2) - 1)
    diff_ub = s2[j] - s1
    diff_lb = np.where(j > 0, s1 - s2[np.maximum(j - 1, 0)], np.inf)
    take_ub = (diff_ub <= max_diff) & (diff_ub < diff_lb)
    take_lb = ~take_ub & (diff_lb <= max_diff) & (diff_lb <= diff_ub)
    keep = inside & (take_ub | take_lb)
    best = np.where(take_ub, j, j - 1)
    return np.flatnonzero(keep), best[keep].astype(np.int64)


def associate(reference: Trajectory, estimate: Trajectory, *, max_diff: float = DEFAULT_MAX_DIFF,
              offset: float = 0.0) -> tuple[Trajectory, Trajectory]:
    """Pair poses by nearest timestamp, exactly as evo's ``associate_trajectories``.

    The shorter trajectory (the estimate when lengths are equal) keeps each pose
    that has a partner within ``max_diff``; the longer contributes its nearest
    pose (which may repeat). ``offset`` is added to the estimate's timestamps
    for matching only.

    Returns:
        (reference_matched, estimate_matched), each of length K, in
        correspondence: pose k of one goes with pose k of the other.

    Raises:
        AssociationError: no pair within ``max_diff``.
    """
    est_longer = len(estimate) > len(reference)
    short, long_ = (reference, estimate) if est_longer else (estimate, reference)
    i_short, i_long = matching_time_indices(short.timestamps, long_.timestamps, max_diff,
                                            offset if est_longer else -offset)
    if len(i_short) == 0:
        raise AssociationError(
            f"no timestamps of {estimate.name or 'the estimate'} ({_span(estimate)}) lie within "
            f"max_diff={max_diff} s of {reference.name or 'the reference'} ({_span(reference)}); "
            "check the time unit (seconds) and offset, or raise max_diff"
        )
    short_m, long_m = short.subset(i_short), long_.subset(i_long)
    return (short_m, long_m) if est_longer else (long_m, short_m)


def _span(traj: Trajectory) -> str:
    if len(traj) == 0:
        return "no poses"
    return f"{len(traj)} poses, t in [{traj.timestamps[0]:.6f}, {traj.timestamps[-1]:.6f}]"


@dataclass(frozen=True, eq=False)
class FrameMatch:
    """An estimate resampled on a clip's frames with the paper's fill rule.

    Attributes:
        trajectory: (F,) frame timestamps and (F, 4, 4) world_from_camera poses,
            one per frame.
        estimated: (F,) bool, True where the method reported this frame.
        source: (F,) int, index into the estimate of the pose used (reported
            or copied).
        n_estimated: frames the method reported.
        n_filled: frames filled by copying (``F - n_estimated``), including
            ``n_backfilled``.
        n_backfilled: frames before the first reported one, filled with that first
            estimate (the paper leaves this case open).
    """

    trajectory: Trajectory
    estimated: np.ndarray
    source: np.ndarray
    n_estimated: int
    n_filled: int
    n_backfilled: int


def match_to_frames(estimate: Trajectory, frame_timestamps, *, max_diff: float = DEFAULT_MAX_DIFF,
                    offset: float = 0.0) -> FrameMatch:
    """Put an estimate on a clip's frames and fill the frames it dropped.

    Each frame takes the nearest estimated pose within ``max_diff`` (evo's rule);
    an estimated pose serves at most one frame (the nearest in time, the earlier
    on a tie), so ``n_estimated`` counts real estimates. Then the paper's rule
    (sec. 3.5 and supplement B): a dropped frame copies the pose of the last
    earlier frame that has an estimate. Frames before the first estimate copy
    that first estimate (back-fill) and are counted in ``n_backfilled``.

    Args:
        estimate: the method's trajectory.
        frame_timestamps: (F,) non-decreasing frame times of the clip, same unit
            as ``estimate.timestamps``.
        max_diff: tolerance in seconds; keep it below half the frame interval.
        offset: added to the estimate's timestamps before matching.

    Raises:
        AssociationError: the estimate is empty or matches no frame (the clip
            then has no estimate and counts as failed).
    """
    frames = np.asarray(frame_timestamps, dtype=np.float64).reshape(-1)
    if len(frames) == 0:
        raise InvalidInputError("frame_timestamps is empty")
    if not np.all(np.isfinite(frames)) or np.any(np.diff(frames) < 0):
        raise InvalidInputError("frame_timestamps must be finite and non-decreasing")
    i_frame, i_est = matching_time_indices(frames, estimate.timestamps, max_diff, offset)
    if len(i_frame) == 0:
        raise AssociationError(
            f"{estimate.name or 'the estimate'} ({_span(estimate)}) has no pose within "
            f"max_diff={max_diff} s of the {len(frames)} frames (t in [{frames[0]:.6f}, {frames[-1]:.6f}]); "
            "check the time unit and offset"
        )
    if len(i_est) > 1 and np.any(np.diff(i_est) == 0):
        # One estimate matched several frames: keep the nearest frame (earlier on ties).
        dt = np.abs(frames[i_frame] - (estimate.timestamps[i_est] + offset))
        order = np.lexsort((i_frame, dt, i_est))
        first = np.ones(len(order), dtype=bool)
        first[1:] = i_est[order][1:] != i_est[order][:-1]
        keep = np.sort(order[first])
        i_frame, i_est = i_frame[keep], i_est[keep]
    n = len(frames)
    estimated = np.zeros(n, dtype=bool)
    estimated[i_frame] = True
    src_at = np.full(n, -1, dtype=np.int64)
    src_at[i_frame] = i_est
    last = np.maximum.accumulate(np.where(estimated, np.arange(n), -1))
    n_back = int(i_frame[0])
    last[:n_back] = i_frame[0]
    source = src_at[last]
    traj = Trajectory._trusted(frames, estimate.poses[source], estimate.name)
    n_est = int(estimated.sum())
    return FrameMatch(traj, estimated, source, n_est, n - n_est, n_back)


__all__ = [
    "DEFAULT_MAX_DIFF", "FORMATS", "FrameMatch", "Trajectory", "associate", "detect_format",
    "find_predictions", "frame_index_from_name", "match_to_frames", "matching_time_indices",
    "read_colmap_images", "read_euroc", "read_kitti", "read_numpy", "read_trajectory", "read_tum",
    "write_kitti", "write_tum",
]
