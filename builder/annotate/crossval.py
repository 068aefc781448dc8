"""Stage 7 of :mod:`orbit_builder.annotate`: ground-truth cross-validation (paper Sec. 3.3 + supplement).

For each of the crops at yaw 90/180/270 (:data:`orbit_builder.annotate.faces.CROP_YAWS`, their own
HFOV and pixels, not the rig's faces): an independent single-camera SfM
(:func:`orbit_dataset.sfm.reconstruct`, PINHOLE with the known focal; pycolmap in place of the
paper's ORB-SLAM2) over the keyframes; its largest model is Sim(3)-aligned (Umeyama) to the rig
trajectory of the same crop camera (``world_from_rig @ rig_from_crop``) and scored by
:func:`orbit_dataset.evaluation.scoring.cross_validate`: ATE < 2 tau, RPE-r < 0.2, RPE*-t < 1.0 with
the supplement's tau(g) = median_i ||g_i - g_{i+3}||. The supplement prints the norm squared; a
squared distance compared with an ATE in metres changes meaning with the scale, so the plain
distance is used (both are recorded: ``tau`` and ``tau_squared_literal``). A face whose SfM fails,
or poses fewer than :data:`MIN_COMMON` common keyframes, fails.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from orbit_builder.annotate import sfm_settings
from orbit_builder.annotate.faces import CutFrames
from orbit_dataset.evaluation.crossval import cross_validate, tau_threshold
from orbit_dataset.geometry.rotations import make_pose
from orbit_dataset.sfm import CameraSpec, SfmOptions, reconstruct

MIN_COMMON = sfm_settings.CROSSVAL_MIN_COMMON
#: SIFT features per crop image as a fraction of the rig's per-face budget (:mod:`.sfm_settings`).
FEATURE_FRACTION = sfm_settings.CROSSVAL_FEATURE_FRACTION
#: Keyframes each crop keyframe is matched with (:mod:`.sfm_settings`).
SEQUENTIAL_OVERLAP = sfm_settings.CROSSVAL_OVERLAP


def cross_validate_faces(cut: CutFrames, keyframes: list[str], world_from_rig: dict, work_dir: Path,
                         options: SfmOptions, progress=None) -> dict:
    """face name -> {"passed", "ate", "rpe_r", "rpe_t", "tau", "thresholds", "checks", "n_frames", ...}.

    ``world_from_rig``: frame name -> final (aligned, scaled) rig pose of the keyframes of the segment.
    ``options``: the rig SfM's; each crop's SfM takes its mapper, SIFT octave, seed and threads, and
    every other option from :func:`.sfm_settings.crossval_options`.
    """
    opts = sfm_settings.crossval_options(options)
    out = {}
    for k, crop in enumerate(cut.crops):
        if progress is not None:
            progress(k)
        entry = {"yaw_deg": crop.yaw_deg, "hfov_deg": crop.hfov_deg, "size": cut.crop_size, "passed": False}
        camera = CameraSpec(cut.crop_size, cut.crop_size, cut.crop_K(), fixed=True, mask=cut.crop_masks.get(crop.name))
        try:
            res = reconstruct(cut.crop_dir / crop.name, camera, work_dir=work_dir / crop.name, options=opts,
                              frames=keyframes, windows=sfm_settings.CROSSVAL_WINDOWS if opts.mapper == "incremental" else None)
        except Exception as exc:  # noqa: BLE001 - a face whose SfM breaks simply fails the check
            out[crop.name] = {**entry, "error": f"{type(exc).__name__}: {exc}"}
            continue
        est = res.models[0].world_from_camera if res.models else {}
        common = sorted(set(est) & set(world_from_rig))
        entry["n_frames"] = len(common)
        entry["registered_fraction"] = len(est) / max(1, len(keyframes))
        if len(common) < MIN_COMMON:
            out[crop.name] = {**entry, "error": f"single-camera SfM posed {len(common)} of the rig's keyframes "
                                                f"(< {MIN_COMMON})"}
            continue
        rig_from_crop = make_pose(crop.rig_from_view)
        gt = np.stack([world_from_rig[n] @ rig_from_crop for n in common])
        e = np.stack([est[n] for n in common])
        cv = cross_validate(gt, e)
        entry.update(passed=bool(cv.passed), ate=cv.ate, rpe_r=cv.rpe_r, rpe_t=cv.rpe_t, tau=cv.tau,
                     tau_squared_literal=tau_threshold(gt, squared=True), thresholds=cv.thresholds,
                     checks={k2: bool(v) for k2, v in cv.checks.items()})
        out[crop.name] = entry
    return out


def failed_faces(cross: dict) -> list[str]:
    return [name for name, e in cross.items() if not e.get("passed")]
