"""orbit_dataset.evaluation.report / report_text / report_plots: the `orbit eval` report on a small release
with synthetic predictions (tests/eval_fixtures.py), a faked build folder, and one real build
with a source that cannot be fetched."""

from __future__ import annotations

import csv
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from orbit_dataset.dataset.renders import NOT_BUILT, STALE, VIDEO_MISSING, local_renders
from orbit_dataset.errors import (
    InvalidInputError,
    MissingDependencyError,
    NotABuildError,
    OrbitFileNotFoundError,
    TrajectoryFormatError,
)
from orbit_dataset.evaluation.report import (
    CSV_NAMES,
    JSON_NAME,
    NO_PREDICTION,
    UNREADABLE,
    EvalReport,
    evaluate_predictions,
    parse_method,
    read_report,
    write_report,
)
from orbit_dataset.evaluation.scoring import (
    FailureThresholds,
    by_group,
    clip_set_signature,
    evaluate_clip,
    summarize,
)
from orbit_dataset.evaluation.text import (
    TIME_HINT,
    failure_rule_text,
    format_header,
    format_report,
    format_warnings,
)
from orbit_dataset.trajectories.container import Trajectory
from orbit_dataset.trajectories.files import read_trajectory, write_tum
from tests.support.eval_fixtures import eval_release, fake_build, manifest_json, touch_later, write_predictions

TEST_IDS = ["c0", "c1", "c2", "c3", "c4", "c5"]


@pytest.fixture(scope="module")
def rel():
    return eval_release()


@pytest.fixture(scope="module")
def preds(rel, tmp_path_factory):
    return write_predictions(rel, tmp_path_factory.mktemp("preds"))


@pytest.fixture(scope="module")
def full(rel, preds, tmp_path_factory):
    """Every clip built: the report on the whole test split."""
    data = fake_build(rel, tmp_path_factory.mktemp("full") / "orbit")
    return evaluate_predictions(rel, preds, data_dir=data, keep_trajectories=True)


@pytest.fixture(scope="module")
def partial_build(rel, preds, tmp_path_factory):
    """c4 not built."""
    data = fake_build(rel, tmp_path_factory.mktemp("part") / "orbit", clip_ids=set(TEST_IDS) - {"c4"} | {"t0"})
    return data, evaluate_predictions(rel, preds, data_dir=data)


def by_clip(report, method):
    return {r.clip_id: r for r in report.method_results(method)}


# --------------------------------------------------------------------------- per-clip results


def test_every_clip_method_pair_scored_with_the_right_verdict(full, rel, preds):
    assert full.evaluated == TEST_IDS and full.selected == TEST_IDS  # t0 is in split "train"
    assert [(r.method, r.clip_id) for r in full.results] == [(m, c) for m in preds for c in TEST_IDS]
    good, drift = by_clip(full, "good"), by_clip(full, "drift")
    assert not any(r.failed for r in good.values()) and max(r.ate for r in good.values()) < 0.01
    assert {c for c, r in drift.items() if r.failed} == {"c1", "c2", "c4"}
    assert "ate>0.4" in drift["c1"].reasons and "rpe_r>0.4" not in drift["c1"].reasons
    assert drift["c2"].reasons == ("rpe_r>0.4",)
    assert set(drift["c4"].reasons) == {"ate>0.4", "rpe_r>0.4"}
    partial = by_clip(full, "partial")
    assert partial["c2"].reasons == (NO_PREDICTION,) and not partial["c2"].has_estimate
    assert partial["c0"].has_estimate and partial["c0"].n_filled == 5 and partial["c0"].n_estimated == 25
    broken = by_clip(full, "broken")
    assert broken["c1"].reasons == (UNREADABLE,) and broken["c1"].failed
    assert broken["c3"].reasons == ("no_estimate",)  # an empty file
    assert broken["c4"].has_estimate and broken["c4"].n_estimated == 30  # the NaN row is a dropped pose
    m = {mi.name: mi for mi in full.methods}
    assert m["partial"].no_prediction == ("c2",) and m["good"].no_prediction == ()
    assert list(m["broken"].unreadable) == ["c1"] and "c1.txt" in m["broken"].unreadable["c1"]
    assert m["good"].n_predictions == 7 and m["good"].not_evaluated == ("t0",)


