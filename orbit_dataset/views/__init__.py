"""Seeded view trajectories (paper Sec. 3.3): from a clip's rotation seed, the field of
view, aspect ratio, rotation pattern and handheld noise of every frame, bit for bit.
"""


from orbit_dataset.views.motion import MODES
from orbit_dataset.views.sampler import (
    ClipSpec,
    sample_clip_spec,
    synthesize,
    synthesize_clip,
    trajectory_hash,
    verify_trajectory,
)

__all__ = [
    "ClipSpec", "MODES", "sample_clip_spec", "synthesize", "synthesize_clip", "trajectory_hash",
    "verify_trajectory"
]
