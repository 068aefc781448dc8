"""``orbit eval``: parse -> library -> printed tables and report files, tested through its
register()/func and through ``orbit_dataset.cli.main`` with the subcommand list patched."""

from __future__ import annotations

import argparse
import json

import pytest

import orbit_dataset.cli as cli
from orbit_dataset.cli import eval as eval_cmd
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.evaluation.report import CSV_NAMES, JSON_NAME, read_report
from orbit_dataset.evaluation.scoring import clip_set_signature
from orbit_dataset.release.io import write_release
from tests.support.eval_fixtures import eval_release, fake_build, write_predictions

TEST_IDS = ["c0", "c1", "c2", "c3", "c4", "c5"]


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """(release folder, prediction folders, dataset folder with c4 not built)."""
    root = tmp_path_factory.mktemp("cli-eval")
    rel = eval_release()
    folder = write_release(rel, root / "release")
    preds = write_predictions(rel, root / "preds")
    data = fake_build(rel, root / "orbit", clip_ids=set(TEST_IDS) - {"c4"})
    return folder, preds, data


def parse(argv):
    parser = argparse.ArgumentParser(prog="orbit")
    sub = parser.add_subparsers(dest="command")
    eval_cmd.register(sub)
    return parser.parse_args(["eval", *argv])


def run(argv, capsys):
    args = parse(argv)
    code = args.func(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_prints_tables_and_writes_json_and_csv(setup, tmp_path, capsys):
    folder, preds, data = setup
    out_dir = tmp_path / "report"
    code, out, err = run([str(preds["good"]), f"drifty={preds['drift']}", str(preds["broken"]),
                          "--release", str(folder), "--data", str(data), "--out", str(out_dir)], capsys)
    assert code == 0
    assert "Table 1" in out and "Table 2" in out and "Rotation patterns" in out
    assert "5 of 6 clips; 1 without a local render" in out
    signature = clip_set_signature([c for c in TEST_IDS if c != "c4"])
    assert signature[:16] in out
    table1 = out[out.index("Table 1"):out.index("Table 2")].splitlines()
    assert [line.split()[0] for line in table1[3:6]] == ["good", "drifty", "broken"]
    assert "*" in out.split("Table 2")[1] and "!" in out.split("Table 2")[1]
    assert "\033[" not in out  # not a terminal: no colour
    assert "unreadable prediction" in err and "c1.txt" in err
    rep = read_report(out_dir)
    assert rep.signature == signature and rep.no_local_render == {"c4": "not_built"}
    assert [m.name for m in rep.methods] == ["good", "drifty", "broken"]
    assert sorted(p.name for p in out_dir.iterdir()) == sorted([JSON_NAME, *CSV_NAMES.values()])
    meta = json.loads((out_dir / JSON_NAME).read_text())
    assert meta["release"]["name"] == "evalrel" and meta["release"]["version"] == "0.0.1"


def test_plots_and_thresholds(setup, tmp_path, capsys):
    folder, preds, data = setup
    code, out, _ = run([str(preds["drift"]), "--release", str(folder), "--data", str(data), "--out",
                        str(tmp_path), "--plots", "--ate-threshold", "none", "--rpe-r-threshold", "0.5"], capsys)
    assert code == 0 and "failure: no estimate, or RPE-R > 0.5" in out
    rep = read_report(tmp_path)
    assert rep.thresholds.ate is None and rep.thresholds.rpe_r == 0.5
    assert {r.clip_id for r in rep.results if r.failed} == {"c2"}
    pngs = sorted(p.relative_to(tmp_path / "plots").as_posix() for p in (tmp_path / "plots").rglob("*.png"))
    assert pngs == ["ate_sweep.png", "rotation_rpe_r.png"] + [f"trajectories/{c}.png" for c in TEST_IDS if c != "c4"]
    code, out, _ = run([str(preds["drift"]), "--release", str(folder), "--all-clips", "--out", str(tmp_path / "b"),
                        "--plots", "--plot-clips", "c4"], capsys)
    assert code == 0 and sorted(p.name for p in (tmp_path / "b" / "plots" / "trajectories").iterdir()) == ["c4.png"]
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in (tmp_path / "plots").rglob("*.png"))


def test_default_data_folder_is_dot_orbit_and_all_clips_skips_it(setup, tmp_path, capsys, monkeypatch):
    folder, preds, data = setup
    monkeypatch.chdir(data.parent)  # ./orbit is the partly built folder
    code, out, _ = run([str(preds["good"]), "--release", str(folder), "--out", "-"], capsys)
    assert code == 0 and "without a local render" in out and "wrote" not in out
    assert not (data.parent / "report").exists()
    code, out, _ = run([str(preds["good"]), "--release", str(folder), "--all-clips", "--out", "-"], capsys)
    assert "not checked" in out and clip_set_signature(TEST_IDS)[:16] in out
    monkeypatch.chdir(tmp_path)  # no ./orbit: every clip is scored
    code, out, _ = run([str(preds["good"]), "--release", str(folder), "--out", "-", "--split", "all"], capsys)
    assert "split all: 7 clips" in out and "not checked" in out


def test_color_always_marks_cells(setup, capsys):
    folder, preds, _ = setup
    _, out, _ = run([str(preds["drift"]), "--release", str(folder), "--all-clips", "--out", "-", "--color",
                     "always"], capsys)
    assert "\033[31m" in out and "\033[34m" in out


def test_threshold_parser_rejects_bad_values():
    with pytest.raises(SystemExit):
        parse(["p", "--ate-threshold", "-1"])
    with pytest.raises(SystemExit):
        parse(["p", "--rpe-r-threshold", "abc"])
    assert parse(["p", "--ate-threshold", "off"]).ate_threshold is None


