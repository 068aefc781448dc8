"""``cmd:'...'``: run any external program on a clip and read its poses back.

For each clip the runner gives the program, in its working folder ``PRED/<run>/.work/<clip>/``:

=================  ==============================================================================
placeholder / env  what it is
=================  ==============================================================================
``{frames}``       folder of the given frames, ``000000.png ...`` (named by clip frame index)
``{K}``            ``K.txt``: the 3x3 K, project convention (pixel centres at integers)
``{cameras}``      ``cameras.txt``: COLMAP camera ``1 PINHOLE W H fx fy cx+0.5 cy+0.5``
``{intrinsics}``   ``intrinsics.json``: ``K``, ``fx fy cx cy`` (ours), ``colmap_cx colmap_cy``, ``width height``
``{timestamps}``   ``timestamps.txt``: ``name timestamp`` per given frame (clip time, seconds)
``{out}``          where to write the poses (default ``poses.txt``; ``--output NAME`` changes it)
``{work}``         the working folder (also the program's current directory)
=================  ==============================================================================

Each placeholder is also an environment variable ``ORBIT_FRAMES``, ``ORBIT_K``, ``ORBIT_CAMERAS``,
``ORBIT_INTRINSICS``, ``ORBIT_TIMESTAMPS``, ``ORBIT_OUT``, ``ORBIT_WORK`` (plus ``ORBIT_CLIP``).
Values are shell-quoted when substituted.

The output is read with :mod:`orbit_dataset.trajectories` (format detected, or ``output_format``):
poses are ``world_from_camera`` (OpenCV axes, any world frame and scale). TUM rows carry clip times;
KITTI rows and ``.npy`` poses are numbered by *given* frame (row i = i-th frame of ``{frames}``);
a COLMAP text model and nerfstudio ``transforms.json`` (OpenGL axes) name the images, whose
digits are the clip frame index. Frames the program left out are dropped frames.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shlex
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orbit_dataset.baselines.protocol import ClipFrames, MethodOutput
from orbit_dataset.conventions import colmap_principal_point
from orbit_dataset.errors import BaselineError, InvalidInputError
from orbit_dataset.trajectories.files import FORMATS, detect_format, read_trajectory

#: ``{name}`` placeholders of a command line (other braces are left alone).
PLACEHOLDER = re.compile(r"\{(frames|K|cameras|intrinsics|timestamps|out|work)\}")
#: Tail of the program's log kept in a failure reason.
LOG_TAIL = 2000


def write_inputs(frames: ClipFrames, K: np.ndarray, timestamps: np.ndarray, work: Path) -> dict[str, Path]:
    """Write K.txt, cameras.txt, intrinsics.json and timestamps.txt into ``work``; returns their paths."""
    work.mkdir(parents=True, exist_ok=True)
    K = np.asarray(K, dtype=np.float64)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    ccx, ccy = colmap_principal_point(cx, cy)
    paths = {"K": work / "K.txt", "cameras": work / "cameras.txt", "intrinsics": work / "intrinsics.json",
             "timestamps": work / "timestamps.txt"}
    np.savetxt(paths["K"], K, fmt="%.17g", header="K, pixel centres at integer coordinates (COLMAP cx = cx + 0.5)")
    paths["cameras"].write_text("# CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[] (COLMAP pixel convention)\n"
                                f"1 PINHOLE {frames.width} {frames.height} {fx:.17g} {fy:.17g} {ccx:.17g} {ccy:.17g}\n")
    paths["intrinsics"].write_text(json.dumps({
        "K": K.tolist(), "fx": fx, "fy": fy, "cx": cx, "cy": cy, "colmap_cx": ccx, "colmap_cy": ccy,
        "width": frames.width, "height": frames.height,
        "convention": "K: pixel centres at integer coordinates; colmap_cx/cy = cx/cy + 0.5"}, indent=1))
    paths["timestamps"].write_text("".join(f"{n} {t:.17g}\n" for n, t in zip(frames.names, timestamps)))
    return paths


def poses_from_trajectory(traj, fmt: str, frames: ClipFrames, timestamps: np.ndarray, *,
                          seconds: bool | None = None) -> np.ndarray:
    """(T, 4, 4) poses per given frame (NaN where absent) from a trajectory read in format ``fmt``
    (``seconds``: the trajectory carries clip times; default: TUM / EuRoC do)."""
    n = len(frames)
    poses = np.full((n, 4, 4), np.nan)
    if len(traj) == 0:
        return poses
    seconds = fmt in ("tum", "euroc") if seconds is None else seconds
    if fmt in ("kitti", "npy") and not seconds:
        pos = np.round(traj.timestamps).astype(np.int64)  # row index = position among the given frames
    elif fmt in ("colmap", "nerfstudio"):
        where = {int(i): k for k, i in enumerate(frames.frame_indices)}
        pos = np.array([where.get(int(round(t)), -1) for t in traj.timestamps], dtype=np.int64)
    else:  # timestamps in clip seconds: nearest given frame within half a frame interval
        ts = np.asarray(timestamps, dtype=np.float64)
        step = np.min(np.diff(ts)) if n > 1 else 1.0
        k = np.clip(np.searchsorted(ts, traj.timestamps), 1, max(n - 1, 1)) if n > 1 else np.zeros(len(traj), int)
        if n > 1:
            k = np.where(np.abs(ts[k - 1] - traj.timestamps) <= np.abs(ts[k] - traj.timestamps), k - 1, k)
        pos = np.where(np.abs(ts[k] - traj.timestamps) <= 0.49 * step, k, -1)
    ok = (pos >= 0) & (pos < n)
    poses[pos[ok]] = traj.poses[ok]
    return poses


@dataclass(frozen=True)
class CommandMethod:
    """An external program as a :class:`~orbit_dataset.baselines.protocol.Method`.

    Attributes:
        command: shell command line with the placeholders of the module docstring.
        run_name: run folder name (default ``cmd-<8 hex of the command>``).
        output: file (or folder) name the program writes its poses to, in the working folder.
        output_format: one of :data:`orbit_dataset.trajectories.FORMATS`, or None to detect it.
    """

    command: str
    run_name: str | None = None
    output: str = "poses.txt"
    output_format: str | None = None

    def __post_init__(self):
        if not self.command.strip():
            raise InvalidInputError("cmd: needs a command line, e.g. cmd:'python my_method.py {frames} {K} {out}'")
        if self.output_format is not None and self.output_format not in FORMATS:
            raise InvalidInputError(f"output format must be one of {FORMATS}; got {self.output_format!r}")
        if "/" in self.output or self.output.startswith("."):
            raise InvalidInputError(f"--output must be a plain file name in the working folder; got {self.output!r}")

    @property
    def name(self) -> str:
        return self.run_name or "cmd-" + hashlib.sha256(self.command.encode()).hexdigest()[:8]

    def options(self) -> dict:
        return {"method": "cmd", "command": self.command, "output": self.output, "output_format": self.output_format}

    def __call__(self, frames: ClipFrames, K: np.ndarray, timestamps: np.ndarray, *, work_dir: Path,
                 timeout: float | None = None) -> MethodOutput:
        work = Path(work_dir).resolve()
        paths = write_inputs(frames, K, timestamps, work)
        out = work / self.output
        if out.is_file():
            out.unlink()
        values = {"frames": frames.folder.resolve(), "work": work, "out": out, **paths}
        line = PLACEHOLDER.sub(lambda m: shlex.quote(str(values[m.group(1)])), self.command)
        env = {**os.environ, "ORBIT_CLIP": frames.clip_id,
               **{f"ORBIT_{k.upper()}": str(v) for k, v in values.items()}}
        log = work / "log.txt"
        with open(log, "wb") as fh:
            try:
                rc = subprocess.run(line, shell=True, cwd=work, env=env, stdout=fh, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, timeout=timeout).returncode
            except subprocess.TimeoutExpired:
                raise BaselineError(f"clip {frames.clip_id!r}: command timed out after {timeout} s") from None
        tail = log.read_bytes()[-LOG_TAIL:].decode("utf-8", "replace")
        info = {"command_line": line, "returncode": rc, "log": str(log)}
        if rc != 0:
            raise BaselineError(f"clip {frames.clip_id!r}: command exited with status {rc}; "
                                f"its output ends with: {tail.strip()[-500:]!r} (full log {log})")
        if not out.exists():
            raise BaselineError(f"clip {frames.clip_id!r}: the command wrote no {out} (write the poses to {{out}} / "
                                f"$ORBIT_OUT, or name the file with --output); its log: {log}")
        fmt = self.output_format or detect_format(out)
        traj = read_trajectory(out, fmt, nonfinite="drop", **({"orthonormalize": True}
                                                               if fmt in ("kitti", "npy", "nerfstudio") else {}))
        info["output_format"] = fmt
        seconds = fmt in ("tum", "euroc") or (fmt == "npy" and out.suffix.lower() == ".npz"
                                              and "timestamps" in np.load(out).files)
        poses = poses_from_trajectory(traj, fmt, frames, timestamps, seconds=seconds)
        info["registered"] = int(np.isfinite(poses[:, 0, 0]).sum())
        return MethodOutput(poses, info)


__all__ = ["CommandMethod", "poses_from_trajectory", "write_inputs"]
