"""orbit annotate -> orbit release author -> orbit build -> orbit_dataset.load -> orbit eval, all from the CLI,
on the session's annotated synthetic street (its recipe used exactly as annotate wrote it)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import orbit_dataset
from orbit_dataset.cli import main
from orbit_dataset.release.io import load_release
from orbit_dataset.trajectories.container import Trajectory
from orbit_dataset.trajectories.files import read_trajectory, write_tum

pytestmark = pytest.mark.slow

OFFSET_M = 0.05  # the perturbed GT: every other camera moved this far sideways


def test_annotated_video_to_scored_predictions(annotated, tmp_path):
    rel_dir, data, cache = tmp_path / "release", tmp_path / "orbit", tmp_path / "cache"
    assert main(["release", "author", "--recipe", str(annotated.out / "recipe.json"), "--out", str(rel_dir),
                 "--cache", str(cache), "--no-progress"]) == 0
    release = load_release(rel_dir)
    seg = annotated.report["segments"][0]
    src = release.sources[annotated.recipe["sources"][0]["id"]]
    assert src.url == annotated.url
    assert release.provenance["source_scale"][src.id] == {"method": "camera-height",
                                                          "factor": pytest.approx(annotated.report["scale"]["value"])}
    assert release.provenance["annotation_tool"] == "orbit annotate"
    # the clips' GT is the annotated trajectory (times on the source timeline, metres, -y up)
    tum = read_trajectory(annotated.out / seg["tum"])
    clips = [c for c in release.clips if c.source_id == src.id]
    failed = annotated.report["failed_faces"]  # the sampler's base face is a failed one, else front
    assert clips and all((c.base_face in failed) if failed else c.base_face == "front" for c in clips)
    for c in clips:
        idx = np.searchsorted(tum.timestamps, np.asarray(c.source_times) - 1e-6)
        np.testing.assert_allclose(tum.timestamps[idx], c.source_times, atol=1e-6)
        np.testing.assert_allclose(c.world_from_rig, tum.poses[idx], atol=1e-6)

    assert main(["build", str(rel_dir), "--out", str(data), "--cache-dir", str(cache), "--workers", "1",
                 "--quiet"]) == 0
    ds = orbit_dataset.load(str(rel_dir), root=data, split="test", build=False, progress=False, decode=False)
    rows = {r["clip_id"]: r for r in ds}
    assert set(rows) == {c.id for c in release.clips if c.split == "test"} and rows
    exact_dir, noisy_dir = tmp_path / "preds" / "exact", tmp_path / "preds" / "noisy"
    exact_dir.mkdir(parents=True)
    noisy_dir.mkdir(parents=True)
    for cid, row in rows.items():
        w = np.asarray(row["world_from_camera"], np.float64).reshape(-1, 4, 4)
        t = np.asarray(row["timestamps"], np.float64)
        write_tum(exact_dir / f"{cid}.txt", Trajectory(t, w))
        noisy = w.copy()
        side = np.where(np.arange(len(w)) % 2 == 0, OFFSET_M, -OFFSET_M)
        noisy[:, :3, 3] += side[:, None] * w[:, :3, 0]  # along each camera's x axis
        write_tum(noisy_dir / f"{cid}.txt", Trajectory(t, noisy))

    assert main(["eval", str(exact_dir), str(noisy_dir), "--release", str(rel_dir), "--data", str(data),
                 "--out", str(tmp_path / "report"), "--color", "never"]) == 0
    rep = json.loads((tmp_path / "report" / "report.json").read_text())
    assert sorted(rep["clips"]["evaluated_ids"]) == sorted(rows)
    by = {(r["method"], r["clip_id"]): r for r in rep["results"]}
    for cid in rows:
        exact, noisy = by[("exact", cid)], by[("noisy", cid)]
        # RPE-r is the square root of a mean acos angle (rad); acos near 1 resolves ~1e-8 rad, so an
        # exact estimate reads up to ~1e-4: compare the mean angle itself.
        assert exact["ate"] < 1e-6 and exact["rpe_r"] ** 2 < 1e-7, exact
        # an alternating sideways offset survives any Sim(3) fit: ATE of about OFFSET_M
        assert 0.5 * OFFSET_M < noisy["ate"] < 1.1 * OFFSET_M, noisy
