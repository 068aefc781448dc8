"""What ``orbit annotate`` is asked to do: :class:`AnnotateConfig`, validated once, when it is built.

The CLI (:mod:`orbit_dataset.cli.annotate`) builds one from its flags and
:func:`orbit_builder.annotate.pipeline.annotate` runs it; the report records it
(:meth:`AnnotateConfig.to_dict`, the report's ``options.arguments``). Every default is declared
here once (the CLI's flags take theirs from this class).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Mapping

from orbit_builder.sources.options import typed_options
from orbit_dataset.errors import InvalidInputError

MAPPERS = ("incremental", "global")
PROJECTIONS = (None, "equirectangular")
#: The rig's cube faces (``flip_face`` names one of them).
FACE_NAMES = ("front", "right", "back", "left")
#: The smallest cube face side (px) the rig SfM is run on.
MIN_FACE_SIZE = 64


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


@dataclass(frozen=True)
class AnnotateConfig:
    """How a 360° video is annotated (docs/annotation.md). Validated when built: a bad value is
    refused then (:class:`~orbit_dataset.errors.InvalidInputError` naming the option and the fix),
    before any decoding.

    Attributes:
        start, end: source time range (s; ``end`` None: to the end of the video).
        stride: SfM keyframe step (frames).
        face_size: cube face side (px, >= :data:`MIN_FACE_SIZE`).
        mapper: ``"incremental"`` (COLMAP) or ``"global"`` (GLOMAP).
        workers: threads (-1: every core).
        license, attribution: the source's, for the recipe.
        scale_factor / camera_height: metric scale (:mod:`.scale`): multiply the trajectory by
            ``scale_factor``, or scale it so the camera is ``camera_height`` metres above the
            ground plane; neither: SfM scale (or the depth hook given to ``annotate``).
        crop_hfov_deg: HFOV of the cross-validation crops; cross_validation: run it.
        flip_face: declare that face's yaw with the wrong sign (a wrong rig, for checks).
        seed: the random seed of every RANSAC and mapper.
        name: recipe/release name (None: from the file name).
        keep_images: keep the cut faces and crops in ``out/work``.
        upsample: SIFT on 2x-upsampled faces; None: only below
            :data:`orbit_builder.annotate.rig.UPSAMPLE_BELOW_PX`, and again upsampled when the
            first try covers too few keyframes (:func:`orbit_builder.annotate.rig.run_rig_sfm_auto`).
        mask: an equirectangular image file, black where no feature may be taken (sky, own
            vehicle, a logo), fixed in the rig; None: no mask.
        projection: None (the file must be the whole sphere by its metadata or frames) or
            ``"equirectangular"`` (declared, not tested).
    """

    start: float = 0.0
    end: float | None = None
    stride: int = 3
    face_size: int = 512
    mapper: str = "incremental"
    workers: int = -1
    license: str = "unknown"
    attribution: str = "unknown"
    scale_factor: float | None = None
    camera_height: float | None = None
    crop_hfov_deg: float = 90.0
    cross_validation: bool = True
    flip_face: str | None = None
    seed: int = 0
    name: str | None = None
    keep_images: bool = False
    upsample: bool | None = None
    mask: str | None = None
    projection: str | None = None

    def __post_init__(self):
        if not _is_number(self.start) or self.start < 0:
            raise InvalidInputError(f"--start must be a time >= 0 s; got {self.start!r}")
        if self.end is not None and (not _is_number(self.end) or self.end <= self.start):
            raise InvalidInputError(f"--end must be a time after --start ({self.start} s); got {self.end!r}")
        if not _is_int(self.stride) or self.stride < 1:
            raise InvalidInputError(f"--stride must be a positive integer; got {self.stride!r}")
        if not _is_int(self.face_size) or self.face_size < MIN_FACE_SIZE:
            raise InvalidInputError(f"--face-size must be an integer >= {MIN_FACE_SIZE} px; got {self.face_size!r}")
        if self.mapper not in MAPPERS:
            raise InvalidInputError(f"--mapper must be {' or '.join(MAPPERS)}; got {self.mapper!r}")
        if not _is_int(self.workers) or not (self.workers == -1 or self.workers >= 1):
            raise InvalidInputError(f"--workers must be -1 (every core) or an integer >= 1; got {self.workers!r}")
        if self.scale_factor is not None and self.camera_height is not None:
            raise InvalidInputError("give --scale or --camera-height, not both")
        if self.scale_factor is not None and not (_is_number(self.scale_factor) and self.scale_factor > 0):
            raise InvalidInputError(f"--scale must be > 0; got {self.scale_factor!r}")
        if self.camera_height is not None and not (_is_number(self.camera_height) and self.camera_height > 0):
            raise InvalidInputError(f"--camera-height must be > 0 metres; got {self.camera_height!r}")
        if not _is_number(self.crop_hfov_deg) or not 0 < self.crop_hfov_deg < 180:
            raise InvalidInputError(f"--crop-hfov must be between 0 and 180 degrees; got {self.crop_hfov_deg!r}")
        if self.flip_face is not None and self.flip_face not in FACE_NAMES:
            raise InvalidInputError(f"flip_face must be one of {', '.join(FACE_NAMES)} or None; got {self.flip_face!r}")
        if not _is_int(self.seed):
            raise InvalidInputError(f"seed must be an integer; got {self.seed!r}")
        if self.upsample not in (None, True, False):
            raise InvalidInputError(f"upsample must be True, False or None (auto); got {self.upsample!r}")
        if self.projection not in PROJECTIONS:
            raise InvalidInputError(f"--projection must be equirectangular or not given; got {self.projection!r}")
        if self.mask is not None:
            object.__setattr__(self, "mask", str(self.mask))
        for flag in ("cross_validation", "keep_images"):
            if not isinstance(getattr(self, flag), bool):
                raise InvalidInputError(f"{flag} must be True or False; got {getattr(self, flag)!r}")

    @classmethod
    def from_options(cls, base: AnnotateConfig | None = None, options: Mapping | None = None) -> AnnotateConfig:
        """``base`` (default: the defaults) with ``options`` (fields by name) on top; a key that
        is no field is refused, naming it and the known ones."""
        if not options:
            return base if base is not None else cls()
        fields = dataclasses.asdict(base) if base is not None else {}
        return typed_options(cls, {**fields, **options}, "annotate()")

    def to_dict(self) -> dict:
        """Every option, JSON-able (the report's ``options.arguments`` holds them)."""
        return dataclasses.asdict(self)


