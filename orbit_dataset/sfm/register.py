"""Pose extra frames (e.g. non-keyframes) against an existing COLMAP model, without changing it.

Conventions as :mod:`orbit_dataset.sfm.colmap`: poses are ``world_from_camera`` / ``world_from_rig``
4x4 (``x_world = R @ x + t``, OpenCV camera axes) in the model's world frame and scale; keypoints
stay in COLMAP's pixel convention internally (the model's cameras use it too).
"""

from __future__ import annotations

import bisect
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orbit_dataset.errors import InvalidInputError, OrbitFileNotFoundError
from orbit_dataset.sfm.colmap import extract, matching_options, two_view_options
from orbit_dataset.sfm.layout import CameraLayout, camera_layout
from orbit_dataset.sfm.specs import (
    Progress,
    RigSpec,
    SfmOptions,
    SfmResult,
    _report,
    import_pycolmap,
    matrix_from_rigid,
    quiet_pycolmap,
)

#: RANSAC trials at least (COLMAP's default is 1000): the adaptive stopping rule (confidence 0.9999 at
#: the observed inlier ratio) decides beyond it; at the hundreds of correspondences and high inlier
#: ratios of frames next to a keyframe, 1000 trials made the solver the registration's largest cost.
MIN_RANSAC_TRIALS = 100


@dataclass
class RegisteredFrame:
    """The pose :func:`register_frames` found for one frame.

    Attributes:
        name: frame file name.
        world_from_rig: (4, 4) world_from_rig (caller's rig frame) with a rig, else None.
        world_from_camera: image name -> (4, 4) world_from_camera; empty when not registered.
        num_inliers: RANSAC inliers of the 2D-3D correspondences (0 when not registered).
        num_correspondences: 2D-3D correspondences found through matches to the model's tracks.
    """

    name: str
    world_from_rig: np.ndarray | None
    world_from_camera: dict
    num_inliers: int
    num_correspondences: int

    @property
    def registered(self) -> bool:
        return bool(self.world_from_camera)

    @property
    def pose(self) -> np.ndarray | None:
        """world_from_rig with a rig, else the single camera's world_from_camera; None if not registered."""
        if not self.registered:
            return None
        if self.world_from_rig is not None:
            return self.world_from_rig
        return next(iter(self.world_from_camera.values()))


def nearest_names(model_names: list[str], name: str, k: int) -> list[str]:
    """The ``k`` model image names nearest to ``name`` in sorted order (excluding ``name``)."""
    names = [n for n in model_names if n != name]
    i = bisect.bisect_left(names, name)
    lo, hi, out = i - 1, i, []
    while len(out) < k and (lo >= 0 or hi < len(names)):
        if hi < len(names) and (lo < 0 or hi - i <= i - 1 - lo):
            out.append(names[hi])
            hi += 1
        else:
            out.append(names[lo])
            lo -= 1
    return out


