"""COLMAP / GLOMAP structure-from-motion through pycolmap: frames + intrinsics (+ a rigid rig) -> models.

One place that turns a folder of frames into COLMAP reconstructions and trajectories, for the
rig-SfM annotation of a 360° video and for the COLMAP/GLOMAP baselines on perspective clips.

Conventions (:mod:`orbit_dataset.conventions`):

* Poses are ``world_from_camera`` 4x4 ``[R | t; 0 0 0 1]``, ``x_world = R @ x_cam + t``; camera axes
  OpenCV/COLMAP (+x right, +y down, +z forward). COLMAP stores ``cam_from_world``; every pose this
  module returns is its inverse.
* Intrinsics ``K`` are in the project convention, pixel centres at integer coordinates
  (``cx = (W - 1) / 2``). COLMAP puts the centre of the top-left pixel at (0.5, 0.5), so
  ``cx_colmap = cx + 0.5`` and ``cy_colmap = cy + 0.5``; this module converts both ways.
* A rig camera is given as ``rig_from_camera`` 4x4 (``x_rig = rig_from_camera @ x_cam``); COLMAP wants
  ``cam_from_rig`` (its inverse) relative to a reference sensor whose frame *is* COLMAP's rig frame.
  When the first camera of a :class:`RigSpec` is not at the rig origin, everything is expressed
  relative to it internally and converted back, so ``world_from_rig`` is always the caller's rig.

Structure: :func:`reconstruct` lays the images out per camera (:class:`~orbit_dataset.sfm.layout.CameraLayout`),
extracts and matches, then maps one :class:`~orbit_dataset.sfm.layout.MapperPlan` (:func:`map_plan`,
returning :class:`Mapped`: the reconstructions and the mapper options they were made with);
the intrinsics flags are ``(all_fixed, any_fixed)`` in that order everywhere.

pycolmap is an optional heavy dependency, imported inside the functions that need it.
Library code never prints; progress goes through ``progress(stage, done, total)``. pycolmap's own
C++ log (glog, stderr) is silenced during a call unless ``SfmOptions.verbose``.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orbit_dataset.errors import InvalidInputError, OrbitFileNotFoundError
from orbit_dataset.sfm.layout import CameraLayout, LayoutCamera, MapperPlan, camera_layout, list_images
from orbit_dataset.sfm.specs import (
    CAMERA_MODELS,
    CameraSpec,
    K_from_colmap_camera,
    Progress,
    RigSpec,
    SfmError,
    SfmModel,
    SfmOptions,
    SfmResult,
    _report,
    import_pycolmap,
    matrix_from_rigid,
    quiet_pycolmap,
    rigid_from_matrix,
)
from orbit_dataset.sfm.windows import WindowSpec, map_windows

__all__ = ["CAMERA_MODELS", "CameraLayout", "CameraSpec", "LayoutCamera", "MapperPlan", "Mapped", "RigSpec",
           "SfmError", "SfmModel", "SfmOptions", "SfmResult", "K_from_colmap_camera", "camera_layout", "list_images",
           "map_plan", "mean_reprojection_error", "reconstruct"]

def extract(database_path: Path, image_dir: Path, layout: CameraLayout, options: SfmOptions, progress: Progress | None,
            existing_camera_ids: dict | None = None, masks: dict | None = None) -> dict:
    """Extract SIFT features of every camera's images into the database; returns camera key -> camera id.

    ``layout``: :func:`camera_layout`'s (:class:`CameraLayout`). Each camera's images are read in one call
    (``CameraMode.SINGLE``), so each camera gets its own COLMAP camera (or ``existing_camera_ids[key]``
    is reused, and its CameraSpec may be None), whose parameters are then set from its
    :class:`CameraSpec` (principal point + 0.5, ``has_prior_focal_length`` when K is known).
    A camera's feature mask is ``masks[key]`` when given (for reused cameras), else its ``CameraSpec.mask``.
    """
    pycolmap = import_pycolmap()
    ext = pycolmap.FeatureExtractionOptions()
    ext.num_threads = options.num_threads
    ext.use_gpu = False
    ext.sift.max_num_features = options.max_num_features
    ext.sift.first_octave = options.sift_first_octave
    if options.sift_peak_threshold is not None:
        ext.sift.peak_threshold = float(options.sift_peak_threshold)
    camera_ids = {}
    for k, entry in enumerate(layout):
        key, cam, names = entry.key, entry.spec, list(entry.names)
        _report(progress, "extract", k, len(layout))
        reader = pycolmap.ImageReaderOptions()
        if cam is not None:
            reader.camera_model = cam.model
        params = None if cam is None else cam.colmap_params()
        if params is not None:
            reader.camera_params = ",".join(repr(float(p)) for p in params)
        mask = (masks or {}).get(key) or (cam.mask if cam is not None else None)
        if mask is not None:
            reader.camera_mask_path = _checked_mask(str(mask), key, cam)
        if existing_camera_ids and key in existing_camera_ids:
            reader.existing_camera_id = int(existing_camera_ids[key])
        with pycolmap.Database.open(str(database_path)) as db:
            before = {im.image_id for im in db.read_all_images()}
        pycolmap.extract_features(str(database_path), str(image_dir), image_names=names,
                                  camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader,
                                  extraction_options=ext, device=pycolmap.Device.cpu)
        with pycolmap.Database.open(str(database_path)) as db:
            new = [im for im in db.read_all_images() if im.image_id not in before]
            if len(new) != len(names):
                raise SfmError(f"feature extraction read {len(new)} of {len(names)} images of camera {key!r} "
                               f"in {image_dir} (unreadable or already in {database_path}?)")
            cam_ids = {im.camera_id for im in new}
            if len(cam_ids) != 1:  # pragma: no cover - SINGLE mode gives one camera
                raise SfmError(f"feature extraction made {len(cam_ids)} cameras for {key!r}; expected one")
            cid = cam_ids.pop()
            if not (existing_camera_ids and key in existing_camera_ids):
                camera = db.read_camera(cid)
                if (camera.width, camera.height) != (cam.width, cam.height):
                    raise InvalidInputError(f"images of camera {key!r} are {camera.width}x{camera.height}, "
                                            f"but its CameraSpec says {cam.width}x{cam.height}")
                if params is not None:
                    camera.params = params
                    camera.has_prior_focal_length = True
                db.update_camera(camera)
        camera_ids[key] = cid
    _report(progress, "extract", len(layout), len(layout))
    return camera_ids


def _checked_mask(mask: str, key: str, cam: CameraSpec | None) -> str:
    """``mask`` once it is a readable image (of the camera's size when ``cam`` is known), else a typed error."""
    pycolmap = import_pycolmap()
    if not Path(mask).is_file():
        raise OrbitFileNotFoundError(f"mask {mask} of camera {key!r} does not exist")
    bitmap = pycolmap.Bitmap.read(mask, False)
    if bitmap is None or bitmap.is_empty:
        raise InvalidInputError(f"mask {mask} of camera {key!r} is not a readable image")
    if cam is not None and (bitmap.width, bitmap.height) != (cam.width, cam.height):
        raise InvalidInputError(f"mask {mask} of camera {key!r} is {bitmap.width}x{bitmap.height}; it must be "
                                f"{cam.width}x{cam.height} like the camera's images (0 = no features there)")
    return mask


def rig_config(rig: RigSpec):
    """pycolmap RigConfig of ``rig``: ref sensor = first camera, ``cam_from_rig = cam_from_ref``."""
    pycolmap = import_pycolmap()
    cams = []
    for k, ((folder, _), cam_from_ref) in enumerate(zip(rig.cameras, rig.cam_from_ref())):
        cams.append(pycolmap.RigConfigCamera(ref_sensor=(k == 0), image_prefix=folder + "/",
                                             cam_from_rig=rigid_from_matrix(cam_from_ref)))
    return pycolmap.RigConfig(cameras=cams)


def two_view_options(options: SfmOptions):
    pycolmap = import_pycolmap()
    tvg = pycolmap.TwoViewGeometryOptions()
    tvg.ransac.random_seed = options.seed
    tvg.ransac.max_error = options.ransac_max_error
    # COLMAP parallelises matching over image pairs and refuses parallel RANSAC inside it.
    tvg.ransac.num_threads = 1
    return tvg


def matching_options(options: SfmOptions, rig: bool):
    pycolmap = import_pycolmap()
    m = pycolmap.FeatureMatchingOptions()
    m.num_threads = options.num_threads
    m.use_gpu = False
    m.sift.max_ratio = options.max_ratio
    # Cameras of one frame share the instant; their relative pose is known, not matched.
    m.skip_image_pairs_in_same_frame = rig
    return m


def match(database_path: Path, options: SfmOptions, rig: bool, progress: Progress | None) -> None:
    pycolmap = import_pycolmap()
    _report(progress, "match", 0, 1)
    m, tvg = matching_options(options, rig), two_view_options(options)
    if options.matcher == "sequential":
        pairing = pycolmap.SequentialPairingOptions()
        pairing.overlap = options.sequential_overlap
        pairing.quadratic_overlap = options.quadratic_overlap
        pairing.loop_detection = False
        pairing.expand_rig_images = True
        pairing.num_threads = options.num_threads
        pycolmap.match_sequential(str(database_path), matching_options=m, pairing_options=pairing,
                                  verification_options=tvg, device=pycolmap.Device.cpu)
    else:
        pycolmap.match_exhaustive(str(database_path), matching_options=m,
                                  pairing_options=pycolmap.ExhaustivePairingOptions(),
                                  verification_options=tvg, device=pycolmap.Device.cpu)
    _report(progress, "match", 1, 1)


def incremental_options(options: SfmOptions, fixed_ids: list, all_fixed: bool, rig: bool):
    pycolmap = import_pycolmap()
    o = pycolmap.IncrementalPipelineOptions()
    o.min_num_matches = options.min_num_matches
    o.init_num_trials = options.init_num_trials
    o.multiple_models = options.multiple_models
    o.max_num_models = options.max_num_models
    if options.min_model_size is not None:
        o.min_model_size = options.min_model_size
    o.num_threads = options.num_threads
    o.random_seed = options.seed
    o.extract_colors = False
    o.mapper.num_threads = options.num_threads
    o.mapper.random_seed = options.seed
    o.triangulation.random_seed = options.seed
    if options.ba_function_tolerance is not None:
        o.ba_local_function_tolerance = options.ba_function_tolerance
        o.ba_global_function_tolerance = options.ba_function_tolerance
    o.ba_refine_sensor_from_rig = not rig  # a known rig stays rigid as given
    o.constant_cameras = {int(c) for c in fixed_ids}
    if all_fixed:
        o.ba_refine_focal_length = False
        o.ba_refine_principal_point = False
        o.ba_refine_extra_params = False
        o.mapper.abs_pose_refine_focal_length = False
        o.mapper.abs_pose_refine_extra_params = False
    return o


def global_options(options: SfmOptions, all_fixed: bool, any_fixed: bool, rig: bool):
    pycolmap = import_pycolmap()
    if any_fixed and not all_fixed:
        raise InvalidInputError("the global mapper refines all or no intrinsics: make every CameraSpec fixed "
                                "or none (or use mapper='incremental', which keeps single cameras constant)")
    o = pycolmap.GlobalPipelineOptions()
    o.min_num_matches = options.min_num_matches
    o.multiple_models = options.multiple_models
    if options.min_model_size is not None:
        o.min_model_size = options.min_model_size
    o.num_threads = options.num_threads
    o.random_seed = options.seed
    g = o.mapper
    g.num_threads = options.num_threads
    g.random_seed = options.seed
    g.rotation_averaging.random_seed = options.seed
    g.global_positioning.random_seed = options.seed
    g.retriangulation.random_seed = options.seed  # the last seeded step: left at -1 it reseeds from the clock
    g.global_positioning.use_gpu = False
    g.bundle_adjustment.ceres.use_gpu = False
    if options.num_threads != -1:  # set to -1, this option reads back as the core count: leave the default
        g.bundle_adjustment.ceres.solver_options.num_threads = options.num_threads
    if options.ba_function_tolerance is not None:
        g.bundle_adjustment.ceres.solver_options.function_tolerance = options.ba_function_tolerance
    if rig:
        g.refine_sensor_from_rig = False
        g.rotation_averaging.refine_sensor_from_rig = False
        g.global_positioning.refine_sensor_from_rig = False
        g.bundle_adjustment.refine_sensor_from_rig = False
    if all_fixed:
        g.bundle_adjustment.refine_focal_length = False
        g.bundle_adjustment.refine_principal_point = False
        g.bundle_adjustment.refine_extra_params = False
    return o


def _jsonable(d):
    if isinstance(d, dict):
        return {k: _jsonable(v) for k, v in d.items()}
    if isinstance(d, set):
        return [_jsonable(v) for v in sorted(d)]
    if isinstance(d, (list, tuple)):
        return [_jsonable(v) for v in d]
    if isinstance(d, (bool, int, float, str)) or d is None:
        return d
    if isinstance(d, np.ndarray):
        return d.tolist()
    return str(d)


# ----------------------------------------------------------------------------- model reading
def _image_errors(rec, image) -> np.ndarray:
    """(M,) px reprojection errors of an image's observations (COLMAP pixels, same as the project's)."""
    pts = [(p.xy, rec.points3D[p.point3D_id].xyz) for p in image.points2D if p.has_point3D()]
    if not pts:
        return np.zeros(0)
    xy = np.array([p[0] for p in pts], dtype=np.float64)
    X = np.array([p[1] for p in pts], dtype=np.float64)
    Xc = image.cam_from_world() * X
    proj = image.camera.img_from_cam(Xc, check_cheirality=False)
    return np.linalg.norm(np.asarray(proj) - xy, axis=1)


def reprojection_errors(rec) -> tuple[float, dict]:
    """(mean px error over every observation, image name -> mean px error) of a pycolmap Reconstruction."""
    per_image, all_err = {}, []
    for image_id in sorted(rec.reg_image_ids()):
        image = rec.images[image_id]
        e = _image_errors(rec, image)
        per_image[image.name] = float(e.mean()) if e.size else float("nan")
        all_err.append(e)
    errs = np.concatenate(all_err) if all_err else np.zeros(0)
    return (float(errs.mean()) if errs.size else float("nan")), per_image


def mean_reprojection_error(model_dir: str | os.PathLike) -> float:
    """Mean reprojection error (px) over every observation of the COLMAP model saved in ``model_dir``.

    Recomputed from the files alone (binary or text model): each observation's 2D keypoint against the
    projection of its 3D point through the image's ``cam_from_world`` (rig-aware) and camera.
    (COLMAP's own ``compute_mean_reprojection_error`` averages per-point track errors instead.)
    """
    pycolmap = import_pycolmap()
    path = Path(model_dir)
    if not path.is_dir():
        raise OrbitFileNotFoundError(f"COLMAP model folder {path} does not exist")
    rec = pycolmap.Reconstruction(str(path))
    return reprojection_errors(rec)[0]


def read_model(rec, index: int, path: Path, layout: CameraLayout, rig: RigSpec | None, camera_ids: dict | None = None) -> SfmModel:
    """:class:`SfmModel` of a pycolmap Reconstruction (poses converted to world_from_X)."""
    world_from_camera = {}
    for image_id in rec.reg_image_ids():
        image = rec.images[image_id]
        world_from_camera[image.name] = np.linalg.inv(matrix_from_rigid(image.cam_from_world()))
    world_from_rig = None
    if rig is not None:
        # COLMAP's rig frame is the reference camera: world_from_rig = world_from_ref @ ref_from_rig.
        ref_from_rig = np.linalg.inv(rig.cameras[0][1])
        prefix = rig.names[0] + "/"
        world_from_rig = {}
        for frame_id in rec.reg_frame_ids():
            frame = rec.frames[frame_id]
            names = [rec.images[d.id].name for d in frame.data_ids if rec.exists_image(d.id)]
            ref = [n for n in names if n.startswith(prefix)]
            frame_name = (ref[0] if ref else names[0]).split("/", 1)[1]
            world_from_ref = np.linalg.inv(matrix_from_rigid(frame.rig_from_world))
            world_from_rig[frame_name] = world_from_ref @ ref_from_rig
        world_from_rig = dict(sorted(world_from_rig.items()))
    mean_err, per_image = reprojection_errors(rec)
    intrinsics = {}
    for entry in layout:
        key = entry.key
        cid = None if camera_ids is None else camera_ids.get(key)
        if cid is None:
            cid = next((rec.images[i].camera_id for i in rec.reg_image_ids()
                        if rec.images[i].name.startswith(entry.prefix)), None)
        if cid is not None and rec.exists_camera(cid):
            c = rec.cameras[cid]
            intrinsics[key] = {"K": K_from_colmap_camera(c).tolist(), "model": c.model.name,
                               "params": [float(p) for p in c.params]}
    return SfmModel(index=index, path=path, world_from_camera=dict(sorted(world_from_camera.items())),
                    world_from_rig=world_from_rig, image_names=sorted(world_from_camera),
                    num_points3D=int(rec.num_points3D()), mean_reprojection_error=mean_err,
                    reprojection_error_per_image=per_image, intrinsics=intrinsics)


# ----------------------------------------------------------------------------- the pipeline
def reconstruct(image_dir: str | os.PathLike, cameras, *, rig: RigSpec | None = None,
                work_dir: str | os.PathLike, options: SfmOptions | None = None,
                frames: Sequence[str] | None = None, progress: Progress | None = None,
                windows: WindowSpec | None = None) -> SfmResult:
    """Run SfM: extract_features -> (apply_rig_config) -> match -> incremental / global mapping.

    Args:
        image_dir: without a rig, the folder of the frames; with a rig, the folder holding one
            subfolder per rig camera (same file name = same frame).
        cameras: a :class:`CameraSpec` (without a rig; or shared by every rig camera), or one per
            rig camera in ``rig.cameras`` order. K is in the project convention (cx = (W - 1) / 2).
        rig: a :class:`RigSpec` with known ``rig_from_camera`` extrinsics (kept rigid: COLMAP's
            ``ba_refine_sensor_from_rig`` and the global mapper's ``refine_sensor_from_rig`` are off).
        work_dir: output folder: ``database.db`` and ``models/NN/`` (COLMAP binary, NN = rank, largest
            first). An existing database and models there are replaced.
        options: :class:`SfmOptions` (default ``SfmOptions()``).
        frames: file names to use (default: every image in the folder, or in the first rig camera's
            folder), e.g. the keyframes only; the others can be posed later by
            :func:`~orbit_dataset.sfm.register.register_frames`. Sequential matching follows name order.
        progress: ``progress(stage, done, total)`` with stages ``extract`` (cameras), ``rig``,
            ``match``, ``map`` (registered images; total = images; windows when windowed), ``write`` (models).
        windows: map the frames in overlapping windows stitched into one model per chain
            (:mod:`orbit_dataset.sfm.windows`; incremental mapper only), when there are more frames
            than one window holds; None: one mapping over every frame. The result's
            ``options["windows"]`` records the spec and each window.

    Returns:
        :class:`SfmResult`; its ``models`` is empty when no model could be built (e.g. textureless
        images give no features or matches); ``result.best`` then raises :class:`SfmError`.
    """
    pycolmap = import_pycolmap()
    options = SfmOptions() if options is None else options
    image_dir, work_dir = Path(image_dir), Path(work_dir)
    if rig is not None and not isinstance(rig, RigSpec):
        raise InvalidInputError(f"rig must be a RigSpec or None; got {type(rig).__name__}")
    layout = camera_layout(image_dir, cameras, rig, frames)
    n_images = len(layout.image_names)
    if n_images < 2:
        raise InvalidInputError(f"SfM needs at least 2 images; found {n_images} in {image_dir}")
    if options.mapper == "global":
        global_options(options, layout.all_fixed, layout.any_fixed, rig is not None)  # validates before any work
        if windows is not None:
            raise InvalidInputError("windowed mapping needs the incremental mapper (mapper='incremental'); "
                                    "GLOMAP maps every frame at once")
    work_dir.mkdir(parents=True, exist_ok=True)
    database_path = work_dir / "database.db"
    for stale in (database_path, Path(str(database_path) + "-wal"), Path(str(database_path) + "-shm")):
        stale.unlink(missing_ok=True)
    shutil.rmtree(work_dir / "models", ignore_errors=True)
    shutil.rmtree(work_dir / "mapper", ignore_errors=True)
    timings = {}
    with quiet_pycolmap(options.verbose):
        pycolmap.set_random_seed(options.seed)
        t = time.perf_counter()
        camera_ids = extract(database_path, image_dir, layout, options, progress)
        timings["extract"] = time.perf_counter() - t
        if rig is not None:
            t = time.perf_counter()
            _report(progress, "rig", 0, 1)
            with pycolmap.Database.open(str(database_path)) as db:
                pycolmap.apply_rig_config([rig_config(rig)], db)
            _report(progress, "rig", 1, 1)
            timings["rig"] = time.perf_counter() - t
        t = time.perf_counter()
        match(database_path, options, rig is not None, progress)
        timings["match"] = time.perf_counter() - t
        t = time.perf_counter()
        mapper_dir = work_dir / "mapper"
        mapper_dir.mkdir()
        plan = MapperPlan(database_path, image_dir, mapper_dir, options, layout, camera_ids, rig is not None)
        mapped = map_plan(plan, windows, progress)
        timings["map"] = time.perf_counter() - t
    used = {"options": options.to_dict(), "cameras": {c.key: c.spec.to_dict() for c in layout},
            "rig": None if rig is None else rig.to_dict(), "mapper_options": mapped.mapper_options}
    if mapped.windows is not None:
        used["windows"] = mapped.windows
    recs = mapped.reconstructions
    t = time.perf_counter()
    recs = [r for r in recs if r.num_reg_images() > 0]
    recs.sort(key=lambda r: (-r.num_reg_images(), -r.num_points3D()))
    models = []
    for k, rec in enumerate(recs):
        _report(progress, "write", k, len(recs))
        path = work_dir / "models" / f"{k:02d}"
        path.mkdir(parents=True)
        rec.write(str(path))
        models.append(read_model(rec, k, path, layout, rig, camera_ids))
    _report(progress, "write", len(recs), len(recs))
    shutil.rmtree(mapper_dir, ignore_errors=True)
    timings["write"] = time.perf_counter() - t
    return SfmResult(models=models, database_path=database_path, image_dir=image_dir, image_names=layout.image_names,
                     options=used, timings=timings)


@dataclass(frozen=True)
class Mapped:
    """What a mapping run made: the pycolmap Reconstructions (unsorted, possibly empty), the mapper
    options it ran with (JSON-able; None when nothing matched), and the windowed run's record."""

    reconstructions: list
    mapper_options: dict | None
    windows: dict | None = None


def map_plan(plan: MapperPlan, windows: WindowSpec | None = None, progress: Progress | None = None) -> Mapped:
    """Run the mapper of ``plan.options`` on the plan's database: windowed when ``windows`` is given
    and there are more frames than one window holds (incremental only), else one run over every
    image (incremental or global)."""
    pycolmap = import_pycolmap()
    options, n_images = plan.options, plan.n_images
    if windows is not None and plan.layout.n_frames > windows.size:
        def make_options():
            return incremental_options(options, plan.fixed_camera_ids, plan.layout.all_fixed, plan.rig)

        recs, records = map_windows(plan, windows, make_options, progress=progress)
        return Mapped(recs, _jsonable(make_options().todict()), {"spec": windows.to_dict(), "windows": records})
    with pycolmap.Database.open(str(plan.database_path)) as db:
        if db.num_verified_image_pairs() == 0:
            return Mapped([], None)  # nothing matched: no model (textureless or unrelated images)
    paths = (str(plan.database_path), str(plan.image_dir), str(plan.mapper_dir))
    if options.mapper == "incremental":
        o = incremental_options(options, plan.fixed_camera_ids, plan.layout.all_fixed, plan.rig)
        count = [0]

        def next_image():
            count[0] += 1
            _report(progress, "map", count[0], n_images)

        _report(progress, "map", 0, n_images)
        recs = pycolmap.incremental_mapping(*paths, options=o,
                                            next_image_callback=next_image if progress is not None else None)
    else:
        o = global_options(options, plan.layout.all_fixed, plan.layout.any_fixed, plan.rig)
        _report(progress, "map", 0, None)
        recs = pycolmap.global_mapping(*paths, options=o)
    _report(progress, "map", n_images, n_images)
    return Mapped(list(recs.values()), _jsonable(o.todict()))
