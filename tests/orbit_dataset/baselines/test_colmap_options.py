"""The `colmap` / `glomap` baselines pass pycolmap its defaults, except the settings listed in SETTINGS.

The options objects are captured where they reach pycolmap (``extract_features``, ``match_*``,
``incremental_mapping``, ``global_mapping``, ``set_random_seed`` monkeypatched to record their
arguments; extraction and matching then run for real on a few small synthetic views, mapping returns
no model), and compared attribute by attribute, recursively through ``.todict()``, with freshly made
``pycolmap.*Options()``: every difference must be a listed setting with that value, and every listed
setting must be present with its value. No field list is hand-picked: a new pycolmap default for an
option the package sets, or an option set and not listed, fails.
"""

from __future__ import annotations

import dataclasses
import enum
import re
from pathlib import Path

import numpy as np
import pycolmap
import pytest

import tests.support.sfm_views as sv
from orbit_dataset.baselines import colmap as base
from orbit_dataset.baselines.colmap import SETTINGS, SfmBaseline
from orbit_dataset.baselines.protocol import NO_MODEL, ClipFrames

SIZE = 96
K = sv.intrinsics(SIZE, 90.0)
FRAMES = list(range(0, 12, 2))
DOCS = Path(__file__).resolve().parents[3] / "docs" / "baselines.md"

#: stage -> (the pycolmap call, its keyword, a fresh options object)
STAGES = {
    "reader": ("extract_features", "reader_options", pycolmap.ImageReaderOptions),
    "extraction": ("extract_features", "extraction_options", pycolmap.FeatureExtractionOptions),
    "matching": ("match", "matching_options", pycolmap.FeatureMatchingOptions),
    "verification": ("match", "verification_options", pycolmap.TwoViewGeometryOptions),
    "sequential": ("match_sequential", "pairing_options", pycolmap.SequentialPairingOptions),
    "exhaustive": ("match_exhaustive", "pairing_options", pycolmap.ExhaustivePairingOptions),
    "incremental": ("incremental_mapping", "options", pycolmap.IncrementalPipelineOptions),
    "global": ("global_mapping", "options", pycolmap.GlobalPipelineOptions),
}
#: Arguments that are the run's inputs, not options.
INPUTS = {"database_path", "image_path", "output_path", "image_names", "next_image_callback", "arg0", "arg1", "arg2"}


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    d = tmp_path_factory.mktemp("clip") / "frames"
    sv.write_views(d, FRAMES, 90.0, K, SIZE)
    names = tuple(sorted(p.name for p in d.iterdir()))
    return ClipFrames("synthetic", d, names, np.arange(len(names)), SIZE, SIZE)


def _plain(v):
    """Comparable form of an option value (enums by name, paths and sets as such)."""
    if isinstance(v, enum.Enum) or type(v).__module__.startswith("pycolmap") and hasattr(v, "name"):
        return v.name
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = _plain(v)
    return out


def _same(actual, expected) -> bool:
    if callable(expected):
        return bool(expected(actual))
    if isinstance(expected, float) or isinstance(actual, float):
        return actual == pytest.approx(expected, rel=1e-12, abs=0)
    return actual == expected


def compare(actual: dict, fresh: dict, listed: dict) -> dict:
    """path -> problem, for one options object: a difference from ``fresh`` not in ``listed``, a listed
    setting whose value the run did not use, or a listed path pycolmap does not have."""
    fa, ff = _flat(actual), _flat(fresh)
    problems = {p: "not in pycolmap's options" for p in set(fa) ^ set(ff)}
    for p in fa.keys() & ff.keys():
        if p not in listed and not _same(fa[p], ff[p]):
            problems[p] = f"unlisted: {fa[p]!r} (default {ff[p]!r})"
    for p, v in listed.items():
        if p not in ff:
            problems[p] = "listed, but pycolmap has no such option"
        elif p in fa and not _same(fa[p], v):
            problems[p] = f"listed as {v!r}, the run used {fa[p]!r}"
    return problems


def run_captured(monkeypatch, clip, tmp_path, baseline: SfmBaseline) -> dict:
    """call name -> {argument: todict() or value} of every pycolmap call the baseline's run made."""
    calls: dict = {}

    def record(name, kwargs):
        calls[name] = {k: (v.todict() if hasattr(v, "todict") else v) for k, v in kwargs.items()}

    def wrap(name, real):
        def patched(*args, **kwargs):
            record(name, {**{f"arg{i}": a for i, a in enumerate(args)}, **kwargs})
            return real(*args, **kwargs) if real is not None else {}
        return patched

    for name in ("extract_features", "match_sequential", "match_exhaustive", "set_random_seed"):
        monkeypatch.setattr(pycolmap, name, wrap(name, getattr(pycolmap, name)))
    for name in ("incremental_mapping", "global_mapping"):
        monkeypatch.setattr(pycolmap, name, wrap(name, None))  # record, then "no model": the run ends here
    out = baseline(clip, K, np.arange(len(clip), dtype=float), work_dir=tmp_path)
    assert out.failure == NO_MODEL and out.info["n_models"] == 0
    return calls


