"""Is a video the whole sphere, stored equirectangular? The pure rule (numpy only).

Evidence, in order:

1. **An override** (``--projection equirectangular``): the user declares it; nothing is tested.
2. **Spherical metadata** (:mod:`orbit_dataset.media.spherical`: MP4 ``st3d``/``sv3d``,
   GSpherical V1 XML, Matroska ``StereoMode``/``Projection``), when the file has it: it decides.
   A projection other than equirectangular (cubemap, mesh, a flat video), a stereo layout
   (side by side, top-bottom) or crop bounds (VR180 cuts a quarter off each side) are refused.
3. **The frames** otherwise (:func:`measure_frame` on a few decoded frames, the median taken),
   with :data:`FRAME_THRESHOLDS`:

   * *seam*: the left and right edges are the same meridian, so columns 0 and W - 1 continue
     each other: their mean absolute grey difference is at most ``seam_max_ratio`` of that
     between columns a quarter turn apart (the difference of unrelated directions). A frame
     with under ``min_structure`` grey levels between such columns (a blank or rotationally
     uniform scene) gives no evidence, and no defect;
   * *poles*: the top and bottom rows are each one point of the sphere, so they are nearly
     constant along the row: their grey standard deviation is at most ``pole_max_ratio`` of the
     whole frame's;
   * *stereo*: two halves that look alike (normalised cross-correlation of blurred 128 x 64
     thumbnails of the halves at least ``stereo_min_ncc``) are two eyes when each half is a
     panorama of its own: side by side when each half's own edges continue each other (or the
     frame's do not), top-bottom when the rows where the halves meet are poles; neither below
     ``min_structure`` (a scene uniform along its rows has halves alike anyway).

   What the frames cannot tell: a panorama cropped a little in latitude whose top is a blank
   sky passes the pole test (a documented limit; give metadata or the override's opposite:
   convert it). The thresholds were set on the reference media of ``../shared/data/real360``
   (seam ratio <= 0.41, pole ratio <= 0.26 on the real panoramas and videos) against crops,
   VR180 and stereo pairs made from them (seam ratio >= 0.74, pole ratio >= 0.42):
   tests/orbit_dataset/media/test_projection.py.

The rule returns defects as data (:class:`SphereDefect`: a cause, what was seen, the value and
its limit); :func:`decide` wraps them in a :class:`ProjectionDecision` with a status.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orbit_dataset.conventions import EQUIRECTANGULAR
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.media.spherical import SphericalMetadata

#: Projection names an override may give.
OVERRIDES = (EQUIRECTANGULAR,)

#: Defect causes.
NOT_EQUIRECTANGULAR = "metadata-projection"
STEREO_METADATA = "metadata-stereo"
CROPPED_METADATA = "metadata-crop"
SEAM = "seam-discontinuous"
POLE_TOP = "top-row-not-a-pole"
POLE_BOTTOM = "bottom-row-not-a-pole"
SIDE_BY_SIDE = "side-by-side-stereo"
TOP_BOTTOM = "top-bottom-stereo"

#: Thumbnail size (width, height) the stereo test compares halves at.
THUMB = (128, 64)


@dataclass(frozen=True)
class FrameThresholds:
    """Limits of the frame test (module docstring).

    Attributes:
        seam_max_ratio: largest edge-column difference, as a fraction of the difference of
            columns a quarter turn apart.
        min_structure: grey levels (0-255) of difference between columns a quarter turn apart
            below which the seam test gives no evidence.
        pole_max_ratio: largest grey standard deviation along the top or bottom row, as a
            fraction of the whole frame's.
        stereo_min_ncc: smallest correlation of two halves taken as two eyes.
    """

    seam_max_ratio: float = 0.55
    min_structure: float = 4.0
    pole_max_ratio: float = 0.35
    stereo_min_ncc: float = 0.9

    def __post_init__(self) -> None:
        for name in ("seam_max_ratio", "min_structure", "pole_max_ratio", "stereo_min_ncc"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InvalidInputError(f"frame-test threshold {name} must be a non-negative number; got {v!r}")
        if self.stereo_min_ncc > 1:
            raise InvalidInputError(f"stereo_min_ncc is a correlation, at most 1; got {self.stereo_min_ncc!r}")


FRAME_THRESHOLDS = FrameThresholds()


@dataclass(frozen=True)
class FrameMeasures:
    """What :func:`measure_frame` measured on one frame (or the median over several)."""

    seam_ratio: float
    structure: float
    top_pole: float
    bottom_pole: float
    lr_ncc: float
    tb_ncc: float
    half_seam_ratio: float
    middle_pole: float

    def to_dict(self) -> dict:
        return {k: float(v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class SphereDefect:
    """One reason a video is not taken as the whole sphere.

    ``cause``: one of the module's cause names; ``seen``: what was found, in words a user
    reads ("side-by-side stereo (st3d)", "crop bounds left 0.25, right 0.25"); ``value`` and
    ``limit``: the measure and its threshold (None for metadata)."""

    cause: str
    seen: str
    value: float | None = None
    limit: float | None = None

    def to_dict(self) -> dict:
        return {"cause": self.cause, "seen": self.seen, "value": self.value, "limit": self.limit}


@dataclass(frozen=True)
class ProjectionDecision:
    """Outcome: ``status`` "full-sphere" or "not-full-sphere"; ``method`` "override", "metadata"
    or "frames"; ``defects`` (empty when full sphere); ``measures`` of the frame test, if run;
    ``conclusive``: False when the frames had too little structure along their rows to show
    anything (``min_structure``): "full sphere" then only means "nothing against it"."""

    status: str
    method: str
    defects: tuple[SphereDefect, ...] = ()
    measures: FrameMeasures | None = None
    metadata: SphericalMetadata | None = None
    conclusive: bool = True

    @property
    def full_sphere(self) -> bool:
        return self.status == "full-sphere"

    def to_dict(self) -> dict:
        return {"status": self.status, "method": self.method, "defects": [d.to_dict() for d in self.defects],
                "measures": None if self.measures is None else self.measures.to_dict(),
                "metadata": None if self.metadata is None else self.metadata.to_dict(), "conclusive": self.conclusive}


def _grey(frame: np.ndarray) -> np.ndarray:
    a = np.asarray(frame)
    if a.ndim == 3:
        a = a[..., :3].astype(np.float64) @ np.array([0.299, 0.587, 0.114])
    return a.astype(np.float64)


def _col_diff(g: np.ndarray, a: int, b: int) -> float:
    return float(np.mean(np.abs(g[:, a] - g[:, b])))


def _far_diff(g: np.ndarray) -> float:
    """Mean absolute difference of columns a quarter turn apart (unrelated directions)."""
    return float(np.mean(np.abs(g - np.roll(g, g.shape[1] // 4, axis=1))))


def _thumb(g: np.ndarray) -> np.ndarray:
    """Box-averaged thumbnail of about :data:`THUMB` (whole blocks; numpy only)."""
    h, w = g.shape
    by, bx = max(1, h // THUMB[1]), max(1, w // THUMB[0])
    hh, ww = (h // by) * by, (w // bx) * bx
    return g[:hh, :ww].reshape(hh // by, by, ww // bx, bx).mean(axis=(1, 3))


def _ncc(a: np.ndarray, b: np.ndarray) -> float:
    n = min(a.shape[0], b.shape[0]), min(a.shape[1], b.shape[1])
    a, b = a[: n[0], : n[1]] - a[: n[0], : n[1]].mean(), b[: n[0], : n[1]] - b[: n[0], : n[1]].mean()
    den = math.sqrt(float((a * a).sum()) * float((b * b).sum()))
    return float((a * b).sum() / den) if den > 1e-9 else 0.0


def measure_frame(frame: np.ndarray) -> FrameMeasures:
    """The frame test's measures of one decoded frame: uint8 (H, W, 3) RGB or (H, W) grey,
    stored pixels (whatever their ratio), H, W >= 8."""
    g = _grey(frame)
    h, w = g.shape
    if h < 8 or w < 8:
        raise InvalidInputError(f"a frame to test must be at least 8x8 pixels; got {w}x{h}")
    sd = max(float(g.std()), 1e-9)
    far = _far_diff(g)
    seam = _col_diff(g, 0, w - 1) / max(far, 1e-9)
    t = _thumb(g)
    th, tw = t.shape
    lr = _ncc(t[:, : tw // 2], t[:, tw // 2 :])
    tb = _ncc(t[: th // 2], t[th // 2 :])
    half = g[:, : w // 2]
    half_seam = _col_diff(half, 0, half.shape[1] - 1) / max(_far_diff(half), 1e-9)
    middle = max(float(g[h // 2 - 1].std()), float(g[h // 2].std())) / sd
    return FrameMeasures(seam_ratio=seam, structure=far, top_pole=float(g[0].std()) / sd,
                         bottom_pole=float(g[-1].std()) / sd, lr_ncc=lr, tb_ncc=tb,
                         half_seam_ratio=half_seam, middle_pole=middle)


def median_measures(measures: list[FrameMeasures]) -> FrameMeasures:
    """The per-field median over frames (one odd frame, a fade or a cut, does not decide)."""
    if not measures:
        raise InvalidInputError("the frame test needs at least one decoded frame")
    keys = list(measures[0].__dict__)
    return FrameMeasures(**{k: float(np.median([getattr(m, k) for m in measures])) for k in keys})


def frame_defects(m: FrameMeasures, thresholds: FrameThresholds = FRAME_THRESHOLDS) -> tuple[SphereDefect, ...]:
    """The frame rule (module docstring) on measures ``m``: the defects found, empty if none."""
    t = thresholds
    out = []
    seam_bad = m.structure >= t.min_structure and m.seam_ratio > t.seam_max_ratio
    if seam_bad:
        out.append(SphereDefect(SEAM, f"the left and right edges do not continue each other (their difference is "
                                      f"{m.seam_ratio:.2f} of unrelated columns'): not all 360 deg of longitude "
                                      "(VR180, a cropped panorama or a flat video?)", m.seam_ratio, t.seam_max_ratio))
    for cause, value, where in ((POLE_TOP, m.top_pole, "top"), (POLE_BOTTOM, m.bottom_pole, "bottom")):
        if value > t.pole_max_ratio:
            out.append(SphereDefect(cause, f"the {where} row varies along itself ({value:.2f} of the frame's "
                                           "spread): it is not a pole (a panorama cropped in latitude?)",
                                    value, t.pole_max_ratio))
    structured = m.structure >= t.min_structure  # a uniform scene's halves are alike anyway
    if structured and m.lr_ncc >= t.stereo_min_ncc and (m.half_seam_ratio <= t.seam_max_ratio or seam_bad):
        out.append(SphereDefect(SIDE_BY_SIDE, f"the left and right halves are alike (correlation {m.lr_ncc:.2f}), "
                                              "each a panorama of its own: side-by-side stereo", m.lr_ncc,
                                t.stereo_min_ncc))
    if structured and m.tb_ncc >= t.stereo_min_ncc and m.middle_pole <= t.pole_max_ratio:
        out.append(SphereDefect(TOP_BOTTOM, f"the top and bottom halves are alike (correlation {m.tb_ncc:.2f}) and "
                                            "meet at poles: top-bottom stereo", m.tb_ncc, t.stereo_min_ncc))
    return tuple(out)


def metadata_defects(meta: SphericalMetadata) -> tuple[SphereDefect, ...]:
    """The metadata rule: equirectangular, mono (or unstated), no crop; the defects otherwise."""
    out = []
    if meta.projection not in (None, EQUIRECTANGULAR):
        out.append(SphereDefect(NOT_EQUIRECTANGULAR, f"projection {meta.projection!r} ({meta.box})"))
    if meta.stereo not in (None, "mono"):
        out.append(SphereDefect(STEREO_METADATA, f"stereo layout {meta.stereo!r} ({meta.box})"))
    if any(c > 1e-6 for c in meta.crop):
        top, bottom, left, right = meta.crop
        vr180 = " (VR180)" if abs(left - 0.25) < 1e-3 and abs(right - 0.25) < 1e-3 else ""
        out.append(SphereDefect(CROPPED_METADATA, f"crop bounds top {top:.3g}, bottom {bottom:.3g}, left {left:.3g}, "
                                                  f"right {right:.3g} of the sphere cut away{vr180} ({meta.box})"))
    return tuple(out)


def decide(metadata: SphericalMetadata | None, measures: FrameMeasures | None = None, override: str | None = None,
           thresholds: FrameThresholds = FRAME_THRESHOLDS) -> ProjectionDecision:
    """The whole rule (module docstring): override, else metadata, else the frame measures.

    Args:
        metadata: :func:`~orbit_dataset.media.spherical.read_spherical_metadata` of the file, or None.
        measures: :func:`median_measures` of a few frames (needed when there is neither an
            override nor metadata with a projection or stereo mode).
        override: None or one of :data:`OVERRIDES`.
    """
    if override is not None:
        if override not in OVERRIDES:
            raise InvalidInputError(f"--projection must be one of {list(OVERRIDES)}; got {override!r}")
        return ProjectionDecision("full-sphere", "override", metadata=metadata)
    if metadata is not None and (metadata.projection is not None or metadata.stereo not in (None, "mono")):
        defects = metadata_defects(metadata)
        return ProjectionDecision("not-full-sphere" if defects else "full-sphere", "metadata", defects,
                                  metadata=metadata)
    if measures is None:
        raise InvalidInputError("without an override or spherical metadata the rule needs frame measures")
    defects = frame_defects(measures, thresholds)
    return ProjectionDecision("not-full-sphere" if defects else "full-sphere", "frames", defects, measures, metadata,
                              conclusive=bool(defects) or measures.structure >= thresholds.min_structure)
