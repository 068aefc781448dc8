"""How wrong is a `wild` source's ground truth itself? Two independent reconstructions and the hat.

The independent check (benchmarks/independent_gt.py) compares one plain-pycolmap reconstruction of a
clip with its ground truth; the disagreement mixes both errors. Here two perspective crops of the same
source range are rendered at fixed, different directions (``--yaws``, two or more; yaw as
:mod:`orbit_dataset.conventions` declares it, a camera fixed on the rig), each reconstructed by plain
pycolmap exactly as the check does (tests/support/independent_gt.py: K fixed, COLMAP's defaults, one
thread, seeded). Each reconstruction gives ``world_from_rig = world_from_camera @ camera_from_rig``;
the three-cornered hat (orbit_dataset/evaluation/three_cornered_hat.py) then separates each one's own
error in the relative rotation ``rig_i_from_rig_j`` at gaps 10 and 30 source frames.

The crops are made here with OpenCV (``cv2.remap``, bicubic, through the conventions' equirectangular
mapping in ``geometry.camera``: longitude across the stored width, latitude down the stored height), not
by the package's renderer (its fixed-point maps, mip levels and encoder), and
the ground truth is read from the committed annotation (builder/authoring/wild/annotations/<source>/
segments/00.tum, world_from_rig per source frame).

    .venv/bin/python benchmarks/gt_three_hat.py --source alcatraz --frames 300:600
    .venv/bin/python benchmarks/gt_three_hat.py --source overpass --frames 0:120 --stride 1
"""

from __future__ import annotations

import argparse
import itertools
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from orbit_builder.authoring import wild  # noqa: E402
from orbit_dataset.errors import InvalidInputError  # noqa: E402
from orbit_dataset.evaluation.relative_rotation import independent_evidence  # noqa: E402
from orbit_dataset.evaluation.three_cornered_hat import three_cornered_hat  # noqa: E402
from orbit_dataset.geometry.camera import equirect_pixels_from_rays, intrinsics_from_hfov  # noqa: E402
from orbit_dataset.geometry.rotations import rotation_from_ypr  # noqa: E402
from orbit_dataset.media.video import VideoReader  # noqa: E402
from orbit_dataset.trajectories.files import read_trajectory  # noqa: E402
from tests.support.independent_gt import ClipFrames, extract, map_largest, match, quiet  # noqa: E402
from tests.support.paths import REAL360  # noqa: E402

GAPS = (10, 30)


