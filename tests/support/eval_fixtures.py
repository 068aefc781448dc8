"""A small release and synthetic predictions for the `orbit eval` tests (no video is rendered).

Six 30-frame clips of one synthetic street (one per rotation mode, various challenge tags), a
fake dataset folder recorded the way ``orbit_dataset.dataset.layout.Manifest`` records verified clips,
and four methods:

* ``good``: GT + 3 mm / 0.1 deg noise, in another world frame and scale (Sim(3) away);
* ``drift``: GT with a random-walk position drift and rotation jitter (:data:`DRIFT`):
  fails on ATE, on RPE-R or on both on three clips;
* ``partial``: ``good`` without clip ``c2`` and with frames 5-9 of ``c0`` dropped;
* ``broken``: a garbage file for ``c1``, an empty file for ``c3``, NaN rows in ``c4``.
"""

from __future__ import annotations

import functools
import json
import os
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from orbit_dataset.release.model import Clip, Source
from orbit_dataset.synthetic import trajectory
from orbit_dataset.synthetic.spec import parse_synthetic_url
from orbit_dataset.trajectories.container import Trajectory
from orbit_dataset.trajectories.files import write_tum
from orbit_dataset.views.sampler import sample_clip_spec, synthesize
from tests.support.tiny_release import make_release

URL = "synthetic://street?seed=3&w=256&h=128&fps=30&frames=60&tags=none&speed=6"
TAGS = [("crowd",), ("light", "texture"), (), ("speed",), ("crowd", "fluid"), ("ego",)]
MODES = ["original", "cinematic", "scan", "waypoints", "roll", "orbit"]
#: Per-clip (position drift m, rotation jitter rad) of method "drift": c1 fails on ATE, c2 on
#: RPE-R, c4 on both (the street is driven at 6 m/s, so a clip spans about 6 m).
DRIFT = [(0.1, 0.01), (3.0, 0.01), (0.3, 0.2), (0.5, 0.05), (3.0, 0.2), (0.1, 0.01)]


def fake_source(sid: str = "street-a", url: str = URL) -> Source:
    """A source with well-formed (not measured) fingerprints: enough for everything but a real build."""
    spec = parse_synthetic_url(url)
    return Source(id=sid, url=url, license="CC-BY-4.0", attribution="test", projection="equirectangular",
                  width=spec.width, height=spec.height, fps=spec.fps, duration_s=spec.n_frames / spec.fps,
                  fingerprint_times=(0.0,), fingerprints=("0" * 16,))


def clip_of(cid: str, source: Source, frames, seed: int, tags=(), split="test", **spec_kw) -> Clip:
    world = parse_synthetic_url(source.url)
    t_all, world_from_rig = trajectory(world)
    frames = np.asarray(frames)
    spec = sample_clip_spec(seed, len(frames), world.fps, **spec_kw)
    return Clip(id=cid, source_id=source.id, split=split, source_times=t_all[frames],
                world_from_rig=world_from_rig[frames], scale_factor=1.0, rotation=spec.to_dict(),
                trajectory_hash=synthesize(spec).hash, tags=tuple(tags),
                frame_fingerprints=("0" * 16,) * len(frames), fps=world.fps)


@functools.lru_cache(maxsize=None)
def eval_release(extra_split: bool = True):
    """Release "evalrel": clips c0..c5 (split test, one per mode) and, with ``extra_split``, a
    clip ``t0`` in split "train"."""
    src = fake_source()
    clips = [clip_of(f"c{i}", src, range(i * 5, i * 5 + 30), 20 + i, tags=TAGS[i], mode=MODES[i],
                     noise="medium", frame_format="16:9-landscape") for i in range(6)]
    if extra_split:
        clips.append(clip_of("t0", src, range(0, 30), 40, split="train", mode="scan"))
    return make_release("evalrel", [src], clips)


def _noisy(poses: np.ndarray, rng, pos_sigma: float, rot_sigma_deg: float) -> np.ndarray:
    out = poses.copy()
    out[:, :3, 3] += rng.normal(scale=pos_sigma, size=(len(poses), 3))
    out[:, :3, :3] = Rotation.from_rotvec(np.deg2rad(rot_sigma_deg) * rng.normal(size=(len(poses), 3))
                                          ).as_matrix() @ poses[:, :3, :3]
    return out


