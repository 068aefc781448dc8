"""Stage 4 of :mod:`orbit_builder.annotate`: every frame gets a pose, per connected reconstruction.

Each SfM model (largest first) is a *segment*: the frames from its first to its last keyframe (and
up to stride - 1 frames beyond; frames already taken by a larger segment excepted). Keyframes posed
by the mapper are ``keyframe``; every other frame of the range is registered against the model ->
``registered``: first by tracking the model's observed points of the nearest keyframes into it
(:func:`orbit_dataset.sfm.track_frames`: KLT with a forward-backward check, one generalized absolute
pose for the rigid rig), and where that finds too few inliers by SIFT matching to the nearest model
images of each face (:func:`orbit_dataset.sfm.register_frames`, listed as ``sift_registered``,
the same pose solver); frames that still have no pose
are interpolated on SE(3) (slerp of the rotation, linear centre) between their estimated
neighbours -> ``interpolated`` (listed in the report). Poses are ``world_from_rig`` (4, 4) in the
model's world frame and scale until :mod:`.gravity` and :mod:`.scale` move them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from orbit_builder.annotate.faces import CutFrames
from orbit_dataset.sfm import RigSpec, SfmModel, SfmOptions, SfmResult, register_frames, track_frames

#: Segments with fewer frames are dropped.
MIN_SEGMENT_FRAMES = 5
#: Model images (per face, nearest in time) each non-keyframe image is tracked from / matched to when
#: it is registered: the keyframes on either side.
REGISTER_NEIGHBORS = 2


@dataclass
class Segment:
    """One connected reconstruction and the poses of its frames.

    Attributes:
        index: rank (0 = largest model).
        model: the :class:`SfmModel`.
        frames: (N,) indices into the range's frames, increasing and contiguous.
        times: (N,) source times (s).
        world_from_rig: (N, 4, 4) poses (model frame until aligned).
        how: N of ``keyframe`` / ``registered`` / ``interpolated``.
        inliers: frame index -> RANSAC inliers of a registered frame.
        sift_registered: frame indices the KLT tracker could not pose, registered by SIFT matching.
    """

    index: int
    model: SfmModel
    frames: np.ndarray
    times: np.ndarray
    world_from_rig: np.ndarray
    how: list
    inliers: dict
    sift_registered: list = field(default_factory=list)

    @property
    def estimated_fraction(self) -> float:
        return float(np.mean([h != "interpolated" for h in self.how]))

    @property
    def interpolated_frames(self) -> list[int]:
        return [int(f) for f, h in zip(self.frames, self.how) if h == "interpolated"]


def interpolate_poses(times_known: np.ndarray, poses_known: np.ndarray, times: np.ndarray) -> np.ndarray:
    """(M, 4, 4) SE(3) interpolation (slerp + lerp) of (K, 4, 4) poses at ``times`` inside their span."""
    slerp = Slerp(times_known, Rotation.from_matrix(poses_known[:, :3, :3]))
    out = np.tile(np.eye(4), (len(times), 1, 1))
    out[:, :3, :3] = slerp(times).as_matrix()
    for k in range(3):
        out[:, k, 3] = np.interp(times, times_known, poses_known[:, k, 3])
    return out


def build_segments(cut: CutFrames, result: SfmResult, rig: RigSpec, options: SfmOptions, *, stride: int = 1,
                   min_inliers: int = 30, num_neighbors: int = REGISTER_NEIGHBORS, progress=None) -> list[Segment]:
    """Segments of every model with >= MIN_SEGMENT_FRAMES frames, largest first (see module docstring).

    ``num_neighbors``: model images of each face a registered frame is matched to."""
    index_of = {n: i for i, n in enumerate(cut.names)}
    taken = np.zeros(len(cut.names), bool)
    segments = []
    for model in result.models:
        known = {index_of[n]: T for n, T in model.world_from_rig.items()}
        if not known:
            continue
        # up to stride - 1 frames beyond the first / last keyframe are tried too (registered, never extrapolated)
        lo, hi = max(0, min(known) - stride + 1), min(len(cut.names) - 1, max(known) + stride - 1)
        frames = [i for i in range(lo, hi + 1) if not taken[i]]
        if len(frames) < MIN_SEGMENT_FRAMES:
            continue
        # keep the segment contiguous: the longest run of untaken frames
        runs, run = [], [frames[0]]
        for i in frames[1:]:
            if i == run[-1] + 1:
                run.append(i)
            else:
                runs.append(run)
                run = [i]
        runs.append(run)
        frames = max(runs, key=len)
        todo = [cut.names[i] for i in frames if i not in known]
        inliers, sift = {}, set()
        if todo:
            reg = track_frames(model.path, result.image_dir, todo, rig=rig, num_neighbors=num_neighbors,
                               min_num_inliers=min_inliers, seed=options.seed, masks=cut.face_masks,
                               progress=progress)
            untracked = [n for n in todo if reg[n].world_from_rig is None]
            if untracked:
                reg.update(register_frames(model.path, result.database_path, result.image_dir, untracked, rig=rig,
                                           options=options, min_num_inliers=min_inliers, num_neighbors=num_neighbors,
                                           masks=cut.face_masks, progress=progress))
            for name, rf in reg.items():
                if rf.world_from_rig is not None:
                    known.setdefault(index_of[name], rf.world_from_rig)
                    inliers[index_of[name]] = rf.num_inliers
                    if name in untracked:
                        sift.add(index_of[name])
        keys = [i for i in frames if i in known]
        if len(keys) < 2:
            continue
        frames = [i for i in frames if keys[0] <= i <= keys[-1]]
        t = cut.times[frames]
        poses = interpolate_poses(cut.times[keys], np.stack([known[i] for i in keys]), t)
        how = []
        for k, i in enumerate(frames):
            if i in known:
                poses[k] = known[i]
                how.append("registered" if i in inliers else "keyframe")
            else:
                how.append("interpolated")
        taken[frames] = True
        segments.append(Segment(len(segments), model, np.array(frames), t, poses, how, inliers,
                                sorted(i for i in sift if i in frames)))
    return segments
