"""Calibrate `mini` against the paper's COLMAP figures (issue 26): Table 1, Table 2, solved-by / failed-by.

Builds `mini` (or a variant at other severities), runs the three configurations the issue names at
stride 6 on every clip (`orbit baseline colmap` in the paper's configuration, `glomap`, and
`colmap --known-intrinsics --matcher sequential`), scores them with `orbit eval`'s library
(the paper's failure rule, orbit_dataset.evaluation.scoring) and prints

* Table 1 (one row per configuration),
* Table 2 of `colmap` (median ATE and mean RPE-R per tag) beside the paper's COLMAP column,
  and Spearman's rho between the two median-ATE columns over the six tags (a tag none of
  whose clips has an estimate ranks hardest),
* every clip's solved-by / failed-by list,
* the issue's targets and whether each holds.

Resumable: the build skips finished clips, each configuration's per-clip predictions and
failures are cached in WORK/preds-<key>/<run>/ (`run_baseline`), so a killed run goes on where
it stopped; scoring is re-done from the cached predictions in seconds.

    .venv/bin/python benchmarks/calibrate_mini.py --work /tmp/cal                    # the shipped mini
    .venv/bin/python benchmarks/calibrate_mini.py --work /tmp/cal --write-docs       # ... and docs/benchmarks.md
    .venv/bin/python benchmarks/calibrate_mini.py --work /tmp/cal --sources night --severity light=0.5
                                                   # a variant: author, build, run only what it needs

With --severity or --sources the script authors a variant of the recipe into WORK/release-<key>
(orbit_builder.authoring.mini.mini_recipe with those severities, only those sources' clips) and
builds that instead of the shipped release.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from orbit_dataset.baselines.colmap import SfmBaseline
from orbit_dataset.baselines.runner import run_baseline
from orbit_dataset.evaluation.report import evaluate_predictions
from orbit_dataset.synthetic.spec import CHALLENGE_TAGS

STRIDE = 6
#: (label, SfmBaseline arguments): the three configurations of the issue.
CONFIGS = (
    ("colmap", dict(method="colmap")),
    ("glomap", dict(method="glomap")),
    ("colmap-known-k-sequential", dict(method="colmap", known_intrinsics=True, matcher="sequential")),
)
#: The paper's Table 2, COLMAP column: median ATE (m) per challenge tag; Table 1's COLMAP failure rate.
PAPER_COLMAP_ATE = {"speed": 0.90, "crowd": 0.43, "ego": 0.39, "fluid": 0.20, "light": 0.50, "texture": 1.59}
PAPER_COLMAP_RPE_R = {"speed": 1.21, "crowd": 1.07, "ego": 1.04, "fluid": 1.73, "light": 2.38, "texture": 2.39}
PAPER_COLMAP_FAIL = 56.49
TARGET_FAIL = (40.0, 75.0)
TARGET_RHO = 0.6
DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"
BEGIN, END = "<!-- calibrate_mini:begin -->", "<!-- calibrate_mini:end -->"
ORBIT = str(Path(sys.executable).with_name("orbit"))


def _severities(items) -> dict:
    out = {}
    for item in items or ():
        tag, eq, value = item.partition("=")
        if not eq or tag not in CHALLENGE_TAGS:
            raise SystemExit(f"--severity takes TAG=VALUE with TAG one of {CHALLENGE_TAGS}; got {item!r}")
        out[tag] = float(value)
    return out


def code_key() -> str:
    """Hash of the synthetic world's code: rendered sources are cached by URL, so a cache made by
    other world code must not be reused (WORK/cache-<code key>)."""
    h = hashlib.sha256()
    for p in sorted((Path(__file__).resolve().parents[1] / "orbit_dataset" / "synthetic").glob("*.py")):
        h.update(p.name.encode() + p.read_bytes())
    return h.hexdigest()[:10]


def prepare_release(work: Path, severities: dict, sources) -> tuple[str, str]:
    """(release argument for `orbit build`, key naming the work folders)."""
    if not severities and not sources:
        return "mini", "mini"
    from orbit_builder.authoring import mini
    from orbit_builder.authoring.recipe import Recipe

    sev = {**mini.SEVERITIES, **severities}
    keep = set(sources or [s[0] for s in mini.SOURCES])
    key = hashlib.sha256(json.dumps([sorted(sev.items()), sorted(keep), mini.CLIPS, mini.SOURCES,
                                     code_key()]).encode()).hexdigest()[:10]
    folder = work / f"release-{key}"
    if not (folder / "release.json").exists():
        full = mini.mini_recipe(severities=sev)
        recipe = Recipe(name=f"mini-cal-{key}", master_seed=full.master_seed,
                        sources=[s for s in full.sources if s.id in keep],
                        clips=[c for c in full.clips if c.source_id in keep], version=full.version,
                        description=full.description + f" Calibration variant: severities {sev}.",
                        citation=full.citation, provenance=dict(full.provenance))
        print(f"authoring {recipe.name} ({len(recipe.clips)} clips) into {folder}", flush=True)
        recipe.author(out=folder, cache_dir=work / f"cache-{code_key()}")
    (work / f"release-{key}.json").write_text(json.dumps({"severities": sev, "sources": sorted(keep)}, indent=1))
    return str(folder), key


def build(release: str, data: Path, workers: int) -> None:
    cmd = [ORBIT, "build", release, "--out", str(data), "--workers", str(workers), "--cache-dir",
           str(data.parent / f"cache-{code_key()}"), "--quiet"]
    print("$", " ".join(cmd), flush=True)
    t = time.perf_counter()
    subprocess.run(cmd, check=True)
    print(f"built in {time.perf_counter() - t:.0f} s", flush=True)


def run_configs(data: Path, preds: Path, workers: int, timeout: float) -> dict:
    folders = {}
    for label, kw in CONFIGS:
        method = SfmBaseline(**kw)
        t = time.perf_counter()
        res = run_baseline(data, method, preds, stride=STRIDE, workers=workers, timeout=timeout,
                           progress=lambda c, s, d, n, label=label: print(f"  {label}: {c} {s} ({d}/{n})", flush=True)
                           if s != "started" else None)
        print(f"{label}: {len(res.ran)} run, {len(res.skipped)} cached, {time.perf_counter() - t:.0f} s", flush=True)
        folders[label] = preds / f"{method.name}-stride{STRIDE}"
    return folders


def _rank_value(cell) -> float:
    return np.inf if cell is None or cell.ate_median is None else cell.ate_median


def summarize(release: str, data: Path, folders: dict) -> dict:
    """Scores and targets as a plain dict (also what --write-docs renders)."""
    rep = evaluate_predictions(release if release != "mini" else "mini", folders, data_dir=data)
    by = {(r.method, r.clip_id): r for r in rep.results}
    clips = list(rep.evaluated)
    per_clip = {}
    for cid in clips:
        solved = [m for m in folders if not by[(m, cid)].failed]
        per_clip[cid] = {"tags": list(rep.clip_info[cid]["tags"]), "mode": rep.clip_info[cid]["mode"],
                         "solved_by": solved, "failed_by": [m for m in folders if m not in solved],
                         "colmap": _clip_cell(by[("colmap", cid)])}
    cells = rep.table2.cells.get("colmap", {})
    tags = [t for t in CHALLENGE_TAGS if t in cells]
    ours = [_rank_value(cells.get(t)) for t in tags]
    paper = [PAPER_COLMAP_ATE[t] for t in tags]
    rho = float(spearmanr(ours, paper).statistic) if len(tags) >= 2 else float("nan")
    t1 = {r.method: r.to_dict() for r in rep.table1}
    fail = t1["colmap"]["failure_rate"]
    challenge = [c for c in clips if per_clip[c]["tags"]]
    targets = {
        "colmap failure rate in [40, 75] %": TARGET_FAIL[0] <= fail <= TARGET_FAIL[1],
        f"Spearman rho >= {TARGET_RHO} over the tags": rho >= TARGET_RHO,
        "every clip solved by at least one configuration": all(per_clip[c]["solved_by"] for c in clips),
        "every challenge clip failed by at least one configuration": all(per_clip[c]["failed_by"] for c in challenge),
    }
    return {"release": rep.release, "n_clips": len(clips), "table1": t1,
            "table2": {t: {"n_clips": cells[t].n_clips, "n_with_estimate": cells[t].n_with_estimate,
                           "ate_median": cells[t].ate_median, "rpe_r_mean": cells[t].rpe_r_mean,
                           "failure_rate": cells[t].failure_rate} for t in tags},
            "rho": rho, "per_clip": per_clip, "targets": targets}


def _clip_cell(r) -> dict:
    return {"ate": r.ate, "rpe_r": r.rpe_r, "n_estimated": r.n_estimated, "n_frames": r.n_frames,
            "failed": r.failed, "reasons": list(r.reasons)}


def _f(x, d=3) -> str:
    return "–" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{d}f}"


def markdown(s: dict, header: str) -> str:
    out = [header, "", "Table 1 (stride 6, the paper's failure rule: ATE > 0.4 m or RPE-R > 0.4; "
           f"the paper's COLMAP: {PAPER_COLMAP_FAIL} % failures):", "",
           "| configuration (stride 6) | clips | w/ est | ATE med (m) | ATE (m) | RPE-R | fail % |", "|---|---|---|---|---|---|---|"]
    for m, r in s["table1"].items():
        out.append(f"| {m} | {r['n_clips']} | {r['n_with_estimate']} | {_f(r['ate_median'])} | "
                   f"{_f(r['ate_mean'])} ± {_f(r['ate_std'])} | {_f(r['rpe_r_mean'])} ± {_f(r['rpe_r_std'])} | "
                   f"{_f(r['failure_rate'], 1)} |")
    order = sorted(s["table2"], key=lambda t: -PAPER_COLMAP_ATE[t])
    out += ["", f"Table 2, `colmap` (the paper's configuration) against the paper's COLMAP column, tags from the "
            f"paper's hardest to its easiest; Spearman ρ of the median-ATE columns over the six tags = "
            f"**{_f(s['rho'], 2)}** (a tag with no estimate on any clip ranks hardest):", "",
            "| tag | clips | w/ est | fail % | ATE med (m) | RPE-R | paper ATE med | paper RPE-R |", "|---|---|---|---|---|---|---|---|"]
    for t in order:
        c = s["table2"][t]
        out.append(f"| {t} | {c['n_clips']} | {c['n_with_estimate']} | {_f(c['failure_rate'], 0)} | "
                   f"{_f(c['ate_median'])} | {_f(c['rpe_r_mean'])} | {PAPER_COLMAP_ATE[t]:.2f} | "
                   f"{PAPER_COLMAP_RPE_R[t]:.2f} |")
    out += ["", "Per clip: `colmap` ATE / RPE-R / estimated frames, solved by / failed by (of the three):", "",
            "| clip | tag | mode | colmap ATE (m) | RPE-R | estimated | solved by | failed by |", "|---|---|---|---|---|---|---|---|"]
    for cid, c in s["per_clip"].items():
        cm = c["colmap"]
        out.append(f"| {cid} | {', '.join(c['tags'])} | {c['mode']} | {_f(cm['ate'])} | {_f(cm['rpe_r'])} | "
                   f"{cm['n_estimated']}/{cm['n_frames']} | {', '.join(c['solved_by']) or '**none**'} | "
                   f"{', '.join(c['failed_by']) or '**none**'} |")
    out += ["", "Targets (issue 26):", ""]
    out += [f"- {'holds' if ok else '**does not hold**'}: {name}" for name, ok in s["targets"].items()]
    return "\n".join(out) + "\n"


def write_docs(text: str) -> None:
    doc = DOC.read_text()
    if BEGIN not in doc or END not in doc:
        raise SystemExit(f"{DOC} has no {BEGIN} ... {END} markers: add them where the section goes")
    head, rest = doc.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    tmp = DOC.with_suffix(".md.tmp")
    tmp.write_text(head + BEGIN + "\n" + text + END + tail)
    os.replace(tmp, DOC)
    print(f"wrote the section into {DOC}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", required=True, type=Path, help="work folder: builds, predictions, caches")
    ap.add_argument("--severity", nargs="*", default=[], metavar="TAG=VALUE", help="variant severities")
    ap.add_argument("--sources", nargs="*", default=None, help="variant: only these mini sources")
    ap.add_argument("--workers", type=int, default=2, help="clips built / run at once (default 2)")
    ap.add_argument("--timeout", type=float, default=900, help="seconds per clip and configuration")
    ap.add_argument("--write-docs", action="store_true", help="write the tables into docs/benchmarks.md")
    ap.add_argument("--json", type=Path, default=None, help="also write the summary as JSON here")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    release, key = prepare_release(args.work, _severities(args.severity), args.sources)
    data = args.work / f"data-{key}" if key != "mini" else args.work / f"data-mini-{code_key()}"
    build(release, data, args.workers)
    folders = run_configs(data, args.work / f"preds-{data.name[5:]}", args.workers, args.timeout)
    s = summarize(release, data, folders)
    header = (f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.machine()} "
              f"({os.cpu_count()} cores, shared), release {s['release']['name']} {s['release']['version']}, "
              f"{s['n_clips']} clips, `--workers {args.workers}`, one thread per clip, seed 0, "
              f"{time.perf_counter() - t0:.0f} s for this call (cached steps skipped).")
    text = markdown(s, header)
    print("\n" + text)
    if args.json:
        args.json.write_text(json.dumps(s, indent=1, default=float))
    if args.write_docs:
        write_docs(text)


if __name__ == "__main__":
    main()