def register_frames(model_dir: str | os.PathLike, database_path: str | os.PathLike,
                    image_dir: str | os.PathLike, frame_names: Sequence[str], *, rig: RigSpec | None = None,
                    options: SfmOptions | None = None, num_neighbors: int = 4, max_error_px: float = 4.0,
                    min_num_inliers: int = 30, masks: dict | None = None,
                    progress: Progress | None = None) -> dict:
    """Give poses to extra frames against the model in ``model_dir``; the model is not modified.

    For each frame: its images' SIFT features go into the same database (reusing the model's
    cameras), each image is matched (with geometric verification) to the ``num_neighbors`` model
    images of the same camera nearest in file-name order, every verified match to a keypoint with
    a 3D point gives a 2D-3D correspondence, and the pose is estimated by LO-RANSAC + refinement
    (``pycolmap.estimate_and_refine_absolute_pose``, intrinsics held fixed at the model's).

    With a rig, all cameras' correspondences are pooled into one *generalized* absolute pose
    (``pycolmap.estimate_and_refine_generalized_absolute_pose`` with the model's ``cam_from_rig``):
    one rigid ``rig_from_world`` explains every face, which is stronger than posing the reference
    camera alone (it may see little) and enforces the known rig directly.

    Args:
        model_dir: a COLMAP model folder (e.g. ``SfmModel.path``).
        database_path: the database the model was built from (``SfmResult.database_path``).
        image_dir: the image root of that database (``SfmResult.image_dir``).
        frame_names: file names of the frames to pose (with a rig: present in every camera folder).
            Names already in the database reuse their features.
        rig: the :class:`RigSpec` used to build the model (None for a single camera).
        options: :class:`SfmOptions` for features, matching, seed and threads (default ``SfmOptions()``).
        num_neighbors: model images matched per new image.
        max_error_px: RANSAC reprojection threshold (px).
        min_num_inliers: fewer inliers leave the frame unregistered.
        masks: camera key (rig folder, or ``"camera"``) -> feature mask image for the new images (as
            ``CameraSpec.mask``: 0 = no features); give the masks the model was built with.
        progress: ``progress(stage, done, total)``: ``extract``, ``match``, ``register`` (frames).

    Returns:
        frame name -> :class:`RegisteredFrame` (``pose`` None when not registered). Poses are in the
        model's world frame and scale. Side effects: the new images' features and matches stay in the
        database (a later mapper run on it would see them); the pair list is written to
        ``<database folder>/register_pairs.txt``.
    """
    pycolmap = import_pycolmap()
    options = SfmOptions() if options is None else options
    model_dir, database_path, image_dir = Path(model_dir), Path(database_path), Path(image_dir)
    if not model_dir.is_dir():
        raise OrbitFileNotFoundError(f"COLMAP model folder {model_dir} does not exist")
    if not database_path.is_file():
        raise OrbitFileNotFoundError(f"COLMAP database {database_path} does not exist")
    if not isinstance(num_neighbors, int) or num_neighbors < 1:
        raise InvalidInputError(f"num_neighbors must be a positive integer; got {num_neighbors!r}")
    frame_names = list(frame_names)
    rec = pycolmap.Reconstruction(str(model_dir))
    reg_images = [rec.images[i] for i in rec.reg_image_ids()]
    camera_ids = model_camera_ids(rec, rig, model_dir)
    layout = camera_layout(image_dir, None, rig, frame_names)  # the model's cameras are reused
    with quiet_pycolmap(options.verbose):
        pycolmap.set_random_seed(options.seed)
        with pycolmap.Database.open(str(database_path)) as db:
            known = {im.name for im in db.read_all_images()}
        todo = layout.without(known)
        if len(todo):
            extract(database_path, image_dir, todo, options, progress, existing_camera_ids=camera_ids, masks=masks)
        model_by_prefix = {c.prefix: sorted(im.name for im in reg_images if im.name.startswith(c.prefix))
                           for c in layout}
        pairs = []
        for cam in layout:
            for name in cam.names:
                pairs += [(name, nb) for nb in nearest_names(model_by_prefix[cam.prefix], name, num_neighbors)]
        _report(progress, "match", 0, 1)
        pairs_path = database_path.parent / "register_pairs.txt"
        pairs_path.write_text("".join(f"{a} {b}\n" for a, b in pairs))
        pycolmap.match_image_pairs(str(database_path), matching_options=matching_options(options, rig is not None),
                                   pairing_options=pycolmap.ImportedPairingOptions(match_list_path=str(pairs_path)),
                                   verification_options=two_view_options(options), device=pycolmap.Device.cpu)
        _report(progress, "match", 1, 1)
        with pycolmap.Database.open(str(database_path)) as db:
            ids = {im.name: im.image_id for im in db.read_all_images()}
            corr = {}
            for name, nb in pairs:
                corr.setdefault(name, []).append(_correspondences(db, rec, ids[name], rec.find_image_with_name(nb)))
            keypoints = {name: db.read_keypoints(ids[name])[:, :2].astype(np.float64) for name in corr}
        model = ModelCameras(rec, layout, camera_ids, rig)
        solver = PoseSolver(options.seed, max_error_px, min_num_inliers)
        out = {}
        for k, frame in enumerate(frame_names):
            _report(progress, "register", k, len(frame_names))
            out[frame] = _estimate(model, frame, corr, keypoints, solver)
        _report(progress, "register", len(frame_names), len(frame_names))
    return out