def test_errors_through_main(setup, tmp_path, monkeypatch, capsys):
    folder, preds, _ = setup
    monkeypatch.setattr(cli, "SUBCOMMANDS", [*cli.SUBCOMMANDS, "eval"] if "eval" not in cli.SUBCOMMANDS
                        else cli.SUBCOMMANDS)
    code = cli.main(["eval", str(tmp_path / "nope"), "--release", str(folder), "--all-clips", "--out", "-"])
    err = capsys.readouterr().err
    assert code == 1 and err.startswith("orbit eval: error:") and "predictions folder" in err
    code = cli.main(["eval", str(preds["good"]), "--release", str(folder), "--data", str(tmp_path / "none")])
    assert code == 1 and "does not exist" in capsys.readouterr().err
    code = cli.main(["eval", str(preds["good"]), "--release", str(tmp_path / "no-release"), "--all-clips"])
    assert code == 1 and "no release" in capsys.readouterr().err
    code = cli.main(["eval", str(preds["good"]), "--release", str(folder), "--all-clips", "--out", "-", "--plots"])
    assert code == 1 and "--plots needs a folder" in capsys.readouterr().err
    code = cli.main(["eval", str(preds["good"]), "--release", str(folder), "--all-clips", "--out", str(tmp_path),
                     "--plots", "--plot-clips", "c0,zz"])
    assert code == 1 and "clip 'zz' was not evaluated" in capsys.readouterr().err
    assert not (tmp_path / "plots").exists()
    code = cli.main(["eval", str(preds["good"]), "--release", str(folder), "--all-clips", "--out", "-"])
    assert code == 0
    (tmp_path / "orbit").mkdir()
    monkeypatch.chdir(tmp_path)  # an ./orbit that is not a build: the error names the way out
    code = cli.main(["eval", str(preds["good"]), "--release", str(folder), "--out", "-"])
    assert code == 1 and "--all-clips" in capsys.readouterr().err


def test_out_that_is_a_file_is_refused_before_scoring(setup, tmp_path, capsys, monkeypatch):
    folder, preds, _ = setup
    afile = tmp_path / "afile"
    afile.write_text("keep me")
    for out in (afile, afile / "sub"):
        code = cli.main(["eval", str(preds["good"]), "--release", str(folder), "--all-clips", "--out", str(out)])
        captured = capsys.readouterr()
        assert code == 1 and "is a file" in captured.err and "--out" in captured.err
        assert "Table 1" not in captured.out and captured.out == ""  # nothing was evaluated or printed
    assert afile.read_text() == "keep me"


def test_min_estimated_frames_and_the_header_without_thresholds(setup, tmp_path, capsys):
    folder, preds, _ = setup
    code, out, _ = run([str(preds["partial"]), "--release", str(folder), "--all-clips", "--out", str(tmp_path),
                        "--ate-threshold", "none", "--rpe-r-threshold", "none"], capsys)
    assert code == 0 and "failure: no estimate or a constant estimate only (no ATE / RPE-R / RPE-T threshold)" in out
    assert "no estimate, or no estimate" not in out
    assert {r.clip_id for r in read_report(tmp_path).results if r.failed} == {"c2"}  # no prediction
    code, out, _ = run([str(preds["partial"]), "--release", str(folder), "--all-clips", "--out", str(tmp_path),
                        "--min-estimated-frames", "26"], capsys)  # c0 has 25 of 30 frames
    assert code == 0 and "failure: no estimate, fewer than 26 estimated frames, or ATE > 0.4" in out
    rep = read_report(tmp_path)
    assert rep.thresholds.min_estimated == 26
    c0 = next(r for r in rep.results if r.clip_id == "c0")
    assert c0.failed and c0.reasons == ("n_estimated<26",) and c0.n_estimated == 25
    assert parse(["p"]).min_estimated_frames is None  # off by default
    for bad in ("0", "2.5", "x"):
        with pytest.raises(SystemExit):
            parse(["p", "--min-estimated-frames", bad])


def test_frame_index_timestamps_are_warned_about(setup, tmp_path, capsys):
    import numpy as np

    from orbit_dataset.trajectories.files import read_trajectory, write_tum

    folder, preds, _ = setup
    wrong = tmp_path / "frames"
    wrong.mkdir()
    for src in preds["good"].glob("c*.txt"):
        est = read_trajectory(src)
        write_tum(wrong / src.name, est.with_timestamps(np.round(est.timestamps * 30)))  # frame index, not seconds
    code, out, err = run([str(wrong), "--release", str(folder), "--all-clips", "--out", "-"], capsys)
    assert code == 0 and "6 clips with under half of the frames matched" in out
    assert "warning: frames: 6 clips (c0: 1 of 30," in err and "another unit" in err and "i / fps" in err


def test_html_writes_index_beside_report_json(setup, tmp_path, capsys):
    from orbit_dataset.evaluation.html import INDEX_NAME

    folder, preds, data = setup
    out_dir = tmp_path / "report"
    code, out, _ = run([str(preds["good"]), "--release", str(folder), "--data", str(data), "--out", str(out_dir),
                        "--html"], capsys)
    assert code == 0 and "index.html" in out
    page = (out_dir / INDEX_NAME).read_text()
    report = json.loads((out_dir / JSON_NAME).read_text())
    assert repr(report["table1"][0]["ate_median"]) in page  # the full value, in data-value
    assert (out_dir / "plots" / "ate_sweep.png").is_file()
    assert sorted(p.name for p in (out_dir / "plots" / "trajectories").iterdir()) == sorted(
        f"{c}.png" for c in report["clips"]["evaluated_ids"])
    with pytest.raises(InvalidInputError, match="--html needs a folder"):
        run([str(preds["good"]), "--release", str(folder), "--out", "-", "--html"], capsys)