def test_results_equal_evaluate_clip_on_the_release_ground_truth(full, rel, preds):
    for cid in ("c0", "c3"):
        clip = rel.clip(cid)
        gt = Trajectory(clip.timestamps, clip.world_from_camera())
        for method in ("good", "drift", "partial"):
            direct = evaluate_clip(gt, read_trajectory(preds[method] / f"{cid}.txt"), clip_id=cid, method=method)
            assert by_clip(full, method)[cid] == direct


def test_thresholds_are_applied(rel, preds):
    lenient = evaluate_predictions(rel, {"drift": preds["drift"]}, thresholds=FailureThresholds(ate=5, rpe_r=None))
    assert not any(r.failed for r in lenient.results)
    assert lenient.thresholds.rpe_r is None and lenient.data_dir is None


def test_timestamp_unit_mistakes_are_reported_per_method(rel, preds, tmp_path):
    """TUM times written as frame indices match one frame of each clip (the rest is filled); Unix
    times match none. Both are scored, so the report must say so, per method, with the cause."""
    for name, retime in (("frames", lambda t, fps: np.round(t * fps)), ("unix", lambda t, fps: t + 1.7e9)):
        (tmp_path / name).mkdir()
        for c in rel.select(split="test"):
            est = read_trajectory(preds["good"] / f"{c.id}.txt")
            write_tum(tmp_path / name / f"{c.id}.txt", est.with_timestamps(retime(est.timestamps, c.fps)))
    rep = evaluate_predictions(rel, {"good": preds["good"], "frames": tmp_path / "frames",
                                     "unix": tmp_path / "unix"})
    assert rep.match_problems("good") == {"no_match": {}, "few_matched": {}} and format_warnings(rep, "good") == []
    frames, unix = rep.match_problems("frames"), rep.match_problems("unix")
    assert frames == {"no_match": {}, "few_matched": {c: {"n_estimated": 1, "n_frames": 30} for c in TEST_IDS}}
    assert list(unix["no_match"]) == TEST_IDS and "no pose within" in unix["no_match"]["c0"]
    header = format_header(rep)
    assert "frames: 6 prediction files; 0 of the evaluated clips without a prediction, 0 unreadable, 6 clips " \
           "with under half of the frames matched" in header
    assert "unix: 6 prediction files; 0 of the evaluated clips without a prediction, 0 unreadable, 6 clips " \
           "matching no frame" in header
    (few,) = format_warnings(rep, "frames")
    assert few.startswith("frames: 6 clips (c0: 1 of 30, c1: 1 of 30, c2: 1 of 30, c3: 1 of 30, c4: 1 of 30, and "
                          "1 more) matched fewer than half of the frames") and TIME_HINT in few
    (none,) = format_warnings(rep, "unix")
    assert none.startswith("unix: 6 clips (c0, c1, c2, c3, c4, and 1 more) matched no frame") and TIME_HINT in none
    assert "--max-diff min(0.01 s, 0.49 / fps)" in none and "no pose within" in none
    methods = {m["name"]: m for m in rep.to_dict()["methods"]}
    assert methods["unix"]["warnings"] == [none] and methods["frames"]["warnings"] == [few]
    assert methods["frames"]["few_matched"] == frames["few_matched"] and methods["good"]["warnings"] == []
    write_report(rep, tmp_path / "rep")
    assert read_report(tmp_path / "rep").to_dict() == rep.to_dict()


def test_failure_rule_text_for_every_combination():
    cases = {
        FailureThresholds(): "no estimate, or ATE > 0.4 or RPE-R > 0.4",
        FailureThresholds(ate=None): "no estimate, or RPE-R > 0.4",
        FailureThresholds(rpe_r=None): "no estimate, or ATE > 0.4",
        FailureThresholds(ate=None, rpe_r=None):
            "no estimate or a constant estimate only (no ATE / RPE-R / RPE-T threshold)",
        FailureThresholds(ate=None, rpe_r=None, rule="all"):
            "no estimate or a constant estimate only (no ATE / RPE-R / RPE-T threshold)",
        FailureThresholds(rule="all"): "no estimate, or all of ATE > 0.4 and RPE-R > 0.4",
        FailureThresholds(ate=None, rule="all"): "no estimate, or RPE-R > 0.4",
        FailureThresholds(rpe_t=1.0): "no estimate, or ATE > 0.4 or RPE-R > 0.4 or RPE-T > 1",
        FailureThresholds(min_estimated=10): "no estimate, fewer than 10 estimated frames, or ATE > 0.4 or RPE-R > 0.4",
        FailureThresholds(ate=None, rpe_r=None, min_estimated=1):
            "no estimate, fewer than 1 estimated frame or a constant estimate only (no ATE / RPE-R / RPE-T threshold)",
    }
    for thresholds, text in cases.items():
        assert failure_rule_text(thresholds) == text