def check(calls: dict, baseline: SfmBaseline, fresh_override=None) -> dict:
    """stage -> problems (empty when the run passed pycolmap exactly its defaults plus SETTINGS)."""
    with pycolmap.Database.open(str(calls["extract_features"]["arg0"])) as db:
        camera_ids = {c.camera_id for c in db.read_all_cameras()}
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5  # COLMAP's pixel centre
    params = {"camera_ids": camera_ids,
              "camera_params": lambda s: np.allclose([float(x) for x in s.split(",")], [fx, fy, cx, cy], rtol=1e-12)}
    listed: dict = {}
    for s in baseline.settings(params):
        listed.setdefault(s["stage"], {})[s["path"]] = s["value"]
    matcher = "match_" + baseline.matcher
    problems = {}
    for stage, (call, kw, fresh) in STAGES.items():
        call = matcher if call == "match" else call
        if call not in calls:
            if listed.get(stage):
                problems[stage] = {p: "listed, but the run made no such call" for p in listed[stage]}
            continue
        f = fresh().todict()
        if fresh_override:
            fresh_override(stage, f)
        found = compare(calls[call][kw], f, listed.get(stage, {}))
        if found:
            problems[stage] = found
    # the calls' own arguments: every one not an input or an options object is a listed "call" setting
    facts = {f"{call}.{k}" if call != "set_random_seed" else call: _plain(v)
             for call, args in calls.items() for k, v in args.items()
             if k not in INPUTS and not isinstance(v, dict)}
    facts = {re.sub(r"^match_\w+\.", "match.", k): v for k, v in facts.items()}
    facts["set_random_seed"] = calls["set_random_seed"]["arg0"]
    facts.update({c: True for c in calls if c.startswith("match_")})
    if facts != listed.get("call", {}):
        problems["call"] = {"run": facts, "listed": listed.get("call", {})}
    return problems


VARIANTS = [
    SfmBaseline("colmap", seed=3),
    SfmBaseline("colmap", known_intrinsics=True, matcher="sequential", sequential_overlap=3),
    SfmBaseline("glomap", known_intrinsics=True, matcher="sequential", num_threads=-1),
    SfmBaseline("glomap", num_threads=2, seed=1),
]


@pytest.mark.parametrize("baseline", VARIANTS, ids=lambda b: f"{b.name}-t{b.num_threads}")
def test_run_passes_pycolmap_its_defaults_plus_the_listed_settings(monkeypatch, clip, tmp_path, baseline):
    calls = run_captured(monkeypatch, clip, tmp_path, baseline)
    assert {"extract_features", "set_random_seed", f"match_{baseline.matcher}",
            f"{base.MAPPERS[baseline.method]}_mapping"} <= set(calls)
    assert check(calls, baseline) == {}


def test_an_unlisted_setting_or_a_new_default_is_reported(monkeypatch, clip, tmp_path):
    """Positive controls: the issue's old settings injected into a run, and a pycolmap whose default moved."""
    b = SfmBaseline("colmap", matcher="sequential")
    real = SfmBaseline.sfm_options
    monkeypatch.setattr(SfmBaseline, "sfm_options",
                        lambda self: dataclasses.replace(real(self), quadratic_overlap=False, max_num_features=4096,
                                                         min_model_size=5))
    calls = run_captured(monkeypatch, clip, tmp_path, b)
    problems = check(calls, b)
    assert {s: sorted(p) for s, p in problems.items()} == {
        "extraction": ["sift.max_num_features"], "sequential": ["quadratic_overlap"], "incremental": ["min_model_size"]}
    assert "unlisted" in problems["sequential"]["quadratic_overlap"]
    monkeypatch.setattr(SfmBaseline, "sfm_options", real)

    calls = run_captured(monkeypatch, clip, tmp_path / "again", b)
    assert check(calls, b) == {}

    def moved(stage, fresh):  # as if pycolmap's next release changed two defaults this package sets
        if stage == "matching":
            fresh["sift"]["max_ratio"] = 0.7
        if stage == "extraction":
            fresh["sift"]["max_num_features"] = 16384

    problems = check(calls, b, fresh_override=moved)
    assert {s: sorted(p) for s, p in problems.items()} == {"extraction": ["sift.max_num_features"],
                                                           "matching": ["sift.max_ratio"]}


def test_a_listed_value_the_run_does_not_use_is_reported(monkeypatch, clip, tmp_path):
    b = SfmBaseline("colmap")
    calls = run_captured(monkeypatch, clip, tmp_path, b)
    wrong = base.Setting("incremental", "ba_local_function_tolerance", 1e-3, base.PAPER, "control")
    monkeypatch.setattr(base, "SETTINGS", tuple(s if s.path != wrong.path else wrong for s in SETTINGS))
    assert list(check(calls, b)) == ["incremental"]
    assert "listed as" in check(calls, b)["incremental"]["ba_local_function_tolerance"]


def test_settings_are_declared_once_well_formed_and_documented():
    doc = DOCS.read_text(encoding="utf-8")
    keys = [(s.stage, s.path, s.methods, s.when) for s in SETTINGS]
    assert len(keys) == len(set(keys)), "a setting is declared twice"
    for s in SETTINGS:
        assert s.stage in base.STAGES and s.source in (base.PAPER, base.VARIANT, base.DEVIATION) and s.reason
        assert f"`{s.path}`" in doc, f"docs/baselines.md does not list {s.stage} {s.path}"
    # run.json gets every deviation: the options() the runner records
    opts = SfmBaseline("glomap", matcher="sequential").options()
    assert opts["deviations"] == [d for d in opts["settings"] if d["source"] == base.DEVIATION]
    assert {d["path"] for d in opts["deviations"]} >= {
        "random_seed", "mapper.global_positioning.use_gpu", "mapper.bundle_adjustment.ceres.solver_options.function_tolerance"}
    assert opts["sfm"]["max_num_features"] == pycolmap.FeatureExtractionOptions().sift.max_num_features
