"""Plain pycolmap on a built clip, as independent evidence that its ground truth is right (issue 23 item 5).

Independent of the package's SfM layer (``orbit_dataset.sfm`` is not used): the clip's frames are
decoded from its built video and written as PNG, then COLMAP runs with its defaults but for what
fixes K and makes it repeatable:

* one ``PINHOLE`` camera (``CameraMode.SINGLE``) with the clip's K, COLMAP's principal point
  (``cx + 0.5``, ``cy + 0.5``: :data:`orbit_dataset.conventions.COLMAP_PIXEL_OFFSET`);
* COLMAP's default SIFT (8192 features, ...), one thread, on the CPU;
* sequential matching with COLMAP's defaults (overlap 10, quadratic overlap), one thread,
  RANSAC seeded;
* incremental mapping with COLMAP's defaults except ``ba_refine_focal_length``,
  ``ba_refine_principal_point`` and ``ba_refine_extra_params`` off (and the absolute-pose
  refinement of focal length / extra parameters off with them): K stays as given; one thread;
  ``random_seed`` = the seed.

The largest model (most registered images) is compared with the clip's ground truth by
:func:`orbit_dataset.evaluation.relative_rotation.independent_evidence`. Over seeds 0-2 the
evidence holds when one seed's largest model passes and its shifted-GT control fails
(:func:`clip_evidence`, :attr:`ClipEvidence.passed`).
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from orbit_dataset.conventions import COLMAP_PIXEL_OFFSET
from orbit_dataset.dataset.frames import decode_frames, frame_indices
from orbit_dataset.dataset.layout import built_rows
from orbit_dataset.evaluation.relative_rotation import (
    ISSUE_THRESHOLDS,
    PASS,
    IndependentEvidence,
    RelativeRotationThresholds,
    independent_evidence,
)

#: The seeds of issue 23 item 5.
SEEDS = (0, 1, 2)


@dataclass(frozen=True)
class ClipFrames:
    """The frames given to COLMAP: ``indices`` (clip frame numbers), PNG ``names`` in ``image_dir``,
    the clip's K (pixel centres at integers), size, and its ground truth for *every* frame."""

    clip_id: str
    image_dir: Path
    indices: np.ndarray
    names: tuple[str, ...]
    K: np.ndarray
    width: int
    height: int
    world_from_camera: np.ndarray  # (n_frames, 4, 4)


@dataclass(frozen=True)
class SeedRun:
    """One seed: its largest model's poses (NaN rows for frames not registered), the evidence, and timings."""

    seed: int
    n_models: int
    est_world_from_camera: np.ndarray
    evidence: IndependentEvidence | None  # None: no model at all
    seconds: float


@dataclass(frozen=True)
class ClipEvidence:
    clip_id: str
    n_frames: int
    n_given: int
    stride: int
    frame_range: tuple[int | None, int | None] | None
    runs: tuple[SeedRun, ...] = field(default=())
    prepare_s: float = 0.0  # decoding, PNG writing and SIFT extraction (shared by the seeds)

    @property
    def passing_seed(self) -> int | None:
        """The first seed whose largest model passes with a failing control (None: none)."""
        for r in self.runs:
            if r.evidence is not None and r.evidence.status == PASS:
                return r.seed
        return None

    @property
    def passed(self) -> bool:
        return self.passing_seed is not None


def write_frames(root, clip_id: str, image_dir: Path, *, config: str | None = None, frame_range=None,
                 stride: int = 1) -> ClipFrames:
    """Decode the frames ``range(n)[frame_range][::stride]`` of built clip ``clip_id`` of ``root`` into
    ``image_dir/000000.png ...`` (named by clip frame index) and return them with the clip's K and GT."""
    _config, rows = built_rows(root, config, [clip_id])
    row = rows[0]
    n = int(row["n_frames"])
    idx = frame_indices(n, frame_range, stride)
    ts = np.asarray(row["timestamps"], dtype=np.float64)[idx]
    frames = decode_frames(Path(root) / row["video"], ts, float(row["fps"]), threads=1)
    image_dir = Path(image_dir)
    image_dir.mkdir(parents=True, exist_ok=True)
    names = []
    for k, frame in zip(idx, frames):
        name = f"{int(k):06d}.png"
        if not cv2.imwrite(str(image_dir / name), np.ascontiguousarray(frame[..., ::-1])):
            raise OSError(f"could not write {image_dir / name}")
        names.append(name)
    return ClipFrames(clip_id, image_dir, idx, tuple(names), np.asarray(row["K"], dtype=np.float64),
                      int(row["width"]), int(row["height"]),
                      np.asarray(row["world_from_camera"], dtype=np.float64).reshape(n, 4, 4))


@contextlib.contextmanager
def quiet():
    """pycolmap logs through glog to stderr: keep only errors for the duration."""
    import pycolmap

    old = pycolmap.logging.minloglevel
    pycolmap.logging.minloglevel = 2
    try:
        yield
    finally:
        pycolmap.logging.minloglevel = old


