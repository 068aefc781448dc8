"""PNG figures of an :class:`~orbit_dataset.evaluation.report.EvalReport` (``orbit eval --plots``).

* :func:`plot_failure_sweep`: failure rate (%) against the ATE threshold, one curve per
  method (the paper's ATE-distribution figure); a clip without an estimate, or with a
  constant one, fails at every threshold.
* :func:`plot_rotation_rpe_r`: mean RPE-R per rotation pattern, one bar per method (the
  paper's rotation-pattern figure).
* :func:`plot_clip_trajectories`: per clip, a top view of the GT camera centres and each
  method's Sim(3)-aligned estimate (the alignment ATE uses).

Top view: the GT centres are centred and projected on their two largest principal axes
(eigenvectors of their 3x3 covariance with the two largest eigenvalues), so the plane
follows the path whatever the world frame. Axis 1 is oriented along the travel (positive
component of last minus first centre), axis 2 so that axis1 x axis2 points along the GT
cameras' mean up direction (camera -y in the world): the path is seen from above.
The estimates are projected on the same axes.

Matplotlib is optional (``pip install 'orbit-dataset[plot]'``); figures are drawn with
``matplotlib.figure.Figure`` on the Agg canvas (no pyplot, no display needed).
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Iterable

import numpy as np

from orbit_dataset.errors import InvalidInputError, MissingDependencyError
from orbit_dataset.evaluation.scoring import failure_sweep
from orbit_dataset.files import atomic_write_bytes
from orbit_dataset.views.motion import MODES

SWEEP_NAME = "ate_sweep.png"
ROTATION_NAME = "rotation_rpe_r.png"
TRAJECTORY_DIR = "trajectories"


def require_matplotlib():
    """(Figure, FigureCanvasAgg), or :class:`MissingDependencyError` saying what to install."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # lazy: heavy optional dependency
        from matplotlib.figure import Figure  # lazy: heavy optional dependency
    except ImportError:
        raise MissingDependencyError(
            "eval plots need matplotlib, which is not installed; install it with "
            "pip install 'orbit-dataset[plot]' (or drop --plots)") from None
    return Figure, FigureCanvasAgg


def _new_figure(size):
    Figure, FigureCanvasAgg = require_matplotlib()
    fig = Figure(figsize=size, constrained_layout=True)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return atomic_write_bytes(path, buf.getvalue())


def _subtitle(report) -> str:
    rel = report.release
    return (f"{rel['name']} {rel['version']}, split {report.split or 'all'}, {len(report.evaluated)} clips "
            f"(signature {report.signature[:12]})")


