"""orbit_builder.annotate.sfm_settings: annotation pins every SfM option; none comes from SfmOptions' defaults.

The expected values are those annotation ran with before SfmOptions' defaults became pycolmap's
(commit 92242df: SfmOptions(max_num_features=4096, min_model_size=5, quadratic_overlap=False, ...) and
rig.sfm_options / crossval's replace() on top), so the synthetic street's results stay as measured.
"""

from __future__ import annotations

import dataclasses

import pytest

from orbit_builder.annotate import crossval, rig, sfm_settings
from orbit_dataset.sfm import SfmOptions

FIELDS = {f.name for f in dataclasses.fields(SfmOptions)}
#: What annotation used at 92242df for every field but the per-call ones (mapper, features, octave,
#: seed, threads, overlap, model size).
OLD_SHARED = {"matcher": "sequential", "sift_peak_threshold": None, "ba_function_tolerance": None,
              "min_num_matches": 15, "init_num_trials": 200, "multiple_models": True, "max_num_models": 50,
              "quadratic_overlap": False, "loop_detection": False, "max_ratio": 0.8, "ransac_max_error": 4.0,
              "verbose": False}


def _unpinned(kwargs: dict) -> set:
    """SfmOptions fields a constructor call left to the dataclass's defaults."""
    return FIELDS - set(kwargs)


@pytest.fixture()
def calls(monkeypatch):
    """Every SfmOptions(...) call sfm_settings makes, with its keyword arguments."""
    seen = []

    def recording(*args, **kwargs):
        assert not args, "sfm_settings must name every option"
        seen.append(kwargs)
        return SfmOptions(**kwargs)

    monkeypatch.setattr(sfm_settings, "SfmOptions", recording)
    return seen


def test_every_option_is_given_explicitly(calls):
    r = rig.sfm_options(face_size=192, workers=2, seed=3, mapper="global")
    c = sfm_settings.crossval_options(r)
    assert len(calls) == 2
    assert [_unpinned(k) for k in calls] == [set(), set()]
    assert isinstance(r, SfmOptions) and isinstance(c, SfmOptions)
    # positive control: a call that leaves one option to the default is caught
    assert _unpinned({k: v for k, v in calls[0].items() if k != "quadratic_overlap"}) == {"quadratic_overlap"}


@pytest.mark.parametrize(("face", "upsample", "features", "crop_features", "octave"), [
    (192, None, 1024, 512, -1), (512, None, 4096, 2048, 0), (1024, True, 8192, 4096, -1), (300, False, 1406, 703, 0)])
def test_values_are_the_ones_annotation_was_measured_with(face, upsample, features, crop_features, octave):
    r = rig.sfm_options(face_size=face, workers=0, seed=5, upsample=upsample)
    assert dataclasses.asdict(r) == {**OLD_SHARED, "mapper": "incremental", "max_num_features": features,
                                     "sift_first_octave": octave, "seed": 5, "num_threads": -1,
                                     "min_model_size": 20, "sequential_overlap": 4}
    c = sfm_settings.crossval_options(r)
    assert dataclasses.asdict(c) == {**OLD_SHARED, "mapper": "incremental", "max_num_features": crop_features,
                                     "sift_first_octave": octave, "seed": 5, "num_threads": -1,
                                     "min_model_size": 5, "sequential_overlap": 10}
    assert crossval.MIN_COMMON == 5 and crossval.SEQUENTIAL_OVERLAP == 10


def test_sfm_options_defaults_no_longer_reach_annotation(monkeypatch):
    """Changing SfmOptions' defaults (as the baseline may) leaves annotation's options unchanged."""
    before = [dataclasses.asdict(o) for o in (rig.sfm_options(face_size=256),
                                              sfm_settings.crossval_options(rig.sfm_options(face_size=256)))]

    @dataclasses.dataclass
    class OtherDefaults(SfmOptions):
        max_num_features: int = 111
        min_model_size: int | None = 77
        quadratic_overlap: bool = True
        sequential_overlap: int = 33
        max_ratio: float = 0.5
        min_num_matches: int = 99

    monkeypatch.setattr(sfm_settings, "SfmOptions", OtherDefaults)
    after = [dataclasses.asdict(o) for o in (rig.sfm_options(face_size=256),
                                             sfm_settings.crossval_options(rig.sfm_options(face_size=256)))]
    assert after == before
    assert dataclasses.asdict(OtherDefaults())["max_num_features"] == 111  # control: the defaults did change
