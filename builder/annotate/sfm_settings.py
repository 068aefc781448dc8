"""Every SfM option ``orbit annotate`` relies on, pinned here (not inherited from ``SfmOptions``' defaults).

``orbit annotate`` is not a baseline: its rig SfM (:mod:`.rig`) and the single-camera SfM of its
cross-validation (:mod:`.crossval`) were tuned and measured on the synthetic street and the real
footage (docs/annotation.md, docs/benchmarks.md) with the values below. ``SfmOptions``' defaults
follow pycolmap (they are the ``colmap`` baseline's), so each of the two option sets here names every
field of :class:`~orbit_dataset.sfm.SfmOptions` (tests/orbit_builder/annotate/test_sfm_settings.py
checks that none is left to a default): changing the baseline's options cannot change annotation.

The values, and why:

* ``matcher="sequential"``: a video; each keyframe is matched with the next :data:`RIG_OVERLAP`
  keyframes (every face with every face: 16 face pairs per keyframe pair).
* ``quadratic_overlap=False`` for the rig (:data:`RIG_QUADRATIC_OVERLAP`): the 16 face pairs per
  keyframe pair already tie each keyframe to its neighbours; the extra ``2**k`` pairs cost matching time.
  Cross-validation: :data:`CROSSVAL_QUADRATIC_OVERLAP` (measured, docs/annotation.md).
* ``min_model_size``: the rig needs ``MIN_KEYFRAMES * 4`` images (a model shorter than the refusal's
  keyframe minimum is useless); a cross-validation crop :data:`CROSSVAL_MIN_MODEL_SIZE`, its minimum
  of common keyframes.
* features scale with the face area (:func:`rig_features`); a crop gets :data:`CROSSVAL_FEATURE_FRACTION`
  of the rig's per-face budget.
* the rest (ratio test 0.8, RANSAC 4 px, 15 matches, 200 initial-pair trials, 50 models, no BA
  tolerance override, peak threshold COLMAP's) are COLMAP's values, pinned so they stay these.
"""

from __future__ import annotations

from orbit_builder.annotate.refusals import MIN_KEYFRAMES
from orbit_dataset.sfm import SfmOptions
from orbit_dataset.sfm.windows import WindowSpec

#: Longer keyframe sequences are mapped in overlapping windows stitched into one model
#: (:mod:`orbit_dataset.sfm.windows`): COLMAP's incremental mapper slows down far faster than linearly
#: with the images in its database (the 40 s Alcatraz walk: 227 of 1604 images mapped after five
#: minutes, where 400 images of it map whole in 37 s). 64 keyframes (256 face images) per window keep
#: each mapping short; 16 shared keyframes fit the similarity between windows. Shorter sequences are
#: mapped at once, as before. The crops' single-camera SfM uses the same windows.
RIG_WINDOWS = WindowSpec(size=64, overlap=16)
CROSSVAL_WINDOWS = WindowSpec(size=64, overlap=16)

#: Keyframes each rig keyframe is matched with (times 16 face pairs).
RIG_OVERLAP = 4
RIG_QUADRATIC_OVERLAP = False
#: Rig features per 512 px face; scaled with the face area, clamped to [1024, 8192].
RIG_FEATURES_AT_512 = 4096
RIG_FEATURES_RANGE = (1024, 8192)
RIG_MIN_MODEL_SIZE = MIN_KEYFRAMES * 4

#: Minimum keyframes a crop's SfM must pose in common with the rig (also its min_model_size).
CROSSVAL_MIN_COMMON = 5
CROSSVAL_MIN_MODEL_SIZE = CROSSVAL_MIN_COMMON
#: SIFT features per crop image, as a fraction of the rig's per-face budget (at least 512): a crop is
#: a single camera over keyframes only, and half the features halve its extraction and matching.
CROSSVAL_FEATURE_FRACTION = 0.5
CROSSVAL_MIN_FEATURES = 512
#: Keyframes each crop keyframe is matched with (COLMAP's default; the rig's smaller overlap is
#: multiplied by its 16 face pairs). A single camera needs the wider baselines to initialise: with
#: 4, the right crop of the 512 px benchmark street (a facade, forward motion) found no initial pair.
CROSSVAL_OVERLAP = 10
#: Sequential matching of a crop also pairs keyframe i with i + 2**k (COLMAP's quadratic overlap)?
#: Measured on the real overpass clip and the synthetic street (docs/annotation.md).
CROSSVAL_QUADRATIC_OVERLAP = False

#: The options both SfM runs share (COLMAP's values, pinned).
COMMON = {
    "matcher": "sequential",
    "sift_peak_threshold": None,
    "ba_function_tolerance": None,
    "min_num_matches": 15,
    "init_num_trials": 200,
    "multiple_models": True,
    "max_num_models": 50,
    "loop_detection": False,
    "max_ratio": 0.8,
    "ransac_max_error": 4.0,
    "verbose": False,
}


def rig_features(face_size: int) -> int:
    """SIFT features per face: :data:`RIG_FEATURES_AT_512` scaled with the face area, clamped."""
    lo, hi = RIG_FEATURES_RANGE
    return int(min(hi, max(lo, RIG_FEATURES_AT_512 * (face_size / 512) ** 2)))


def rig_options(*, mapper: str, num_threads: int, face_size: int, seed: int, first_octave: int) -> SfmOptions:
    """The rig SfM's :class:`SfmOptions`, every field given."""
    return SfmOptions(**COMMON, mapper=mapper, max_num_features=rig_features(face_size),
                      sift_first_octave=first_octave, seed=seed, num_threads=num_threads,
                      min_model_size=RIG_MIN_MODEL_SIZE, sequential_overlap=RIG_OVERLAP,
                      quadratic_overlap=RIG_QUADRATIC_OVERLAP)


def crossval_options(rig: SfmOptions) -> SfmOptions:
    """A cross-validation crop's :class:`SfmOptions`, every field given: the rig run's mapper, SIFT
    octave, seed and threads; its own features, overlap and model size."""
    features = max(CROSSVAL_MIN_FEATURES, int(rig.max_num_features * CROSSVAL_FEATURE_FRACTION))
    return SfmOptions(**COMMON, mapper=rig.mapper, max_num_features=features,
                      sift_first_octave=rig.sift_first_octave, seed=rig.seed, num_threads=rig.num_threads,
                      min_model_size=CROSSVAL_MIN_MODEL_SIZE, sequential_overlap=CROSSVAL_OVERLAP,
                      quadratic_overlap=CROSSVAL_QUADRATIC_OVERLAP)


__all__ = ["COMMON", "CROSSVAL_FEATURE_FRACTION", "CROSSVAL_MIN_COMMON", "CROSSVAL_MIN_FEATURES",
           "CROSSVAL_MIN_MODEL_SIZE", "CROSSVAL_OVERLAP", "CROSSVAL_QUADRATIC_OVERLAP", "RIG_FEATURES_AT_512",
           "RIG_FEATURES_RANGE", "RIG_MIN_MODEL_SIZE", "RIG_OVERLAP", "RIG_QUADRATIC_OVERLAP", "crossval_options",
           "rig_features", "rig_options"]