def model_camera_ids(rec, rig: RigSpec | None, model_dir) -> dict:
    """camera key (rig folder, or ``"camera"`` without a rig) -> the model's camera id of that camera."""
    reg_images = [rec.images[i] for i in rec.reg_image_ids()]
    if rig is None:
        cam_ids = sorted({im.camera_id for im in reg_images})
        if len(cam_ids) != 1:
            raise InvalidInputError(f"the model in {model_dir} has {len(cam_ids)} cameras; give its RigSpec")
        return {"camera": cam_ids[0]}
    camera_ids = {}
    for folder in rig.names:
        ids = {im.camera_id for im in reg_images if im.name.startswith(folder + "/")}
        if len(ids) != 1:
            raise InvalidInputError(f"rig camera {folder!r} has {len(ids)} cameras in the model {model_dir}")
        camera_ids[folder] = ids.pop()
    return camera_ids


def register_result_frames(result: SfmResult, frame_names: Sequence[str], *, rig: RigSpec | None = None,
                           model_index: int = 0, **kwargs) -> dict:
    """:func:`register_frames` against ``result.models[model_index]`` of a :func:`reconstruct` result."""
    return register_frames(result.models[model_index].path, result.database_path, result.image_dir, frame_names,
                           rig=rig, **kwargs)


def _correspondences(db, rec, new_id: int, nb_image) -> dict:
    """new keypoint index -> point3D id, through the verified matches of (new image, model image)."""
    if nb_image is None:
        return {}
    tvg = db.read_two_view_geometry(new_id, nb_image.image_id)
    matches = np.asarray(tvg.inlier_matches).reshape(-1, 2)
    out = {}
    points2D = nb_image.points2D
    for i_new, i_nb in matches:
        p = points2D[int(i_nb)]
        if p.has_point3D():
            out.setdefault(int(i_new), p.point3D_id)
    return out


def _estimate(model: ModelCameras, frame: str, corr: dict, keypoints: dict, solver: PoseSolver) -> RegisteredFrame:
    rec = model.rec
    p2d, p3d, cam_idx = [], [], []
    for c, prefix in enumerate(cam.prefix for cam in model.layout):
        name = prefix + frame
        merged = {}
        for d in corr.get(name, []):
            for i_new, pid in d.items():
                merged.setdefault(i_new, pid)
        for i_new, pid in sorted(merged.items()):
            p2d.append(keypoints[name][i_new])
            p3d.append(rec.points3D[pid].xyz)
            cam_idx.append(c)
    return pose_from_correspondences(model, frame, p2d, p3d, cam_idx, solver)


@dataclass(frozen=True)
class ModelCameras:
    """A model's cameras as frames are posed against it.

    Attributes:
        rec: the ``pycolmap.Reconstruction`` (its cameras and, with a rig, its ``cam_from_rig``).
        layout: the :class:`~orbit_dataset.sfm.layout.CameraLayout` of the frames to pose.
        camera_ids: :func:`model_camera_ids`.
        rig: the :class:`RigSpec` (None: one camera; the generalized absolute pose with a rig).
    """

    rec: object
    layout: CameraLayout
    camera_ids: dict
    rig: RigSpec | None


@dataclass(frozen=True)
class PoseSolver:
    """LO-RANSAC settings of :func:`pose_from_correspondences`: the seed, the inlier threshold (px)
    and the fewest inliers a pose is accepted with."""

    seed: int = 0
    max_error_px: float = 4.0
    min_num_inliers: int = 30


