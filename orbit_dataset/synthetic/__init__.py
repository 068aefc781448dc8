"""Synthetic 360° world: procedurally textured street scenes ray-cast straight to
equirectangular frames, with exact ground-truth camera poses (``world_from_rig``,
metres), deterministic from a seed. Each challenge tag (crowd, ego, fluid, light,
speed, texture) is simulated, not just named; see ``docs/synthetic-world.md``.

Conventions: :mod:`orbit_dataset.conventions` (rig and world axes x right, y down,
z forward; the ground is y = 0). ``orbit_dataset.synthetic.video.render_video`` encodes a
world to a video file (PyAV); it is not imported here, so metadata code never loads PyAV.
"""

from orbit_dataset.synthetic.spec import (
    CHALLENGE_TAGS,
    SyntheticWorldSpec,
    is_synthetic_url,
    parse_synthetic_url,
)
from orbit_dataset.synthetic.world import (
    LocatedPoints,
    SyntheticWorld,
    get_world,
    iter_frames,
    locate_scene_points,
    render_frame,
    scene_points,
    trajectory,
)

__all__ = [
    "CHALLENGE_TAGS",
    "LocatedPoints",
    "SyntheticWorld",
    "SyntheticWorldSpec",
    "get_world",
    "is_synthetic_url",
    "iter_frames",
    "locate_scene_points",
    "parse_synthetic_url",
    "render_frame",
    "scene_points",
    "trajectory",
]