# --------------------------------------------------------------------------- tables


def test_table1_rows_equal_summarize(full, preds):
    assert [r.method for r in full.table1] == list(preds)
    for row in full.table1:
        assert row == summarize(full.method_results(row.method), row.method)
    rows = {r.method: r for r in full.table1}
    assert rows["good"].failure_rate == 0 and rows["drift"].failure_rate == pytest.approx(50.0)
    assert rows["broken"].n_with_estimate == 4 and rows["broken"].n_failed == 2


def test_table2_groups_are_challenge_tags(full, rel):
    tags = {c.id: c.tags for c in rel.clips if c.id in TEST_IDS}
    assert full.table2.groups == sorted({t for ts in tags.values() for t in ts})
    assert full.table2.to_dict() == by_group(full.results, tags, metrics=("ate_median", "rpe_r_mean")).to_dict()
    assert full.table2.n_ungrouped == 4  # c2 has no tag, once per method
    crowd = [by_clip(full, "drift")[c].ate for c, ts in tags.items() if "crowd" in ts]
    assert full.table2.cells["drift"]["crowd"].ate_median == pytest.approx(np.median(crowd))
    cells = full.table2.cells["drift"]
    values = {g: c.ate_median for g, c in cells.items()}
    assert full.table2.easiest["drift"]["ate_median"] == min(values, key=values.get)
    assert full.table2.hardest["drift"]["ate_median"] == max(values, key=values.get)


def test_rotation_table_groups_are_modes(full, rel):
    modes = {c.id: c.mode for c in rel.clips if c.id in TEST_IDS}
    assert full.rotation.groups == sorted(set(modes.values()))
    for m in full.rotation.methods:
        for g, cell in full.rotation.cells[m].items():
            vals = [r.rpe_r for r in full.method_results(m) if modes[r.clip_id] == g and r.has_estimate]
            assert cell.rpe_r_mean == (float(np.mean(vals)) if vals else None)
    assert full.rotation.hardest["drift"]["rpe_r_mean"] in ("scan", "roll")


def test_sweep_counts_failed_clips_at_each_threshold(full):
    # counted clip by clip, at thresholds between and at the clips' own ATEs
    thresholds = list(full.sweep.thresholds)
    assert thresholds[0] == 0.0 and thresholds[-1] == pytest.approx(3.0) and len(thresholds) == 301
    for method in full.sweep.rates:
        mine = full.method_results(method)
        for k in (0, 1, 5, 40, 150, 300):
            t = thresholds[k]
            failed = sum(1 for r in mine if not r.has_estimate or r.degenerate is not None or r.ate > t)
            assert full.sweep.rates[method][k] == pytest.approx(100.0 * failed / len(mine)), (method, t)
    rates = full.sweep.rates["partial"]
    assert rates[-1] == pytest.approx(100 / 6) and rates[0] == 100.0  # the missing clip fails everywhere


# --------------------------------------------------------------------------- subsets and signatures


def test_signature_and_counts_for_a_partly_built_folder(full, partial_build, rel):
    data, part = partial_build
    assert full.complete and full.signature == full.selected_signature == clip_set_signature(TEST_IDS)
    assert part.evaluated == [c for c in TEST_IDS if c != "c4"]
    assert part.no_local_render == {"c4": NOT_BUILT} and not part.complete
    assert part.signature == clip_set_signature(part.evaluated) != full.signature
    assert part.selected_signature == full.signature
    assert all(m.not_evaluated == ("c4", "t0") for m in part.methods)
    assert len(part.results) == 4 * 5
    d = part.to_dict()
    assert d["clips"]["no_local_render"] == 1 and d["clips"]["signature"] == part.signature
    assert d["release"] == {"name": "evalrel", "version": "0.0.1", "schema_version": rel.schema_version,
                            "fingerprint": rel.fingerprint()}
    text = format_report(part)
    assert "5 of 6 clips; 1 without a local render" in text and part.signature[:16] in text