def pose_from_correspondences(model: ModelCameras, frame: str, p2d, p3d, cam_idx,
                              solver: PoseSolver = PoseSolver()) -> RegisteredFrame:
    """LO-RANSAC + refinement of one frame's pose from pooled 2D-3D correspondences (intrinsics fixed).

    Args:
        model: the model's cameras (:class:`ModelCameras`).
        frame: the frame's file name.
        p2d: (N, 2) keypoints in COLMAP's pixel convention (pixel centres at +0.5);
        p3d: (N, 3) model points; cam_idx: (N,) index into ``model.layout`` of each keypoint's camera.
        solver: :class:`PoseSolver`.
    """
    pycolmap = import_pycolmap()
    rec, layout, camera_ids, rig = model.rec, model.layout, model.camera_ids, model.rig
    seed, max_error_px, min_num_inliers = solver.seed, solver.max_error_px, solver.min_num_inliers
    image_of = [cam.prefix + frame for cam in layout]
    n = len(p2d)
    empty = RegisteredFrame(frame, None, {}, 0, n)
    if n < max(min_num_inliers, 6):
        return empty
    p2d, p3d = np.array(p2d, dtype=np.float64), np.array(p3d, dtype=np.float64)
    refine = pycolmap.AbsolutePoseRefinementOptions()
    refine.refine_focal_length = False
    refine.refine_extra_params = False
    cameras = [rec.cameras[camera_ids[cam.key]] for cam in layout]
    if rig is None:
        est = pycolmap.AbsolutePoseEstimationOptions()
        est.ransac.max_error = max_error_px
        est.ransac.random_seed = seed
        est.ransac.min_num_trials = MIN_RANSAC_TRIALS
        ans = pycolmap.estimate_and_refine_absolute_pose(p2d, p3d, cameras[0], est, refine)
        if ans is None or int(ans["num_inliers"]) < min_num_inliers:
            return RegisteredFrame(frame, None, {}, 0 if ans is None else int(ans["num_inliers"]), n)
        T = np.linalg.inv(matrix_from_rigid(ans["cam_from_world"]))
        return RegisteredFrame(frame, None, {image_of[0]: T}, int(ans["num_inliers"]), n)
    cams_from_ref = []
    for cam in layout:
        cid = camera_ids[cam.key]
        rig_model = next(r for r in rec.rigs.values()
                         if r.has_sensor(pycolmap.sensor_t(pycolmap.SensorType.CAMERA, cid)))
        sensor = pycolmap.sensor_t(pycolmap.SensorType.CAMERA, cid)
        cams_from_ref.append(pycolmap.Rigid3d() if rig_model.is_ref_sensor(sensor)
                             else rig_model.sensor_from_rig(sensor))
    ransac = pycolmap.RANSACOptions()
    ransac.max_error = max_error_px
    ransac.random_seed = seed
    ransac.min_num_trials = MIN_RANSAC_TRIALS
    ans = pycolmap.estimate_and_refine_generalized_absolute_pose(p2d, p3d, cam_idx, cams_from_ref, cameras,
                                                                 ransac, refine)
    if ans is None or int(ans["num_inliers"]) < min_num_inliers:
        return RegisteredFrame(frame, None, {}, 0 if ans is None else int(ans["num_inliers"]), n)
    ref_from_world = matrix_from_rigid(ans["rig_from_world"])
    world_from_ref = np.linalg.inv(ref_from_world)
    world_from_camera = {name: world_from_ref @ np.linalg.inv(matrix_from_rigid(c))
                         for name, c in zip(image_of, cams_from_ref)}
    world_from_rig = world_from_ref @ np.linalg.inv(rig.cameras[0][1])
    return RegisteredFrame(frame, world_from_rig, world_from_camera, int(ans["num_inliers"]), n)