def _other_frame(poses: np.ndarray, seed: int) -> np.ndarray:
    """The same trajectory in another world frame and scale (what a monocular method returns)."""
    rot = Rotation.from_euler("xyz", [20 + seed, -35, 50]).as_matrix()
    s, t = 0.37 + 0.05 * seed, np.array([3.0, -1.0, 2.0])
    out = poses.copy()
    out[:, :3, :3] = rot @ poses[:, :3, :3]
    out[:, :3, 3] = s * poses[:, :3, 3] @ rot.T + t
    return out


def _drifted(poses: np.ndarray, amount: float, rot_sigma: float, seed: int) -> np.ndarray:
    """A random-walk position drift (``amount`` m over the clip) and per-frame rotation jitter
    (``rot_sigma`` rad per axis)."""
    rng = np.random.default_rng(100 + seed)
    n = len(poses)
    out = poses.copy()
    out[:, :3, 3] += amount * np.cumsum(rng.normal(size=(n, 3)), axis=0) / np.sqrt(n)
    out[:, :3, :3] = Rotation.from_rotvec(rot_sigma * rng.normal(size=(n, 3))).as_matrix() @ poses[:, :3, :3]
    return out


def write_predictions(release, root: Path) -> dict[str, Path]:
    """Write the four methods' prediction folders under ``root``; returns {method: folder}."""
    root = Path(root)
    dirs = {m: root / m for m in ("good", "drift", "partial", "broken")}
    for d in dirs.values():
        d.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for i, clip in enumerate(release.clips):
        t, gt = clip.timestamps, clip.world_from_camera()
        good = _other_frame(_noisy(gt, rng, 0.003, 0.1), i)
        write_tum(dirs["good"] / f"{clip.id}.txt", Trajectory(t, good))
        write_tum(dirs["drift"] / f"{clip.id}.txt",
                  Trajectory(t, _other_frame(_drifted(gt, *DRIFT[i % len(DRIFT)], i), i)))
        if clip.id == "c0":
            keep = np.r_[0:5, 10:len(t)]
            write_tum(dirs["partial"] / "c0.txt", Trajectory(t[keep], good[keep]))
        elif clip.id != "c2":
            write_tum(dirs["partial"] / f"{clip.id}.txt", Trajectory(t, good))
        if clip.id == "c1":
            (dirs["broken"] / "c1.txt").write_bytes(b"\x00\xffnot a trajectory\x89PNG")
        elif clip.id == "c3":
            (dirs["broken"] / "c3.txt").write_text("")
        else:
            write_tum(dirs["broken"] / f"{clip.id}.txt", Trajectory(t, good))
            if clip.id == "c4":
                with open(dirs["broken"] / "c4.txt", "a") as fh:
                    fh.write(f"{t[-1] + 1 / clip.fps:.9f} nan nan nan 0 0 0 1\n")
    return dirs


def fake_build(release, root: Path, clip_ids=None) -> Path:
    """A dataset folder whose manifest records ``clip_ids`` (default all) as built and verified,
    each with a small stand-in video, the way ``orbit_builder`` records completed clips."""
    from orbit_dataset.dataset.layout import ClipRecord, Manifest, file_stat
    from orbit_dataset.dataset.render_keys import RenderSettings, clip_key

    root = Path(root)
    manifest = Manifest.load(root)
    cfg = manifest.config(release.name)
    cfg.release_fingerprint = release.fingerprint()
    cfg.release_version = release.version
    for clip in release.clips:
        if clip_ids is not None and clip.id not in clip_ids:
            continue
        rel = f"videos/{release.name}/{clip.id}.mp4"
        video = root / rel
        video.parent.mkdir(parents=True, exist_ok=True)
        video.write_bytes(b"stand-in video " + clip.id.encode())
        size, mtime = file_stat(video)
        cfg.clips[clip.id] = ClipRecord(key=clip_key(release, clip, RenderSettings()), video=rel, video_size=size,
                                        video_mtime_ns=mtime, video_sha256="0" * 64, n_frames=clip.n_frames,
                                        match_fraction=1.0, max_distance=0)
    manifest.save()
    return root


def manifest_json(root: Path) -> dict:
    return json.loads((Path(root) / ".orbit" / "manifest.json").read_text())


def touch_later(path: Path) -> None:
    st = os.stat(path)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
