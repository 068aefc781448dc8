"""Independent check of a built release's ground truth (issue 23 item 5): plain pycolmap on every clip.

For each clip of the built folder DIR (or those of --clips), decodes the given frames to PNG and runs
plain pycolmap with K fixed (tests/support/independent_gt.py: one PINHOLE camera with the clip's K,
COLMAP's default SIFT, sequential matching and incremental mapping, focal / principal point / extra
parameters not refined, one thread, seeded). Per seed it prints the largest model's coverage
(registered / given frames), the median angle between R_gt(i)^T R_gt(i+g) and R_est(i)^T R_est(i+g)
at gaps 10 and 30 frames, and the same medians against the ground truth shifted by 10 frames (the
negative control, which must fail the 0.25 deg bound). A clip's verdict is ``pass`` when one seed's
largest model covers >= 80% of the given frames with both medians < 0.25 deg and its shifted control
fails; ``uninformative`` when the control passes too (the clip's relative rotations hardly change over
10 frames, so it cannot tell); else ``fail``. Gaps count frames of the clip, whatever --stride is (the
stride must divide both gaps). Exit status 1 when a clip fails.

    .venv/bin/orbit build wild --source-dir ../shared/data/real360 --out /tmp/orbit-wild
    .venv/bin/python benchmarks/independent_gt.py /tmp/orbit-wild
    .venv/bin/python benchmarks/independent_gt.py /tmp/orbit-mini --frames 0:91 --stride 5 --json out.json
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orbit_dataset.dataset.layout import built_rows  # noqa: E402
from orbit_dataset.evaluation.relative_rotation import ISSUE_THRESHOLDS, PASS, UNINFORMATIVE  # noqa: E402
from tests.support.independent_gt import SEEDS, clip_evidence  # noqa: E402


def _frames(text: str | None):
    if not text:
        return None
    start, _, stop = text.partition(":")
    return (int(start) if start else 0, int(stop) if stop else None)


def _deg(v) -> str:
    return "-" if v is None else f"{v:.3f}"


def verdict(ev) -> str:
    if ev.passed:
        return PASS
    done = [r.evidence for r in ev.runs if r.evidence is not None]
    return UNINFORMATIVE if any(e.status == UNINFORMATIVE for e in done) else "fail"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("root", type=Path, help="a dataset folder built by `orbit build`")
    p.add_argument("--config", help="the release built in ROOT (default: the only one)")
    p.add_argument("--clips", nargs="+", help="only these clips (default: every built clip)")
    p.add_argument("--frames", help="START:STOP frame range of each clip (default: every frame)")
    p.add_argument("--stride", type=int, default=1, help="every N-th frame (must divide 10 and 30; default 1)")
    p.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS), help="default 0 1 2")
    p.add_argument("--all-seeds", action="store_true", help="run every seed even after one passes")
    p.add_argument("--work", type=Path, help="keep the PNGs and COLMAP files here (default: a removed temp folder)")
    p.add_argument("--json", type=Path, help="also write every number here")
    a = p.parse_args(argv)
    if any(g % a.stride for g in ISSUE_THRESHOLDS.gaps):
        p.error(f"--stride {a.stride} does not divide the gaps {ISSUE_THRESHOLDS.gaps}: no pair would be given")
    config, rows = built_rows(a.root, a.config, a.clips)
    frame_range = _frames(a.frames)
    print(f"# {config} in {a.root}: {len(rows)} clips, frames {a.frames or 'all'}, stride {a.stride}, seeds "
          f"{a.seeds}; {platform.machine()}, {platform.python_version()}; bound {ISSUE_THRESHOLDS.max_median_deg} deg, "
          f"coverage >= {ISSUE_THRESHOLDS.min_coverage}, control shift {ISSUE_THRESHOLDS.control_shift}")
    print("| clip | seed | models | coverage | median g10 (deg) | median g30 (deg) | shifted g10 | shifted g30 "
          "| seed status | s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    out, failed = [], 0
    t0 = time.perf_counter()
    for row in rows:
        cid = row["clip_id"]
        work = None if a.work is None else a.work / cid
        ev = clip_evidence(a.root, cid, config=config, frame_range=frame_range, stride=a.stride, seeds=a.seeds,
                           stop_at_pass=not a.all_seeds, work=work)
        for r in ev.runs:
            e = r.evidence
            if e is None:
                print(f"| {cid} | {r.seed} | 0 | 0/{ev.n_given} | - | - | - | - | no model | {r.seconds:.0f} |")
                continue
            c, k = e.check, e.control
            print(f"| {cid} | {r.seed} | {r.n_models} | {c.n_estimated}/{c.n_given} ({c.coverage:.0%}) | "
                  f"{_deg(c.median(10))} | {_deg(c.median(30))} | {_deg(k.median(10))} | {_deg(k.median(30))} | "
                  f"{e.status}{' (' + ', '.join(e.reasons) + ')' if e.reasons else ''} | {r.seconds:.0f} |")
        v = verdict(ev)
        failed += v != PASS
        print(f"| **{cid}** | | | | | | | | **{v}** (seed {ev.passing_seed}) | +{ev.prepare_s:.0f} prep |")
        out.append({"clip_id": cid, "verdict": v, "passing_seed": ev.passing_seed, "n_frames": ev.n_frames,
                    "n_given": ev.n_given, "stride": ev.stride, "frame_range": ev.frame_range,
                    "prepare_s": ev.prepare_s,
                    "runs": [{"seed": r.seed, "n_models": r.n_models, "seconds": r.seconds,
                              "evidence": None if r.evidence is None else r.evidence.to_dict()} for r in ev.runs]})
    print(f"# {len(rows) - failed}/{len(rows)} clips pass; {time.perf_counter() - t0:.0f} s")
    if a.json:
        a.json.write_text(json.dumps({"config": config, "root": str(a.root), "clips": out}, indent=1))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
