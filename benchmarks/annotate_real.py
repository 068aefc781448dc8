"""`orbit annotate` on the real videos of the `wild` release, at full length: one row per video.

Runs each video's annotation exactly as `orbit_builder.authoring.wild.ANNOTATE_COMMANDS` records it
(mask, camera height, face size) and prints, per video: frames, registered fraction, keyframes in the
model, segments, mean reprojection error, each crop's verdict, the scale method, the mapping windows
and the seconds per source frame (every stage included). ``--report-only`` reads the reports already
written (e.g. the committed ``builder/authoring/wild/annotations``) instead of running.

    .venv/bin/python benchmarks/annotate_real.py --out /tmp/wild-annotations
    .venv/bin/python benchmarks/annotate_real.py --report-only --out builder/authoring/wild/annotations
"""

from __future__ import annotations

import argparse
import json
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path

from orbit_builder.authoring import wild

REPO = Path(__file__).resolve().parents[1]


def _run(sid: str, out: Path, workers: int) -> float:
    cmd = shlex.split(wild.ANNOTATE_COMMANDS[sid])
    cmd[0] = str(Path(sys.executable).with_name("orbit"))
    cmd[cmd.index("--out") + 1] = str(out / sid)
    t = time.perf_counter()
    subprocess.run([*cmd, "--workers", str(workers)], cwd=REPO, check=True)
    return time.perf_counter() - t


def row(sid: str, rep: dict, wall: float | None) -> str:
    seg = rep["segments"][0]
    cv = seg.get("cross_validation") or {}
    verdicts = ", ".join(f"{f} {'pass' if e.get('passed') else 'FAIL'}" for f, e in cv.items()) or "not run"
    windows = rep["options"]["sfm"].get("windows")
    n_win = len([w for w in windows["windows"] if "window" in w]) if windows else 1
    frames = rep["range"]["frames"]
    total = rep["seconds_per_frame"]["total_before_report"]
    return (f"| {sid} | {rep['source_size'][0]}x{rep['source_size'][1]} | {frames} | {rep['registered_fraction']:.3f} "
            f"| {rep['keyframe_registered_fraction']:.3f} of {rep['n_keyframes']} | {len(rep['segments'])} "
            f"| {rep['mean_reprojection_px']:.2f} | {verdicts} | {rep['scale']['method']}"
            f"{'' if rep['scale'].get('accepted') else ' (not accepted: unscaled)'} | {n_win} "
            f"| {total:.2f}{'' if wall is None else f' ({wall / max(1, frames):.2f} wall)'} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True, help="annotation folders (one per video)")
    ap.add_argument("--report-only", action="store_true", help="read the reports in --out, run nothing")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--videos", nargs="*", default=[s.id for s in wild.SOURCES])
    args = ap.parse_args(argv)
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.machine()}, "
          f"{len(__import__('os').sched_getaffinity(0))} cores, python {platform.python_version()}")
    print("| video | stored size | frames | registered | keyframes in model | segments | reprojection px "
          "| cross-validation | scale | windows | s/frame (all stages) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for sid in args.videos:
        wall = None if args.report_only else _run(sid, args.out, args.workers)
        rep = json.loads((args.out / sid / "report.json").read_text())
        print(row(sid, rep, wall))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
