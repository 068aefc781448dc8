"""Incremental mapping of a long video in overlapping windows, stitched into one COLMAP model.

COLMAP's incremental mapper slows down far faster than linearly with the number of images in
the database: on the 40 s Alcatraz walk (1604 rig images) it had mapped 227 images after five
minutes, where a 10 s window of the same video (400 images) maps whole in 37 s. So a long
video is mapped the way SLAM systems and VGGT-Long treat it, in windows:

1. Features and matches are computed once, over the whole video (one database).
2. The keyframes are cut into windows of :attr:`WindowSpec.size` frames, consecutive windows
   sharing :attr:`WindowSpec.overlap` frames. Each window is mapped on its own (COLMAP's
   ``image_names`` restricts the mapper to its images), with the caller's mapper options.
3. Windows are chained: the largest model of each window is brought into the frame of the chain
   so far by the similarity fitted to the poses of the frames they share
   (:func:`orbit_dataset.geometry.similarity.similarity_from_poses`). A window that shares fewer
   than :attr:`WindowSpec.min_common` registered frames with the chain, or whose shared poses do not
   agree (median rotation residual over :attr:`WindowSpec.max_rotation_residual_deg`, median centre
   residual over :attr:`WindowSpec.max_centre_residual` of the shared path's spread), starts a new
   chain: tracking was lost, as the paper's ORB-SLAM2 restarts.
4. Each chain becomes one COLMAP model: every frame posed as chained (shared frames keep the
   pose of the earlier window), and its points triangulated from the database's matches with
   the poses held fixed (``pycolmap.triangulate_points``), so one model holds tracks across the
   window borders and the later stages (tracking, gravity, scale) read it as any other model.

Poses are COLMAP's rig frames (the reference sensor), in the conventions of
:mod:`orbit_dataset.sfm.colmap`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.geometry.similarity import similarity_from_poses
from orbit_dataset.sfm.layout import MapperPlan
from orbit_dataset.sfm.specs import Progress, _report, import_pycolmap, matrix_from_rigid, rigid_from_matrix


@dataclass(frozen=True)
class WindowSpec:
    """How a long sequence is cut into mapping windows (module docstring).

    Attributes:
        size: frames (keyframes) per window, >= 8.
        overlap: frames shared by consecutive windows, >= min_common and < size.
        min_common: registered frames a window must share with the chain to join it, >= 3.
        max_rotation_residual_deg: largest median rotation disagreement (degrees) of the shared frames.
        max_centre_residual: largest median centre disagreement of the shared frames, as a fraction
            of their path's RMS spread.
    """

    size: int = 64
    overlap: int = 16
    min_common: int = 6
    max_rotation_residual_deg: float = 1.0
    max_centre_residual: float = 0.1

    def __post_init__(self):
        for name in ("size", "overlap", "min_common"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise InvalidInputError(f"WindowSpec.{name} must be an integer; got {v!r}")
        if self.size < 8:
            raise InvalidInputError(f"WindowSpec.size must be >= 8 frames; got {self.size}")
        if self.min_common < 3:
            raise InvalidInputError(f"WindowSpec.min_common must be >= 3 frames; got {self.min_common}")
        if not self.min_common <= self.overlap < self.size:
            raise InvalidInputError(f"WindowSpec.overlap must be >= min_common ({self.min_common}) and < size "
                                    f"({self.size}); got {self.overlap}")
        for name in ("max_rotation_residual_deg", "max_centre_residual"):
            if not getattr(self, name) > 0:
                raise InvalidInputError(f"WindowSpec.{name} must be > 0; got {getattr(self, name)!r}")

    def ranges(self, n: int) -> list[tuple[int, int]]:
        """Half-open ``(start, end)`` frame ranges covering ``range(n)``: windows of ``size`` frames
        stepping by ``size - overlap``; the last one ends at ``n`` (a short tail joins the window
        before it). One window when ``n <= size``."""
        if n <= self.size:
            return [(0, n)]
        step = self.size - self.overlap
        starts = list(range(0, n - self.size + 1, step))
        out = [(s, s + self.size) for s in starts]
        if out[-1][1] < n:
            if n - out[-1][1] < step // 2:
                out[-1] = (out[-1][0], n)
            else:
                out.append((n - self.size, n))
        return out

    def to_dict(self) -> dict:
        return asdict(self)


def _frame_poses(rec) -> dict[int, np.ndarray]:
    """Database frame id -> (4, 4) ``world_from_ref`` of every registered frame of a Reconstruction."""
    return {int(fid): np.linalg.inv(matrix_from_rigid(rec.frames[fid].rig_from_world))
            for fid in rec.reg_frame_ids()}


def chain_windows(windows: list[dict], spec: WindowSpec) -> tuple[list[dict], list[dict]]:
    """Chain windows of poses (module docstring, step 3).

    Args:
        windows: per window, ``{frame key: (4, 4) world_from_rig}`` in that window's own frame (empty:
            no model), in time order.

    Returns:
        (chains: ``{frame key: world_from_rig}`` each in the frame of its first window, shared frames
        keeping the earlier window's pose; one record per window: ``joined`` = "first" | "chained" |
        "new chain" | "no model", with the cause and the fitted similarity's residuals).
    """
    chains: list[dict] = []
    records = []
    for k, poses in enumerate(windows):
        record = {"window": k, "registered_frames": len(poses)}
        if not poses:
            records.append({**record, "joined": "no model"})
            continue
        chain = chains[-1] if chains else None
        common = sorted(set(poses) & set(chain)) if chain is not None else []
        verdict = None
        if chain is not None and len(common) >= spec.min_common:
            try:
                sim = similarity_from_poses(np.stack([chain[f] for f in common]),
                                            np.stack([poses[f] for f in common]))
            except InvalidInputError as exc:  # a static overlap: the scale cannot be carried over
                verdict = {"joined": "new chain", "cause": "degenerate overlap", "detail": str(exc)}
            else:
                rot = float(np.median(sim.rotation_residual_deg))
                ctr = float(np.median(sim.centre_residual)) / max(sim.spread, 1e-300)
                fit = {"common_frames": len(common), "scale": sim.scale, "median_rotation_residual_deg": rot,
                       "median_centre_residual_rel": ctr}
                if rot <= spec.max_rotation_residual_deg and ctr <= spec.max_centre_residual:
                    new = [f for f in poses if f not in chain]
                    if new:
                        mapped = sim.apply_poses(np.stack([poses[f] for f in new]))
                        chain.update(zip(new, mapped))
                    verdict = {"joined": "chained", **fit}
                else:
                    verdict = {"joined": "new chain", "cause": "overlap disagrees", **fit}
        elif chain is not None:
            verdict = {"joined": "new chain", "cause": "too few common frames", "common_frames": len(common)}
        if verdict is None or verdict["joined"] == "new chain":
            chains.append(dict(poses))
            verdict = verdict or {"joined": "first"}
        records.append({**record, **verdict, "chain": len(chains) - 1})
    return chains, records


def _posed_reconstruction(database_path: Path, poses: dict[int, np.ndarray]):
    """A pycolmap Reconstruction of every camera, rig, frame and image of the database, with the
    frames in ``poses`` (``world_from_ref``) registered at those poses and no points."""
    pycolmap = import_pycolmap()
    rec = pycolmap.Reconstruction()
    with pycolmap.Database.open(str(database_path)) as db:
        for cam in db.read_all_cameras():
            rec.add_camera(cam)
        for rig in db.read_all_rigs():
            rec.add_rig(rig)
        for frame in db.read_all_frames():
            rec.add_frame(frame)
        for image in db.read_all_images():
            rec.add_image(image)
    for fid, world_from_ref in sorted(poses.items()):
        rec.frames[fid].rig_from_world = rigid_from_matrix(np.linalg.inv(world_from_ref))
        rec.register_frame(fid)
    return rec


def map_windows(plan: MapperPlan, spec: WindowSpec, make_options: Callable,
                progress: Progress | None = None) -> tuple[list, list[dict]]:
    """Map the plan's frames in windows and stitch them (module docstring).

    Args:
        plan: the :class:`~orbit_dataset.sfm.layout.MapperPlan`: the COLMAP database with every
            frame's features and matches, the images' root folder (for COLMAP's colour extraction
            only), the scratch folder (a subfolder per window and per chain) and the camera layout
            (names in frame order per camera).
        make_options: ``() -> pycolmap.IncrementalPipelineOptions``, the caller's mapper options;
            chains with fewer frames than its ``min_model_size`` images (in frames, at least 2)
            make no model.
        progress: ``progress("map", window, n_windows)``.

    Returns:
        (pycolmap Reconstructions, one per chain kept; the window records: range, registered
        frames, how each was joined and the fitted residuals).
    """
    database_path, image_dir, mapper_dir = plan.database_path, plan.image_dir, plan.mapper_dir
    n_frames, window_images = plan.layout.n_frames, plan.layout.images_of_frames
    min_frames = max(2, int(make_options().min_model_size) // max(1, len(plan.layout)))
    pycolmap = import_pycolmap()
    ranges = spec.ranges(n_frames)
    largest, seconds = [], []
    for k, (lo, hi) in enumerate(ranges):
        _report(progress, "map", k, len(ranges))
        o = make_options()
        o.image_names = list(window_images(lo, hi))
        out = Path(mapper_dir) / f"window{k:03d}"
        out.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        recs = [r for r in pycolmap.incremental_mapping(str(database_path), str(image_dir), str(out),
                                                         options=o).values() if r.num_reg_images() > 0]
        seconds.append(time.perf_counter() - t)
        largest.append(max(recs, key=lambda r: (r.num_reg_frames(), r.num_points3D())) if recs else None)
    _report(progress, "map", len(ranges), len(ranges))
    chains, records = chain_windows([{} if r is None else _frame_poses(r) for r in largest], spec)
    for rec_, (lo, hi), sec in zip(records, ranges, seconds):
        rec_["frames"], rec_["seconds"] = [lo, hi], sec
    out = []
    for c, poses in enumerate(chains):
        if len(poses) < min_frames:
            continue
        rec = _posed_reconstruction(database_path, poses)
        tri_dir = Path(mapper_dir) / f"chain{c:03d}"
        tri_dir.mkdir(parents=True, exist_ok=True)
        o = make_options()
        o.extract_colors = False
        # the poses are final: one pass of retriangulation and point refinement is enough
        o.ba_global_max_refinements = 1
        t = time.perf_counter()
        out.append(pycolmap.triangulate_points(rec, str(database_path), str(image_dir), str(tri_dir), options=o))
        records.append({"chain": c, "frames": len(poses), "triangulation_seconds": time.perf_counter() - t})
    return out, records