def crop_maps(width: int, height: int, src_w: int, src_h: int, hfov: float, rig_from_camera: np.ndarray):
    """cv2.remap maps of a pinhole view (pixel centres at integers, OpenCV axes) into a W x H equirect,
    through the conventions' one mapping (:func:`orbit_dataset.geometry.camera.equirect_pixels_from_rays`)."""
    K = intrinsics_from_hfov(width, height, hfov)
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(K).T @ rig_from_camera.T
    uv = equirect_pixels_from_rays(rays, src_w, src_h)
    return uv[..., 0].astype(np.float32), uv[..., 1].astype(np.float32), K


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--source", choices=[s.id for s in wild.SOURCES], default="alcatraz")
    p.add_argument("--frames", default="300:600", help="source frames A:B (default 300:600)")
    p.add_argument("--stride", type=int, default=2, help="every K-th frame is given to COLMAP (must divide 10)")
    p.add_argument("--yaws", default="90,0,-90", help="the crops' yaws, two or more, degrees (default right, "
                   "front, left); the hat is taken for every two of them")
    p.add_argument("--hfov", type=float, default=100.0)
    p.add_argument("--size", default="400x300", help="crop size WxH (default 400x300)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args(argv)
    src = next(s for s in wild.SOURCES if s.id == a.source)
    lo, hi = (int(x) for x in a.frames.split(":"))
    yaws = [float(y) for y in a.yaws.split(",")]
    width, height = (int(x) for x in a.size.split("x"))
    t0 = time.perf_counter()
    traj = read_trajectory(REPO / "builder/authoring/wild/annotations" / src.id / "segments/00.tum")
    world_from_rig = np.asarray(traj.poses, dtype=np.float64)[lo:hi]
    n = len(world_from_rig)
    given = np.arange(0, n, a.stride)
    frames = {}
    with VideoReader(REAL360 / src.shared_name) as reader:
        for k, fr in enumerate(reader.frames()):  # source frame k is the k-th frame decoded
            if k >= hi:
                break
            if k >= lo and (k - lo) % a.stride == 0:
                frames[k - lo] = np.array(fr.data)
    src_h, src_w = next(iter(frames.values())).shape[:2]
    print(f"{src.id} source frames {lo}:{hi} (every {a.stride}), crops {width}x{height} at HFOV {a.hfov} deg, "
          f"yaws {yaws}; {platform.machine()}, python {platform.python_version()}", flush=True)
    rigs, out = [], {"source": src.id, "frames": [lo, hi], "stride": a.stride, "yaws": yaws, "hfov": a.hfov,
                     "size": [width, height], "seed": a.seed, "crops": [], "hat": []}
    with tempfile.TemporaryDirectory(prefix="orbit-hat-") as tmp:
        for yaw in yaws:
            rig_from_camera = rotation_from_ypr(yaw, 0.0, 0.0)
            mx, my, K = crop_maps(width, height, src_w, src_h, a.hfov, rig_from_camera)
            images = Path(tmp) / f"yaw{yaw:+.0f}" / "images"
            images.mkdir(parents=True)
            names = []
            for k in given:
                crop = cv2.remap(frames[k], mx, my, cv2.INTER_CUBIC, borderMode=cv2.BORDER_WRAP)
                names.append(f"{k:06d}.png")
                cv2.imwrite(str(images / names[-1]), np.ascontiguousarray(crop[..., ::-1]))
            camera_from_rig = np.eye(4)
            camera_from_rig[:3, :3] = rig_from_camera.T
            gt_cam = world_from_rig @ np.linalg.inv(camera_from_rig)
            clip = ClipFrames(f"{src.id}-yaw{yaw:+.0f}", images, given, tuple(names), K, width, height, gt_cam)
            db = images.parent / "database.db"
            with quiet():
                extract(clip, db)
                match(db, a.seed)
                n_models, est = map_largest(clip, db, images.parent / "sparse", a.seed)
            mask = np.zeros(n, bool)
            mask[given] = True
            ev = independent_evidence(gt_cam, est, given=mask) if n_models else None
            rigs.append(est @ camera_from_rig)
            row = {"yaw": yaw, "models": n_models, "registered": int(np.isfinite(est[:, 0, 0]).sum()),
                   "given": len(given), "check": None if ev is None else ev.to_dict()}
            out["crops"].append(row)
            meds = "-" if ev is None else " / ".join("-" if g["median_deg"] is None else f"{g['median_deg']:.3f}"
                                                     for g in ev.check.to_dict()["gaps"])
            print(f"  crop yaw {yaw:+.0f}: {row['registered']}/{len(given)} registered, check against the ground "
                  f"truth (median deg at gaps 10 / 30): {meds}, {'-' if ev is None else ev.status}", flush=True)
    for (ia, ib), gap in itertools.product(itertools.combinations(range(len(yaws)), 2), GAPS):
        try:
            hat = three_cornered_hat(world_from_rig, rigs[ia], rigs[ib], gap)
        except InvalidInputError as exc:  # too few frames registered in both crops
            print(f"  a = yaw {yaws[ia]:+.0f}, b = yaw {yaws[ib]:+.0f}, gap {gap}: {exc}", flush=True)
            continue
        out["hat"].append({"a_yaw": yaws[ia], "b_yaw": yaws[ib], **hat.to_dict()})
        print(f"  a = yaw {yaws[ia]:+.0f}, b = yaw {yaws[ib]:+.0f}, gap {gap}: {hat.n_pairs} pairs; disagreement RMS (median) deg: gt-a {hat.rms_deg[0]:.3f} "
              f"({hat.median_deg[0]:.3f}), gt-b {hat.rms_deg[1]:.3f} ({hat.median_deg[1]:.3f}), a-b "
              f"{hat.rms_deg[2]:.3f} ({hat.median_deg[2]:.3f}); own RMS error deg: gt {hat.sigma_deg[0]:.3f}, "
              f"a {hat.sigma_deg[1]:.3f}, b {hat.sigma_deg[2]:.3f} (variances {', '.join(f'{v:.4f}' for v in hat.variance_deg2)}); "
              f"upper bounds (9 in 10) gt {hat.sigma_upper_deg[0]:.3f}, a {hat.sigma_upper_deg[1]:.3f}, "
              f"b {hat.sigma_upper_deg[2]:.3f}",
              flush=True)
    out["seconds"] = time.perf_counter() - t0
    print(f"  {out['seconds']:.0f} s")
    if a.json:
        a.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
