"""Independent evidence that a clip's ground-truth rotations are right: relative rotations
of an independent reconstruction against the ground truth's, at fixed frame gaps.

For frames ``i`` and ``j = i + gap`` the camera-frame relative rotation of the ground truth is
``R_gt(i)^T R_gt(j)`` and that of an estimate ``R_est(i)^T R_est(j)``, where ``R`` is the
rotation of ``world_from_camera`` (:mod:`orbit_dataset.conventions`, OpenCV camera axes). Both
are ``camera_i_from_camera_j``: a change of the world frame (``world'_from_world @ world_from_camera``)
or of the scale leaves them unchanged, so no alignment is needed. The error of a pair is the
geodesic angle between the two, in degrees.

The rule (:func:`check_relative_rotations`, thresholds frozen in :data:`ISSUE_THRESHOLDS`, from
issue 23 item 5): the estimate covers at least 80% of the frames given to it, and at each gap
(10 and 30 frames) the median error over the pairs whose two frames are both estimated is below
0.25 degrees. The negative control (:func:`independent_evidence`) runs the same rule against the
ground truth shifted by 10 frames (``R_gt(i + 10)`` paired with ``R_est(i)``): it must fail, or the
check cannot tell a right ground truth from a wrong one (a nearly constant ``world_from_rig`` under a
constant-speed orbit would pass both). Outcomes are data: a status and the reasons, never a
message to parse.

Pure numpy / scipy.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from orbit_dataset.errors import InvalidInputError

#: Reasons recorded in :attr:`RelativeRotationCheck.reasons` (with the gap or the bound appended).
LOW_COVERAGE = "coverage<"
NO_PAIRS = "no_pairs_at_gap_"
LARGE_MEDIAN = "median_deg>="
#: :attr:`IndependentEvidence.status` values.
PASS, FAIL, UNINFORMATIVE = "pass", "fail", "uninformative"
#: :attr:`IndependentEvidence.reasons` of a check that passed with a control that passed too.
CONTROL_PASSED = "shifted_control_passed"


def _bad_count(v) -> bool:
    return isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1


@dataclass(frozen=True)
class RelativeRotationThresholds:
    """The bounds of :func:`check_relative_rotations`.

    Attributes:
        max_median_deg: the median relative-rotation error at each gap must be below this (degrees).
        min_coverage: estimated frames / given frames must be at least this.
        gaps: the frame gaps checked (in frames of the clip, whatever stride the frames were given at).
        control_shift: frames by which the negative control shifts the ground truth.
    """

    max_median_deg: float = 0.25
    min_coverage: float = 0.8
    gaps: tuple[int, ...] = (10, 30)
    control_shift: int = 10

    def __post_init__(self) -> None:
        for name in ("max_median_deg", "min_coverage"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InvalidInputError(f"{name} must be a non-negative number; got {v!r}")
        if not self.gaps or any(_bad_count(g) for g in self.gaps):
            raise InvalidInputError(f"gaps must be whole numbers of frames >= 1; got {self.gaps!r}")
        if _bad_count(self.control_shift):
            raise InvalidInputError(f"control_shift must be a whole number of frames >= 1; got {self.control_shift!r}")


#: Issue 23 item 5: >= 80% of the given frames, median < 0.25 deg at gaps 10 and 30, control shift 10.
ISSUE_THRESHOLDS = RelativeRotationThresholds()


@dataclass(frozen=True)
class GapError:
    """Errors at one gap: ``n_pairs`` pairs (both frames estimated), their median and maximum in
    degrees (None without a pair)."""

    gap: int
    n_pairs: int
    median_deg: float | None
    max_deg: float | None


@dataclass(frozen=True)
class RelativeRotationCheck:
    """:func:`check_relative_rotations`'s outcome.

    Attributes:
        n_given: frames given to the reconstruction; n_estimated: those it estimated;
        coverage: ``n_estimated / n_given``;
        shift: frames by which the ground truth was shifted (0: the check itself; > 0: a control);
        gaps: one :class:`GapError` per gap;
        passed: no reason; reasons: ``'coverage<0.8'``, ``'no_pairs_at_gap_30'``,
            ``'median_deg>=0.25@gap_10'``, ... (empty when passed).
    """

    n_given: int
    n_estimated: int
    coverage: float
    shift: int
    gaps: tuple[GapError, ...]
    passed: bool
    reasons: tuple[str, ...]

    def median(self, gap: int) -> float | None:
        """The median error in degrees at ``gap`` (None without a pair)."""
        for g in self.gaps:
            if g.gap == gap:
                return g.median_deg
        raise InvalidInputError(f"gap {gap} was not checked (checked: {[g.gap for g in self.gaps]})")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class IndependentEvidence:
    """The check and its negative control together.

    ``status`` is ``'pass'`` (the check passed and the shifted control failed on its angles),
    ``'fail'`` (the check failed: ``reasons`` are its reasons) or ``'uninformative'`` (both
    passed: the ground truth's relative rotations hardly change over ``control_shift`` frames, so
    this clip cannot show that they are right; reason ``'shifted_control_passed'``).
    """

    status: str
    reasons: tuple[str, ...]
    check: RelativeRotationCheck
    control: RelativeRotationCheck

    def to_dict(self) -> dict:
        return {"status": self.status, "reasons": list(self.reasons), "check": self.check.to_dict(),
                "control": self.control.to_dict()}


def _rotations(poses, name: str) -> np.ndarray:
    a = np.asarray(poses, dtype=np.float64)
    if a.ndim != 3 or a.shape[1:] not in ((3, 3), (4, 4)):
        raise InvalidInputError(f"{name} must be (N, 3, 3) rotations or (N, 4, 4) world_from_camera poses; "
                                f"got shape {a.shape}")
    return a[:, :3, :3]


def _estimated_mask(est: np.ndarray, estimated) -> np.ndarray:
    finite = np.isfinite(est).all(axis=(1, 2))
    if estimated is None:
        return finite
    m = np.asarray(estimated, dtype=bool)
    if m.shape != finite.shape:
        raise InvalidInputError(f"estimated must be a (N,) mask with N = {len(finite)}; got shape {m.shape}")
    if np.any(m & ~finite):
        bad = np.flatnonzero(m & ~finite)[:5].tolist()
        raise InvalidInputError(f"frames {bad} are marked estimated but their rotation has NaN or inf")
    return m


def relative_rotation_errors(gt, est, gap: int, *, estimated=None, shift: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Angles (degrees) between ground-truth and estimated camera-frame relative rotations at ``gap``.

    Args:
        gt: (N, 3, 3) rotations or (N, 4, 4) poses, ``world_from_camera`` of every frame of the clip.
        est: the same shape, the estimate (any world frame, any scale); rows of frames not estimated
            may be NaN.
        gap: frames between the two frames of a pair (``j = i + gap``).
        estimated: optional (N,) bool mask of the estimated frames (default: the rows of ``est``
            without NaN).
        shift: compare ``R_est(i)^T R_est(i + gap)`` with ``R_gt(i + shift)^T R_gt(i + shift + gap)``
            (0: the check; the negative control shifts by 10).

    Returns:
        (i, angles): the first frame of each pair whose two frames are estimated (and whose shifted
        ground truth exists), ascending, and the pair's error in degrees.
    """
    g_rot, e_rot = _rotations(gt, "gt"), _rotations(est, "est")
    if len(g_rot) != len(e_rot):
        raise InvalidInputError(f"gt has {len(g_rot)} frames but est has {len(e_rot)}; give both for every frame "
                                "(NaN rows for frames not estimated)")
    if _bad_count(gap):
        raise InvalidInputError(f"gap must be a whole number of frames >= 1; got {gap!r}")
    if isinstance(shift, bool) or not isinstance(shift, (int, np.integer)) or shift < 0:
        raise InvalidInputError(f"shift must be a whole number of frames >= 0; got {shift!r}")
    mask = _estimated_mask(e_rot, estimated)
    n = len(g_rot)
    i = np.arange(max(0, n - gap - shift))
    i = i[mask[i] & mask[i + gap]]
    if len(i) == 0:
        return i, np.zeros(0)
    rel_gt = np.einsum("nji,njk->nik", g_rot[i + shift], g_rot[i + shift + gap])
    rel_est = np.einsum("nji,njk->nik", e_rot[i], e_rot[i + gap])
    diff = np.einsum("nji,njk->nik", rel_gt, rel_est)
    # scipy's magnitude (from the quaternion) keeps small angles exact, unlike acos of the trace
    return i, np.degrees(Rotation.from_matrix(diff).magnitude())


