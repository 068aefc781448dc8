"""Specs, options and results of :mod:`orbit_dataset.sfm` (plain data; pycolmap is needed only to run).

Conventions as :mod:`orbit_dataset.sfm.colmap` states them: poses ``world_from_camera`` /
``world_from_rig`` 4x4 (``x_world = R @ x + t``, OpenCV camera axes), intrinsics K in the project
convention (pixel centres at integers; COLMAP = ours + 0.5), rig cameras as ``rig_from_camera``.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orbit_dataset.conventions import COLMAP_PIXEL_OFFSET
from orbit_dataset.errors import InvalidInputError, MissingDependencyError, SfmError
from orbit_dataset.geometry.rotations import rigid_defect

#: File endings taken as images when no explicit frame list is given.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
CAMERA_MODELS = ("PINHOLE", "SIMPLE_RADIAL")

Progress = Callable[[str, int, "int | None"], None]


def import_pycolmap():
    """The pycolmap module, or :class:`MissingDependencyError` saying how to install it."""
    try:
        # lazy: pycolmap is an optional heavy dependency
        import pycolmap
    except ImportError as exc:  # pragma: no cover - pycolmap is in the test extra
        raise MissingDependencyError(
            "orbit_dataset.sfm needs pycolmap (COLMAP's Python bindings): pip install 'orbit-dataset[sfm]'"
        ) from exc
    return pycolmap


# ----------------------------------------------------------------------------- specs
@dataclass(frozen=True)
class CameraSpec:
    """One camera's intrinsics.

    Attributes:
        width, height: image size in pixels.
        K: (3, 3) intrinsics in the project convention (pixel centres at integers,
            ``cx = (W - 1) / 2`` for a centred principal point), or ``None`` to let SfM estimate them
            (COLMAP's default initial focal length 1.2 * max(W, H), centred principal point).
        model: ``"PINHOLE"`` (fx, fy, cx, cy) or ``"SIMPLE_RADIAL"`` (f, cx, cy, k; f = mean of fx, fy,
            k starts at 0).
        fixed: known intrinsics, not refined: the camera gets ``has_prior_focal_length`` and bundle
            adjustment / pose estimation keep focal length, principal point and distortion constant.
            Requires ``K``.
        mask: a grey image file of the camera's size; no feature is extracted where it is 0 (black:
            the sky, the camera's own vehicle, a logo), COLMAP's ``camera_mask_path``. None: no mask.
    """

    width: int
    height: int
    K: np.ndarray | None = None
    model: str = "PINHOLE"
    fixed: bool = False
    mask: str | None = None

    def __post_init__(self):
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 8:
                raise InvalidInputError(f"CameraSpec.{name} must be an integer >= 8 pixels; got {v!r}")
        if self.model not in CAMERA_MODELS:
            raise InvalidInputError(f"CameraSpec.model must be one of {CAMERA_MODELS}; got {self.model!r}")
        if self.K is not None:
            K = np.asarray(self.K, dtype=np.float64)
            if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0 \
                    or not np.allclose(K[2], [0, 0, 1]) or K[0, 1] != 0 or K[1, 0] != 0:
                raise InvalidInputError(
                    "CameraSpec.K must be a finite 3x3 [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0 "
                    f"(project convention, cx = (W - 1) / 2 when centred); got {self.K!r}")
            object.__setattr__(self, "K", K)
        elif self.fixed:
            raise InvalidInputError("CameraSpec(fixed=True) needs K: known intrinsics cannot be left unknown")
        if self.mask is not None:
            object.__setattr__(self, "mask", str(Path(self.mask)))

    def colmap_params(self) -> list[float] | None:
        """COLMAP camera parameters (principal point + 0.5), or None when K is unknown."""
        if self.K is None:
            return None
        fx, fy = self.K[0, 0], self.K[1, 1]
        cx, cy = self.K[0, 2] + COLMAP_PIXEL_OFFSET, self.K[1, 2] + COLMAP_PIXEL_OFFSET
        if self.model == "PINHOLE":
            return [fx, fy, cx, cy]
        return [(fx + fy) / 2, cx, cy, 0.0]

    def to_dict(self) -> dict:
        return {"width": int(self.width), "height": int(self.height), "model": self.model, "fixed": self.fixed,
                "K": None if self.K is None else self.K.tolist(), "mask": self.mask}


def K_from_colmap_camera(camera) -> np.ndarray:
    """(3, 3) project-convention K of a pycolmap Camera (principal point - 0.5)."""
    K = np.array(camera.calibration_matrix(), dtype=np.float64)
    K[0, 2] -= COLMAP_PIXEL_OFFSET
    K[1, 2] -= COLMAP_PIXEL_OFFSET
    return K


def check_pose(T, what: str) -> np.ndarray:
    """A (4, 4) float64 rigid transform, or :class:`InvalidInputError` naming ``what``."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise InvalidInputError(f"{what} must be a finite 4x4 matrix; got shape {T.shape}")
    defect = rigid_defect(T)
    if defect is not None:
        raise InvalidInputError(f"{what} must be [R | t; 0 0 0 1] with R a proper rotation: it {defect.describe()}")
    return T


@dataclass(frozen=True)
class RigSpec:
    """A rigid multi-camera rig with known extrinsics.

    Attributes:
        cameras: ``[(folder_name, rig_from_camera), ...]``; ``rig_from_camera`` is 4x4 with
            ``x_rig = rig_from_camera @ x_cam`` (metres, OpenCV camera axes). The images of camera ``c``
            live in ``image_dir/<folder_name>/``; the same file name in every folder is one frame
            (one instant). The first entry is COLMAP's reference sensor; it need not be the identity
            (poses are converted back to this rig frame).
    """

    cameras: tuple

    def __post_init__(self):
        cams = []
        for entry in self.cameras:
            try:
                name, T = entry
            except (TypeError, ValueError):
                raise InvalidInputError(
                    f"RigSpec.cameras entries must be (folder_name, rig_from_camera); got {entry!r}") from None
            if not isinstance(name, str) or not name or "/" in name or "\\" in name or name.startswith("."):
                raise InvalidInputError(f"rig camera folder names must be plain folder names; got {name!r}")
            cams.append((name, check_pose(T, f"rig_from_camera of {name!r}")))
        if not cams:
            raise InvalidInputError("RigSpec needs at least one camera")
        if len({n for n, _ in cams}) != len(cams):
            raise InvalidInputError(f"RigSpec camera folder names must be unique; got {[n for n, _ in cams]}")
        object.__setattr__(self, "cameras", tuple(cams))

    @property
    def names(self) -> list[str]:
        return [n for n, _ in self.cameras]

    def cam_from_ref(self) -> list[np.ndarray]:
        """Per camera the 4x4 ``cam_from_ref = inv(rig_from_cam) @ rig_from_ref`` (ref = first camera)."""
        rig_from_ref = self.cameras[0][1]
        return [np.linalg.inv(T) @ rig_from_ref for _, T in self.cameras]

    def to_dict(self) -> dict:
        return {"cameras": [[n, T.tolist()] for n, T in self.cameras]}


@dataclass
class SfmOptions:
    """Every option of :func:`reconstruct` (and :func:`~orbit_dataset.sfm.register.register_frames`).

    The defaults are pycolmap 4.2.1's own (SIFT 8192 features, sequential overlap 10 with quadratic
    overlap, the mapper's own ``min_model_size``, ...), except ``seed`` 0 and ``num_threads`` 1,
    which make runs repeatable. Callers that rely on other values (``orbit annotate``:
    ``orbit_builder.annotate.sfm_settings``) give every field explicitly; the ``colmap`` / ``glomap``
    baselines list each setting that is not pycolmap's default
    (:data:`orbit_dataset.baselines.colmap.SETTINGS`).

    Attributes:
        matcher: ``"sequential"`` (each image with the next ``sequential_overlap`` ones in name order,
            plus the ``2**k``-th ones with ``quadratic_overlap``; loop detection off) or
            ``"exhaustive"`` (all pairs).
        mapper: ``"incremental"`` (COLMAP) or ``"global"`` (GLOMAP, ``pycolmap.global_mapping``).
        max_num_features: SIFT features per image (pycolmap: 8192).
        sift_first_octave: -1 (COLMAP's default) upsamples each image 2x before the DoG pyramid: more
            and smaller features at about 4x the extraction cost; 0 works at the image's resolution.
        sift_peak_threshold: DoG peak threshold (None: COLMAP's 0.02 / octave_resolution); lower
            finds more, weaker features.
        seed: random seed (``pycolmap.set_random_seed`` and every RANSAC / mapper seed; pycolmap's
            own default -1 is unseeded).
        num_threads: threads of every stage; 1 makes runs repeatable, -1 = all cores (pycolmap's).
        ba_function_tolerance: Ceres function tolerance of the bundle adjustments (incremental: local
            and global BA; global mapper: its BA); None keeps pycolmap's default.
        min_num_matches: verified matches for an image pair to be used by the mapper.
        init_num_trials: incremental mapper: trials to find a good initial pair.
        multiple_models: keep reconstructing the images left out of the first model.
        max_num_models, min_model_size: at most that many models of at least that many images
            (``min_model_size`` None: the mapper's default, 10 incremental, 3 global).
        sequential_overlap, quadratic_overlap, loop_detection: sequential pairing.
        max_ratio: SIFT ratio test; ransac_max_error: two-view geometry RANSAC threshold (px).
        verbose: let pycolmap's C++ log through to stderr (silenced by default).
    """

    matcher: str = "sequential"
    mapper: str = "incremental"
    max_num_features: int = 8192
    sift_first_octave: int = -1
    sift_peak_threshold: float | None = None
    seed: int = 0
    num_threads: int = 1
    ba_function_tolerance: float | None = None
    min_num_matches: int = 15
    init_num_trials: int = 200
    multiple_models: bool = True
    max_num_models: int = 50
    min_model_size: int | None = None
    sequential_overlap: int = 10
    quadratic_overlap: bool = True
    loop_detection: bool = False
    max_ratio: float = 0.8
    ransac_max_error: float = 4.0
    verbose: bool = False

    def __post_init__(self):
        if self.matcher not in ("sequential", "exhaustive"):
            raise InvalidInputError(f"SfmOptions.matcher must be 'sequential' or 'exhaustive'; got {self.matcher!r}")
        if self.mapper not in ("incremental", "global"):
            raise InvalidInputError(f"SfmOptions.mapper must be 'incremental' or 'global'; got {self.mapper!r}")
        for name in ("max_num_features", "min_num_matches", "init_num_trials", "max_num_models",
                     "min_model_size", "sequential_overlap"):
            v = getattr(self, name)
            if name == "min_model_size" and v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InvalidInputError(f"SfmOptions.{name} must be a positive integer"
                                        f"{' (or None)' if name == 'min_model_size' else ''}; got {v!r}")
        if not isinstance(self.num_threads, int) or (self.num_threads < 1 and self.num_threads != -1):
            raise InvalidInputError(f"SfmOptions.num_threads must be >= 1 or -1 (all cores); got {self.num_threads!r}")
        if isinstance(self.sift_first_octave, bool) or not isinstance(self.sift_first_octave, int) \
                or not -1 <= self.sift_first_octave <= 2:
            raise InvalidInputError(f"SfmOptions.sift_first_octave must be an integer in -1..2; "
                                    f"got {self.sift_first_octave!r}")
        if self.sift_peak_threshold is not None and not (isinstance(self.sift_peak_threshold, (int, float))
                                                         and 0 < self.sift_peak_threshold < 1):
            raise InvalidInputError(f"SfmOptions.sift_peak_threshold must be in (0, 1) or None; "
                                    f"got {self.sift_peak_threshold!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise InvalidInputError(f"SfmOptions.seed must be a non-negative integer; got {self.seed!r}")
        if self.loop_detection:
            raise InvalidInputError("SfmOptions.loop_detection needs a vocabulary tree, which this layer does not "
                                    "provide; use matcher='exhaustive' for loops")

    def to_dict(self) -> dict:
        """Every option as a JSON-able dict, plus the pycolmap and COLMAP versions that run them."""
        d = dataclasses.asdict(self)
        pycolmap = import_pycolmap()
        d["pycolmap_version"] = pycolmap.__version__
        d["colmap_version"] = getattr(pycolmap, "COLMAP_version", None)
        return d


# ----------------------------------------------------------------------------- results
@dataclass
class SfmModel:
    """One reconstructed model, written to ``path`` (COLMAP binary: cameras/images/points3D/rigs/frames.bin).

    Attributes:
        index: rank (0 = largest); ``path`` is ``work_dir/models/<index:02d>``.
        world_from_camera: image name (``"frame.png"``, or ``"<folder>/frame.png"`` with a rig) ->
            (4, 4) world_from_camera (OpenCV axes; the model's arbitrary world frame and scale).
        world_from_rig: with a rig, frame name (the file name shared by the cameras) -> (4, 4)
            world_from_rig in the caller's rig frame (:class:`RigSpec`); None without a rig.
        image_names: registered image names, sorted.
        num_points3D: triangulated points.
        mean_reprojection_error: px, mean over every observation (:func:`mean_reprojection_error`).
        reprojection_error_per_image: image name -> mean px error of its observations (NaN if none).
        intrinsics: camera key (rig folder name, or ``"camera"``) -> {"K": project-convention 3x3 list,
            "model": str, "params": COLMAP params list}.
    """

    index: int
    path: Path
    world_from_camera: dict
    world_from_rig: dict | None
    image_names: list
    num_points3D: int
    mean_reprojection_error: float
    reprojection_error_per_image: dict
    intrinsics: dict

    @property
    def num_images(self) -> int:
        return len(self.image_names)

    def summary(self) -> dict:
        """JSON-able numbers of the model (no poses)."""
        return {"index": self.index, "path": str(self.path), "num_images": self.num_images,
                "num_frames": None if self.world_from_rig is None else len(self.world_from_rig),
                "num_points3D": self.num_points3D, "mean_reprojection_error": self.mean_reprojection_error}


@dataclass
class SfmResult:
    """What :func:`reconstruct` produced.

    Attributes:
        models: :class:`SfmModel` list, largest (most registered images) first; empty when nothing
            could be reconstructed (e.g. textureless images).
        database_path: the COLMAP database (features, matches, cameras, rigs).
        image_dir: the image root the database's names are relative to.
        image_names: every image given to SfM (relative names).
        options: :meth:`SfmOptions.to_dict` plus the cameras and rig used.
        timings: stage -> seconds (``extract``, ``rig``, ``match``, ``map``, ``write``).
    """

    models: list
    database_path: Path
    image_dir: Path
    image_names: list
    options: dict
    timings: dict = field(default_factory=dict)

    @property
    def best(self) -> SfmModel:
        """The largest model, or :class:`SfmError` when none was reconstructed."""
        if not self.models:
            raise SfmError(f"SfM reconstructed no model from {len(self.image_names)} images in {self.image_dir} "
                           "(too little texture or overlap?)")
        return self.models[0]


# ----------------------------------------------------------------------------- helpers
def matrix_from_rigid(rigid) -> np.ndarray:
    """(4, 4) matrix of a pycolmap Rigid3d (``b_from_a`` stays ``b_from_a``)."""
    T = np.eye(4)
    T[:3, :] = np.asarray(rigid.matrix(), dtype=np.float64)
    return T


def rigid_from_matrix(T: np.ndarray):
    """pycolmap Rigid3d of a (4, 4) rigid transform."""
    pycolmap = import_pycolmap()
    return pycolmap.Rigid3d(np.ascontiguousarray(np.asarray(T, dtype=np.float64)[:3, :]))


@contextlib.contextmanager
def quiet_pycolmap(verbose: bool):
    """Silence pycolmap's glog output (INFO, WARNING, ERROR) for the duration, unless ``verbose``."""
    pycolmap = import_pycolmap()
    if verbose:
        yield
        return
    old = pycolmap.logging.minloglevel
    pycolmap.logging.minloglevel = 3  # FATAL only: failures surface as exceptions or empty results
    try:
        yield
    finally:
        pycolmap.logging.minloglevel = old


def _report(progress: Progress | None, stage: str, done: int, total: int | None) -> None:
    if progress is not None:
        progress(stage, done, total)