def test_local_render_reasons(rel, tmp_path):
    data = fake_build(rel, tmp_path / "orbit")
    assert set(local_renders(data, rel).values()) == {None}
    entries = manifest_json(data)["configs"]["evalrel"]["clips"]
    (data / entries["c0"]["video"]).unlink()
    touch_later(data / entries["c1"]["video"])
    m = manifest_json(data)
    m["configs"]["evalrel"]["clips"]["c2"]["key"] = "0" * 64
    del m["configs"]["evalrel"]["clips"]["c3"]
    (data / ".orbit" / "manifest.json").write_text(json.dumps(m))
    got = local_renders(data, rel)
    assert got == {"c0": VIDEO_MISSING, "c1": VIDEO_MISSING, "c2": STALE, "c3": NOT_BUILT, "c4": None, "c5": None,
                   "t0": None}
    # a clip with another render key still counts when the folder's rows (same release) serve it
    import pyarrow as pa
    import pyarrow.parquet as pq

    (data / "data" / "evalrel" / "abc").mkdir(parents=True)
    pq.write_table(pa.table({"clip_id": ["c2", "c4"]}), data / "data" / "evalrel" / "abc" / "test-00000.parquet")
    m["configs"]["evalrel"]["data_dir"] = "data/evalrel/abc"
    (data / ".orbit" / "manifest.json").write_text(json.dumps(m))
    assert local_renders(data, rel)["c2"] is None