def check_relative_rotations(gt, est, *, estimated=None, given=None, shift: int = 0,
                             thresholds: RelativeRotationThresholds = ISSUE_THRESHOLDS) -> RelativeRotationCheck:
    """Apply the rule (module docstring) to an estimate of the frames ``given`` to a reconstruction.

    Args:
        gt, est, estimated, shift: as :func:`relative_rotation_errors` (every frame of the clip).
        given: optional (N,) bool mask of the frames given to the reconstruction (default: every
            frame; a stride gives fewer). Coverage is estimated / given; an estimated frame that was
            not given is refused.
        thresholds: the bounds (default :data:`ISSUE_THRESHOLDS`).
    """
    e_rot = _rotations(est, "est")
    mask = _estimated_mask(e_rot, estimated)
    given_mask = np.ones(len(mask), bool) if given is None else np.asarray(given, dtype=bool)
    if given_mask.shape != mask.shape:
        raise InvalidInputError(f"given must be a (N,) mask with N = {len(mask)}; got shape {given_mask.shape}")
    if np.any(mask & ~given_mask):
        bad = np.flatnonzero(mask & ~given_mask)[:5].tolist()
        raise InvalidInputError(f"frames {bad} are estimated but were not given; pass given= the frames the "
                                "reconstruction was given")
    n_given, n_est = int(given_mask.sum()), int(mask.sum())
    if n_given == 0:
        raise InvalidInputError("no frame was given (given= is all False)")
    coverage = n_est / n_given
    reasons = []
    if coverage < thresholds.min_coverage:
        reasons.append(f"{LOW_COVERAGE}{thresholds.min_coverage:g}")
    gaps = []
    for gap in thresholds.gaps:
        _, err = relative_rotation_errors(gt, e_rot, gap, estimated=mask, shift=shift)
        if len(err) == 0:
            gaps.append(GapError(int(gap), 0, None, None))
            reasons.append(f"{NO_PAIRS}{gap}")
            continue
        med = float(np.median(err))
        gaps.append(GapError(int(gap), len(err), med, float(err.max())))
        if not med < thresholds.max_median_deg:
            reasons.append(f"{LARGE_MEDIAN}{thresholds.max_median_deg:g}@gap_{gap}")
    return RelativeRotationCheck(n_given, n_est, coverage, int(shift), tuple(gaps), not reasons, tuple(reasons))


def independent_evidence(gt, est, *, estimated=None, given=None,
                         thresholds: RelativeRotationThresholds = ISSUE_THRESHOLDS) -> IndependentEvidence:
    """The check (shift 0) and its negative control (ground truth shifted by
    ``thresholds.control_shift`` frames), combined into one status (see :class:`IndependentEvidence`)."""
    check = check_relative_rotations(gt, est, estimated=estimated, given=given, thresholds=thresholds)
    control = check_relative_rotations(gt, est, estimated=estimated, given=given, thresholds=thresholds,
                                       shift=thresholds.control_shift)
    if not check.passed:
        return IndependentEvidence(FAIL, check.reasons, check, control)
    # the control must fail on its angles (its coverage is the check's, which passed)
    if not any(r.startswith(LARGE_MEDIAN) for r in control.reasons):
        return IndependentEvidence(UNINFORMATIVE, (CONTROL_PASSED,), check, control)
    return IndependentEvidence(PASS, (), check, control)
