"""``orbit annotate --more-crops``: stage 7 again on a finished annotation (builder/annotate/recheck.py).

Evidence the code did not produce: the shared annotation of a synthetic street (tests/support/annotate_fixture.py),
whose ground truth is close to the world's exact one, and report.json's own verdicts of the crops annotate
checked. The negative control is the same annotation with every rotation transposed (the wrong rotation
sign the brief warns about, which still reconstructs): the re-check must fail it.
"""

from __future__ import annotations

import hashlib
import json
import shutil

import numpy as np
import pytest

from orbit_builder.annotate.recheck import MORE_FILE, cross_validate_more, read_more
from orbit_dataset.cli import main
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.trajectories.container import Trajectory
from orbit_dataset.trajectories.files import read_trajectory, write_tum


def _copy(annotated, tmp_path):
    out = tmp_path / "street"
    shutil.copytree(annotated.out, out, ignore=shutil.ignore_patterns("work"))
    return out


def _digests(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in [folder / "report.json",
                                                                          *sorted(folder.glob("segments/*.tum"))]}


@pytest.mark.slow
def test_the_front_crop_passes_and_a_rechecked_crop_agrees_with_annotates_own_verdict(annotated, tmp_path, capsys):
    out = _copy(annotated, tmp_path)
    before = _digests(out)
    assert main(["annotate", annotated.url, "--out", str(out), "--more-crops", "front", "right"]) == 0
    printed = capsys.readouterr().out
    assert "crop front: pass" in printed and f"wrote {out}/{MORE_FILE}" in printed
    assert _digests(out) == before  # the ground truth and annotate's report are left as they were
    more = read_more(out)
    assert more["faces"] == ["front", "right"] and more["settings"]["stride"] == annotated.stride
    assert more["settings"]["yaws_deg"] == {"front": 0.0, "right": 90.0}
    cv = more["segments"][0]["cross_validation"]
    front = cv["front"]
    assert front["passed"] and front["yaw_deg"] == 0.0 and front["ate"] < front["thresholds"]["ate"]
    assert front["n_frames"] >= 0.8 * len(range(0, 24, annotated.stride))
    # the right crop checked again gives annotate's verdict, on the same keyframes, with the same threshold
    mine, theirs = cv["right"], annotated.report["segments"][0]["cross_validation"]["right"]
    assert mine["passed"] == theirs["passed"] is True
    assert mine["n_frames"] == theirs["n_frames"]
    assert mine["tau"] == pytest.approx(theirs["tau"], rel=1e-9)
    assert mine["rpe_r"] == pytest.approx(theirs["rpe_r"], abs=0.05)


@pytest.mark.slow
def test_a_ground_truth_with_transposed_rotations_fails_the_recheck(annotated, tmp_path):
    out = _copy(annotated, tmp_path)
    seg = annotated.report["segments"][0]
    traj = read_trajectory(out / seg["tum"], "tum")
    poses = np.array(traj.poses, dtype=np.float64)
    poses[:, :3, :3] = np.transpose(poses[:, :3, :3], (0, 2, 1))  # the wrong rotation sign
    write_tum(out / seg["tum"], Trajectory(traj.timestamps, poses, name="transposed"))
    result = cross_validate_more(annotated.url, out, ["front"])
    front = result["segments"][0]["cross_validation"]["front"]
    assert front["passed"] is False and front["checks"]["rpe_r"] is False  # measured: 0.49 against 0.03 right


def test_verdicts_of_earlier_rechecks_are_kept(annotated, tmp_path, monkeypatch):
    out = _copy(annotated, tmp_path)
    from orbit_builder.annotate import recheck

    def fake(cut, keyframes, world_from_rig, work_dir, options, progress=None):
        return {c.name: {"yaw_deg": c.yaw_deg, "passed": c.name == "front", "keyframes": len(keyframes)}
                for c in cut.crops}

    monkeypatch.setattr(recheck.crossval, "cross_validate_faces", fake)
    cross_validate_more(annotated.url, out, ["front"])
    cross_validate_more(annotated.url, out, ["back"])
    more = read_more(out)
    assert more["faces"] == ["back", "front"]
    assert sorted(more["segments"][0]["cross_validation"]) == ["back", "front"]
    assert more["segments"][0]["cross_validation"]["front"]["passed"] is True
    # the keyframes are annotate's: every --stride-th frame of the segment
    assert more["segments"][0]["cross_validation"]["back"]["keyframes"] == len(range(0, 24, annotated.stride))
    assert json.loads((out / MORE_FILE).read_text()) == more


def test_bad_input_is_refused_with_the_fix(annotated, tmp_path, capsys):
    out = _copy(annotated, tmp_path)
    with pytest.raises(InvalidInputError, match=r"unknown crop\(s\) \['top'\]: choose from \['back', 'front'"):
        cross_validate_more(annotated.url, out, ["top"])
    with pytest.raises(InvalidInputError, match="no report.json .*finished `orbit annotate` run"):
        cross_validate_more(annotated.url, tmp_path / "nothing", ["front"])
    other = annotated.url.replace("fps=6", "fps=5")  # another video: its frames are not the trajectory's
    with pytest.raises(InvalidInputError, match="is this the video the annotation was made from"):
        cross_validate_more(other, out, ["front"])
    assert not (out / MORE_FILE).exists()  # nothing half-written
    assert main(["annotate", "--catalog", str(tmp_path / "c.csv"), "--out", str(out), "--more-crops", "front"]) == 2
    assert "--more-crops re-checks one annotation" in capsys.readouterr().err