def test_bad_inputs_raise_typed_errors(rel, preds, tmp_path):
    with pytest.raises(OrbitFileNotFoundError, match="does not exist"):
        evaluate_predictions(rel, preds, data_dir=tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(NotABuildError, match="orbit build"):
        evaluate_predictions(rel, preds, data_dir=tmp_path / "empty")
    with pytest.raises(InvalidInputError, match="no clip in split 'val'"):
        evaluate_predictions(rel, preds, split="val")
    with pytest.raises(InvalidInputError, match="has a local render"):
        evaluate_predictions(rel, preds, data_dir=fake_build(rel, tmp_path / "t0only", clip_ids={"t0"}))
    with pytest.raises(InvalidInputError, match="used twice"):
        evaluate_predictions(rel, [str(preds["good"]), f"good={preds['drift']}"])
    with pytest.raises(OrbitFileNotFoundError, match="predictions folder"):
        evaluate_predictions(rel, [str(tmp_path / "missing-method")])
    dup = tmp_path / "dup"
    dup.mkdir()
    (dup / "c0.txt").write_text("")
    (dup / "c0.csv").write_text("")
    with pytest.raises(TrajectoryFormatError, match="two predictions"):
        evaluate_predictions(rel, [str(dup)])
    with pytest.raises(InvalidInputError, match="no predictions folder"):
        evaluate_predictions(rel, [])


def test_parse_method(tmp_path):
    assert parse_method("runs/megasam/") == ("megasam", Path("runs/megasam/"))
    assert parse_method("mine=runs/x") == ("mine", Path("runs/x"))
    odd = tmp_path / "a=b"
    odd.mkdir()
    assert parse_method(str(odd)) == ("a=b", odd)
    with pytest.raises(InvalidInputError, match="NAME=FOLDER"):
        parse_method("=runs/x")


def test_split_none_scores_every_clip(rel, preds):
    rep = evaluate_predictions(rel, {"good": preds["good"]}, split=None)
    assert rep.evaluated == TEST_IDS + ["t0"] and not any(r.failed for r in rep.results)


# --------------------------------------------------------------------------- files and text


def test_json_round_trip(full, tmp_path):
    paths = write_report(full, tmp_path / "rep")
    assert sorted(p.name for p in paths) == sorted([JSON_NAME, *CSV_NAMES.values()])
    assert not list((tmp_path / "rep").glob(".*partial"))
    text = (tmp_path / "rep" / JSON_NAME).read_text()
    assert "NaN" not in text
    back = read_report(tmp_path / "rep")
    assert back.to_dict() == full.to_dict() == json.loads(text)
    assert back.results == full.results and back.signature == full.signature
    with pytest.raises(InvalidInputError, match="not an orbit eval report"):
        EvalReport.from_dict({"format": "other"})


def test_csv_round_trip(partial_build, tmp_path):
    _, part = partial_build
    write_report(part, tmp_path)

    def rows(key):
        with open(tmp_path / CSV_NAMES[key], newline="") as fh:
            return list(csv.DictReader(fh))

    t1 = rows("table1")
    assert [r["method"] for r in t1] == [r.method for r in part.table1]
    for got, row in zip(t1, part.table1):
        assert got["release"] == "evalrel" and got["release_version"] == "0.0.1"
        assert got["clip_set_signature"] == part.signature
        for k, v in row.to_dict().items():
            if isinstance(v, float):
                assert float(got[k]) == v  # exact: floats are written as repr
            elif v is None:
                assert got[k] == ""
    clips = rows("clips")
    assert len(clips) == len(part.results)
    broken_c1 = next(r for r in clips if r["method"] == "broken" and r["clip_id"] == "c1")
    assert broken_c1["reasons"] == UNREADABLE and broken_c1["ate"] == "" and broken_c1["has_estimate"] == "False"
    t2 = rows("table2")
    assert {r["group"] for r in t2} == set(part.table2.groups)
    hard = [r for r in t2 if r["method"] == "drift" and r["hardest_ate_median"] == "True"]
    assert [r["group"] for r in hard] == [part.table2.hardest["drift"]["ate_median"]]
    assert {r["group"] for r in rows("rotation")} == set(part.rotation.groups)


def test_text_tables_mark_easiest_and_hardest(full):
    text = format_report(full)
    lines = text.splitlines()
    assert any(line.startswith("method") and "fail %" in line for line in lines)
    t2 = lines[next(i for i, line in enumerate(lines) if line.startswith("Table 2")):]
    rows = {line.split()[0]: line for line in t2 if line.split() and line.split()[0] in full.table2.groups}
    hardest, easiest = full.table2.hardest["good"]["ate_median"], full.table2.easiest["good"]["ate_median"]
    good_ate = {g: row.split()[2] for g, row in rows.items()}  # columns: group, clips, good ATE, ...
    assert good_ate[hardest].endswith("!") and good_ate[easiest].endswith("*")
    assert "(1 clip without a challenge tag" in text
    coloured = format_report(full, highlight=lambda s, kind: f"<{kind}>{s}</{kind}>")
    assert coloured.count("<hardest>") == len(re.findall(r"\d!", text)) > 0
    assert coloured.count("<easiest>") == len(re.findall(r"\d\*", text)) > 0


# --------------------------------------------------------------------------- plots


def test_plots_are_valid_pngs(full, tmp_path):
    import cv2

    from orbit_dataset.evaluation.plots import write_plots

    paths = write_plots(full, tmp_path / "plots", clips=["c0", "c2"])
    assert [p.relative_to(tmp_path / "plots").as_posix() for p in paths] == [
        "ate_sweep.png", "rotation_rpe_r.png", "trajectories/c0.png", "trajectories/c2.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = cv2.imread(str(p))
        assert img is not None and img.shape[0] > 200 and img.shape[1] > 200 and img.std() > 5
    with pytest.raises(InvalidInputError, match="keep_trajectories"):
        from orbit_dataset.evaluation.plots import plot_clip_trajectory

        plot_clip_trajectory(read_report_of(full, tmp_path), "c0", tmp_path / "x.png")


def read_report_of(report, tmp_path):
    write_report(report, tmp_path / "json")
    return read_report(tmp_path / "json")


def test_aligned_estimates_kept_for_plots(full, rel):
    traj = full.trajectories["c0"]
    gt = rel.clip("c0").world_from_camera()[:, :3, 3]
    assert np.allclose(traj.gt, gt)
    assert set(traj.estimates) == {"good", "drift", "partial", "broken"}
    assert np.sqrt(np.mean(np.sum((traj.estimates["good"] - gt) ** 2, axis=1))) == pytest.approx(
        by_clip(full, "good")["c0"].ate, rel=1e-9)
    assert "partial" not in full.trajectories["c2"].estimates


def test_top_view_axes_follow_the_path_and_look_down():
    from orbit_dataset.evaluation.plots import top_view_axes

    s = np.linspace(0, 1, 50)
    plane = np.stack([4 * s, np.sin(3 * s), 0.01 * np.cos(7 * s)], axis=1)  # travel x, sway y, small z
    tilt = np.array([[1, 0, 0], [0, np.cos(0.5), -np.sin(0.5)], [0, np.sin(0.5), np.cos(0.5)]])
    pts = plane @ tilt.T + [1, 2, 3]
    up = tilt @ np.array([0, 0, 1.0])
    centre, axes = top_view_axes(pts, up)
    assert np.allclose(centre, pts.mean(axis=0))
    assert axes[0] @ (tilt @ [1, 0, 0]) > 0.99  # along travel
    assert abs(axes[1] @ (tilt @ [0, 1, 0])) > 0.99
    assert np.cross(axes[0], axes[1]) @ up > 0.99  # seen from above
    _, flipped = top_view_axes(pts, -up)
    assert np.allclose(flipped[1], -axes[1]) and np.allclose(flipped[0], axes[0])


def test_plots_without_matplotlib_raise_missing_dependency(full, tmp_path, monkeypatch):
    from orbit_dataset.evaluation.plots import plot_failure_sweep

    for name in [n for n in sys.modules if n == "matplotlib" or n.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(MissingDependencyError, match=r"orbit-dataset\[plot\]"):
        plot_failure_sweep(full, tmp_path / "s.png")


# --------------------------------------------------------------------------- a real build, one source unavailable


def test_real_build_with_an_unavailable_source_reports_the_reduced_subset(tmp_path):
    """Issue 7: sources that cannot be fetched leave their clips unbuilt; eval says so and signs the rest."""
    import dataclasses

    from orbit_builder.assemble.runner import build
    from tests.support.tiny_release import make_release, synthetic_clip, synthetic_source, with_fingerprints

    src = synthetic_source("street", "synthetic://street?seed=9&w=256&h=128&fps=30&frames=14&tags=none", n_prints=2)
    remote = dataclasses.replace(src, id="remote", url="http://127.0.0.1:9/orbit/remote.mp4")  # nothing listens
    local_clips = [synthetic_clip("s0", src, range(0, 8), 1),
                   synthetic_clip("s1", src, range(6, 14), 2, tags=("crowd",))]
    remote_clip = dataclasses.replace(synthetic_clip("r0", src, range(0, 8), 3, tags=("crowd",)), source_id="remote")
    measured = with_fingerprints(make_release("partial", [src, remote], local_clips), tmp_path / "auth",
                                 tmp_path / "cache")
    rel = make_release("partial", [src, remote], [*measured.clips, remote_clip])
    from orbit_builder.sources.fetch import FetchOptions

    report = build(rel, tmp_path / "orbit", cache_dir=tmp_path / "cache", fetch=FetchOptions(http={"retries": 0}))
    assert [r.clip_id for r in report.failed] == ["r0"] and len(report.rendered) == 2
    assert report.unavailable["remote"]["status"] == "unreachable"
    preds = tmp_path / "preds" / "exact"
    preds.mkdir(parents=True)
    from orbit_dataset.trajectories.files import write_tum

    for clip in rel.clips:
        write_tum(preds / f"{clip.id}.txt", Trajectory(clip.timestamps, clip.world_from_camera()))
    rep = evaluate_predictions(rel, [str(preds)], data_dir=tmp_path / "orbit")
    assert rep.evaluated == ["s0", "s1"] and rep.no_local_render == {"r0": NOT_BUILT}
    assert rep.signature == clip_set_signature(["s0", "s1"]) != rep.selected_signature
    assert rep.methods[0].not_evaluated == ("r0",)
    assert rep.table1[0].failure_rate == 0 and rep.table1[0].ate_median == pytest.approx(0, abs=1e-9)
    assert "2 of 3 clips; 1 without a local render" in format_report(rep)