def plot_failure_sweep(report, path, thresholds=None) -> Path:
    """Failure % vs ATE threshold (m), one curve per method; the report's ATE threshold is
    drawn as a dotted line. ``thresholds`` default: 0-3 m in 301 steps."""

    sweep = report.sweep if thresholds is None else failure_sweep(report.results, thresholds)
    fig = _new_figure((6.4, 4.2))
    ax = fig.subplots()
    for method, rates in sweep.rates.items():
        ax.plot(sweep.thresholds, rates, label=method, linewidth=1.6)
    if report.thresholds.ate is not None:
        ax.axvline(report.thresholds.ate, color="0.4", linestyle=":", linewidth=1,
                   label=f"ATE threshold {report.thresholds.ate:g} m")
    ax.set_xlim(float(sweep.thresholds[0]), float(sweep.thresholds[-1]))
    ax.set_ylim(-2, 102)
    ax.set_xlabel("ATE threshold (m)")
    ax.set_ylabel("failure rate (%)")
    ax.set_title("Failure rate vs ATE threshold\n" + _subtitle(report), fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    return _save(fig, path)


def plot_rotation_rpe_r(report, path) -> Path:
    """Mean RPE-R per rotation pattern, grouped bars (one per method); '-' where none."""

    table = report.rotation
    groups = [g for g in MODES if g in table.groups] + [g for g in table.groups if g not in MODES]
    fig = _new_figure((max(5.0, 1.1 * len(groups) + 2), 4.0))
    ax = fig.subplots()
    n = max(len(table.methods), 1)
    width = 0.8 / n
    x = np.arange(len(groups))
    for k, m in enumerate(table.methods):
        vals = [table.cells[m][g].rpe_r_mean if g in table.cells[m] and table.cells[m][g].rpe_r_mean is not None
                else np.nan for g in groups]
        ax.bar(x - 0.4 + width * (k + 0.5), vals, width, label=m)
    if report.thresholds.rpe_r is not None:
        ax.axhline(report.thresholds.rpe_r, color="0.4", linestyle=":", linewidth=1)
    ax.set_xticks(x, groups)
    ax.set_ylabel("mean RPE-R (sqrt rad)")
    ax.set_title("RPE-R per rotation pattern\n" + _subtitle(report), fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def top_view_axes(gt_positions: np.ndarray, up=None) -> tuple[np.ndarray, np.ndarray]:
    """(centre (3,), axes (2, 3)): the top-view plane of a GT path (see the module docstring)."""
    p = np.asarray(gt_positions, dtype=np.float64)
    centre = p.mean(axis=0)
    w, v = np.linalg.eigh(np.cov((p - centre).T, bias=True) if len(p) > 1 else np.eye(3))
    a1, a2 = v[:, np.argsort(w)[::-1][:2]].T
    if np.dot(p[-1] - p[0], a1) < 0:
        a1 = -a1
    if up is not None and np.dot(np.cross(a1, a2), up) < 0:
        a2 = -a2
    return centre, np.stack([a1, a2])


def plot_clip_trajectory(report, clip_id: str, path) -> Path:
    """Top view of one clip: GT (black, start marked) and each method's aligned estimate."""

    if clip_id not in report.clip_info:
        shown = ", ".join(report.evaluated[:8]) + (", ..." if len(report.evaluated) > 8 else "")
        raise InvalidInputError(f"clip {clip_id!r} was not evaluated in this report; choose from {shown}")
    traj = report.trajectories.get(clip_id)
    if traj is None:
        raise InvalidInputError(f"the report keeps no trajectories of clip {clip_id!r}; evaluate with "
                                "keep_trajectories=True (orbit eval --plots)")
    centre, axes = top_view_axes(traj.gt, traj.up)
    proj = lambda p: (np.asarray(p) - centre) @ axes.T  # noqa: E731
    fig = _new_figure((5.6, 5.0))
    ax = fig.subplots()
    g = proj(traj.gt)
    ax.plot(g[:, 0], g[:, 1], color="black", linewidth=2.2, label="ground truth")
    ax.plot(g[:1, 0], g[:1, 1], "o", color="black", markersize=5)
    by_method = {r.method: r for r in report.results if r.clip_id == clip_id}
    for m in (mi.name for mi in report.methods):
        r = by_method.get(m)
        if m in traj.estimates:
            e = proj(traj.estimates[m])
            ax.plot(e[:, 0], e[:, 1], linewidth=1.3, label=f"{m} (ATE {r.ate:.3f} m{', failed' if r.failed else ''})")
        else:
            reason = ", ".join(r.reasons) if r is not None else "no result"
            ax.plot([], [], linestyle="none", label=f"{m}: {reason}")
    info = report.clip_info.get(clip_id, {})
    tags = ", ".join(info.get("tags", [])) or "no tag"
    ax.set_title(f"{clip_id}: {info.get('mode', '?')}, {tags}\ntop view (GT principal axes), Sim(3)-aligned",
                 fontsize=9)
    ax.set_xlabel("principal axis 1 (m)")
    ax.set_ylabel("principal axis 2 (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    return _save(fig, path)


def write_plots(report, out_dir, clips: Iterable[str] | None = None) -> list[Path]:
    """Write :data:`SWEEP_NAME`, :data:`ROTATION_NAME` and ``trajectories/<clip>.png`` (every
    clip with kept trajectories, or ``clips``) into ``out_dir``; returns the paths."""
    out = Path(out_dir)
    ids = list(report.trajectories) if clips is None else list(clips)
    for c in ids:  # check every id before writing anything
        if c not in report.clip_info or c not in report.trajectories:
            plot_clip_trajectory(report, c, out / "unused.png")  # raises the typed error
    paths = [plot_failure_sweep(report, out / SWEEP_NAME), plot_rotation_rpe_r(report, out / ROTATION_NAME)]
    paths += [plot_clip_trajectory(report, c, out / TRAJECTORY_DIR / f"{c}.png") for c in ids]
    return paths


__all__ = ["ROTATION_NAME", "SWEEP_NAME", "TRAJECTORY_DIR", "plot_clip_trajectory", "plot_failure_sweep",
           "plot_rotation_rpe_r", "require_matplotlib", "top_view_axes", "write_plots"]