def extract(frames: ClipFrames, database_path: Path) -> None:
    """SIFT (COLMAP defaults, one thread, no seed involved) into a new ``database_path`` with one
    PINHOLE camera of K fixed."""
    import pycolmap

    K = frames.K
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = "PINHOLE"
    params = (K[0, 0], K[1, 1], K[0, 2] + COLMAP_PIXEL_OFFSET, K[1, 2] + COLMAP_PIXEL_OFFSET)
    reader.camera_params = ",".join(repr(float(p)) for p in params)
    ext = pycolmap.FeatureExtractionOptions()
    ext.num_threads = 1
    ext.use_gpu = False
    pycolmap.extract_features(str(database_path), str(frames.image_dir), image_names=list(frames.names),
                              camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader,
                              extraction_options=ext, device=pycolmap.Device.cpu)
    with pycolmap.Database.open(str(database_path)) as db:
        cams = db.read_all_cameras()
        if len(cams) != 1 or (cams[0].width, cams[0].height) != (frames.width, frames.height):
            raise RuntimeError(f"expected one {frames.width}x{frames.height} camera; got "
                               f"{[(c.width, c.height) for c in cams]}")
        cam = cams[0]
        if not np.allclose(cam.params, params):
            raise RuntimeError(f"camera params {list(cam.params)} differ from K's {params}")
        cam.has_prior_focal_length = True
        db.update_camera(cam)


def match(database_path: Path, seed: int) -> None:
    """Sequential matching (COLMAP defaults, one thread, RANSAC seeded with ``seed``) of ``database_path``."""
    import pycolmap

    match = pycolmap.FeatureMatchingOptions()
    match.num_threads = 1
    match.use_gpu = False
    pairing = pycolmap.SequentialPairingOptions()
    pairing.num_threads = 1
    pycolmap.set_random_seed(seed)
    verify = pycolmap.TwoViewGeometryOptions()
    verify.ransac.random_seed = seed
    verify.ransac.num_threads = 1
    pycolmap.match_sequential(str(database_path), matching_options=match, pairing_options=pairing,
                              verification_options=verify, device=pycolmap.Device.cpu)


def map_largest(frames: ClipFrames, database_path: Path, out_dir: Path, seed: int) -> tuple[int, np.ndarray]:
    """Incremental mapping (COLMAP defaults, K fixed, one thread, ``seed``); returns (number of models,
    the largest model's world_from_camera for every clip frame, NaN where not registered)."""
    import pycolmap

    o = pycolmap.IncrementalPipelineOptions()
    o.ba_refine_focal_length = False
    o.ba_refine_principal_point = False
    o.ba_refine_extra_params = False
    o.mapper.abs_pose_refine_focal_length = False
    o.mapper.abs_pose_refine_extra_params = False
    o.num_threads = 1
    o.mapper.num_threads = 1
    o.random_seed = seed
    o.mapper.random_seed = seed
    o.triangulation.random_seed = seed
    out_dir.mkdir(parents=True, exist_ok=True)
    pycolmap.set_random_seed(seed)
    recs = pycolmap.incremental_mapping(str(database_path), str(frames.image_dir), str(out_dir), options=o)
    n = len(frames.world_from_camera)
    est = np.full((n, 4, 4), np.nan)
    recs = [r for r in recs.values() if r.num_reg_images() > 0]
    if not recs:
        return 0, est
    best = max(recs, key=lambda r: (r.num_reg_images(), r.num_points3D()))
    for image_id in best.reg_image_ids():
        image = best.images[image_id]
        cam_from_world = np.eye(4)
        cam_from_world[:3, :] = image.cam_from_world().matrix()
        est[int(Path(image.name).stem)] = np.linalg.inv(cam_from_world)
    return len(recs), est


def run_seed(frames: ClipFrames, features: Path, seed: int, work: Path,
             thresholds: RelativeRotationThresholds = ISSUE_THRESHOLDS) -> SeedRun:
    """Match and map with ``seed`` in ``work/seed<k>`` (from a copy of the ``features`` database that
    :func:`extract` wrote); the largest model's evidence."""
    t = time.perf_counter()
    d = Path(work) / f"seed{seed}"
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir(parents=True)
    db = d / "database.db"
    shutil.copyfile(features, db)
    with quiet():
        match(db, seed)
        n_models, est = map_largest(frames, db, d / "sparse", seed)
    given = np.zeros(len(frames.world_from_camera), bool)
    given[frames.indices] = True
    ev = None
    if n_models:
        ev = independent_evidence(frames.world_from_camera, est, given=given, thresholds=thresholds)
    return SeedRun(seed, n_models, est, ev, time.perf_counter() - t)


def clip_evidence(root, clip_id: str, *, config: str | None = None, frame_range=None, stride: int = 1,
                  seeds=SEEDS, stop_at_pass: bool = True, work: Path | None = None,
                  thresholds: RelativeRotationThresholds = ISSUE_THRESHOLDS) -> ClipEvidence:
    """Run :func:`run_seed` over ``seeds`` on built clip ``clip_id`` of ``root`` (frames
    ``range(n)[frame_range][::stride]``); stops after the first passing seed when ``stop_at_pass``.
    ``work`` (default a temporary folder, removed) holds the PNGs and COLMAP's files."""
    own = work is None
    work = Path(tempfile.mkdtemp(prefix="orbit-independent-")) if own else Path(work)
    try:
        t = time.perf_counter()
        frames = write_frames(root, clip_id, work / "images", config=config, frame_range=frame_range, stride=stride)
        features = work / "features.db"
        features.unlink(missing_ok=True)
        with quiet():
            extract(frames, features)
        prepare_s = time.perf_counter() - t
        runs = []
        for seed in seeds:
            runs.append(run_seed(frames, features, int(seed), work, thresholds))
            ev = runs[-1].evidence
            if stop_at_pass and ev is not None and ev.status == PASS:
                break
        fr = None if frame_range is None else tuple(None if v is None else int(v) for v in frame_range)
        return ClipEvidence(clip_id, len(frames.world_from_camera), len(frames.indices), int(stride), fr,
                            tuple(runs), prepare_s)
    finally:
        if own:
            shutil.rmtree(work, ignore_errors=True)
