"""What each stage of ``orbit annotate`` made, typed: the report (:mod:`.report`) and the recipe
(:mod:`.recipe`) are both written from an :class:`AnnotationRun`, never from each other.

:class:`StageClock` times the stages (``with clock.timed("registration"): ...``), the report's
``timings_s``.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from orbit_builder.annotate import crossval, segments
from orbit_builder.annotate.config import AnnotateConfig
from orbit_builder.annotate.faces import CutFrames
from orbit_builder.annotate.rig import RigSfm, keyframe_names
from orbit_builder.annotate.segments import Segment


class StageClock:
    """Seconds per stage, added up over every ``with clock.timed(stage)`` block of that stage."""

    def __init__(self):
        self.seconds: dict[str, float] = {}

    @contextmanager
    def timed(self, stage: str):
        t = time.perf_counter()
        try:
            yield
        finally:
            self.add(stage, time.perf_counter() - t)

    def add(self, stage: str, seconds: float) -> None:
        self.seconds[stage] = self.seconds.get(stage, 0.0) + float(seconds)


@dataclass(frozen=True)
class CrossValidationResult:
    """The cross-validation of one segment (:func:`.crossval.cross_validate_faces`).

    Attributes:
        faces: crop name -> its entry (``passed``, ``ate``, ``rpe_r``, ``rpe_t``, ``tau``,
            ``thresholds``, ... or ``error``); empty when it was not run.
        ran: False when cross-validation was switched off.
    """

    faces: dict = field(default_factory=dict)
    ran: bool = False

    @property
    def failed_faces(self) -> list[str]:
        return crossval.failed_faces(self.faces)


@dataclass(frozen=True)
class SegmentResult:
    """One segment once gravity-aligned, scaled and cross-validated.

    Attributes:
        segment: the :class:`~.segments.Segment` (its ``world_from_rig`` final: aligned, scaled).
        gravity: :func:`.gravity.ground_plane`'s result (``method``, ``up``, ``point``, ...).
        scale: the scale estimate (:mod:`.scale`) with ``factor_applied``.
        aligned_from_model: (4, 4) the rotation and translation applied to the model's poses.
        baseline_ratio: :func:`.refusals.check_baseline` of the largest segment (None for the others).
        cross_validation: :class:`CrossValidationResult`.
    """

    segment: Segment
    gravity: dict
    scale: dict
    aligned_from_model: np.ndarray
    baseline_ratio: dict | None
    cross_validation: CrossValidationResult

    @property
    def index(self) -> int:
        return self.segment.index

    @property
    def tum(self) -> str:
        """Its trajectory file, relative to the output folder."""
        return f"segments/{self.segment.index:02d}.tum"

    @property
    def start_s(self) -> float:
        return float(self.segment.times[0])

    @property
    def end_s(self) -> float:
        return float(self.segment.times[-1])

    @property
    def n_frames(self) -> int:
        return len(self.segment.frames)

    @property
    def failed_faces(self) -> list[str]:
        return self.cross_validation.failed_faces

    @property
    def scale_method(self) -> str:
        """The scale's method when it was accepted, else ``"none"`` (the trajectory is at SfM scale)."""
        return self.scale["method"] if self.scale.get("accepted") else "none"


@dataclass(frozen=True)
class AnnotationRun:
    """Every stage's result of one annotation.

    Attributes:
        video: what was annotated (as given).
        config: the :class:`AnnotateConfig`.
        depth_hook: a metric-depth hook was given.
        cut: the cut faces and crops (:class:`~.faces.CutFrames`).
        refusal_checks: :func:`.refusals.check_frames`' record (static, cut, short, dark).
        sfm: the rig SfM (:class:`~.rig.RigSfm`, with the upsample retry if any).
        segments: the :class:`SegmentResult` of every segment, largest first.
        masked_fraction: masked fraction of each face and crop (None without a mask).
        timings: seconds per stage (:class:`StageClock`).
        projection: the full-sphere decision on the range annotated
            (:meth:`orbit_dataset.media.projection.ProjectionDecision.to_dict`; None for ``synthetic://``).
    """

    video: str
    config: AnnotateConfig
    depth_hook: bool
    cut: CutFrames
    refusal_checks: dict
    sfm: RigSfm
    segments: tuple[SegmentResult, ...]
    masked_fraction: dict | None
    timings: dict
    projection: dict | None = None

    @property
    def best(self) -> SegmentResult:
        return self.segments[0]

    @property
    def keyframes(self) -> list[str]:
        return keyframe_names(self.cut, self.config.stride)

    @property
    def registered_fraction(self) -> float:
        """Frames with an estimated (not interpolated) pose / frames in the range."""
        estimated = sum(sum(h != "interpolated" for h in s.segment.how) for s in self.segments)
        return estimated / len(self.cut.names)

    def arguments(self) -> dict:
        """The report's ``options.arguments``: the config (:meth:`AnnotateConfig.to_dict`; its
        ``scale_factor`` also as ``scale``, the report's older name) and what the run decided."""
        cfg = self.config
        return {**cfg.to_dict(), "scale": cfg.scale_factor, "depth_hook": self.depth_hook,
                "sift_first_octave": self.sfm.options.sift_first_octave,
                "upsample_retry": None if self.sfm.retry is None else self.sfm.retry.to_dict(),
                "masked_fraction": self.masked_fraction, "register_neighbors": segments.REGISTER_NEIGHBORS,
                "crossval_feature_fraction": crossval.FEATURE_FRACTION}
