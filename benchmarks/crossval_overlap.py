"""Cross-validation's sequential matching with and without COLMAP's quadratic overlap (issue 22).

Runs ``orbit annotate VIDEO`` once per setting of
``orbit_builder.annotate.sfm_settings.CROSSVAL_QUADRATIC_OVERLAP`` (everything else as given) and
prints, per crop, the keyframes its single-camera SfM posed in common with the rig, the fraction of
keyframes in its largest model, whether it passed, its ATE / RPE, and the cross-validation stage's
seconds, from each run's report.json.

    .venv/bin/python benchmarks/crossval_overlap.py /work/shared/data/real360/valiant360_overpass-clip.mp4 \\
        --out /tmp/cv-overlap
    .venv/bin/python benchmarks/crossval_overlap.py "synthetic://annot?seed=7&w=1024&h=512&fps=6&frames=24&tags=none" \\
        --out /tmp/cv-overlap-street -- --face-size 192 --stride 2 --camera-height 0.4028037108478646
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import platform
import time
from pathlib import Path

from orbit_builder.annotate import sfm_settings
from orbit_dataset.cli import main as cli


def run(video: str, out: Path, quadratic: bool, extra: list[str]) -> dict:
    sfm_settings.CROSSVAL_QUADRATIC_OVERLAP = quadratic
    t = time.perf_counter()
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = cli(["annotate", video, "--out", str(out), "--workers", "1", "--license", "CC0-1.0",
                  "--attribution", "benchmark", *extra])
    wall = time.perf_counter() - t
    if rc != 0:
        return {"rc": rc, "wall_s": wall, "stderr": err.getvalue()[-2000:]}
    rep = json.loads((out / "report.json").read_text())
    return {"rc": rc, "wall_s": wall, "report": rep}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("video")
    ap.add_argument("--out", type=Path, required=True)
    args, extra = ap.parse_known_args()  # the rest: more `orbit annotate` arguments (after --)
    args.extra = [a for a in extra if a != "--"]
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.machine()}, {args.video} "
          f"{' '.join(args.extra)} (--workers 1)")
    print("| quadratic overlap | crop | posed in common | largest model / keyframes | passed | ATE | RPE-r | "
          "RPE*-t | cross-validation s | annotate s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for quadratic in (False, True):
        res = run(args.video, args.out / ("quadratic" if quadratic else "plain"), quadratic, args.extra)
        if res["rc"] != 0:
            print(f"| {quadratic} | annotate failed (exit {res['rc']}) | | | | | | | | {res['wall_s']:.0f} |")
            continue
        rep = res["report"]
        cv_s = rep.get("timings_s", {}).get("cross_validation", float("nan"))
        for name, e in sorted(rep.get("cross_validation", {}).items()):
            fmt = lambda v: "-" if v is None else f"{v:.4g}"  # noqa: E731
            print(f"| {quadratic} | {name} | {e.get('n_frames', 0)} | {e.get('registered_fraction', 0):.2f} | "
                  f"{e.get('passed')} | {fmt(e.get('ate'))} | {fmt(e.get('rpe_r'))} | {fmt(e.get('rpe_t'))} | "
                  f"{cv_s:.1f} | {res['wall_s']:.0f} |", flush=True)


if __name__ == "__main__":
    main()
