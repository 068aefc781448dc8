"""``orbit eval`` reports: score method prediction folders on a release, as the paper's tables.

:func:`evaluate_predictions` scores every (clip, method) pair with
:func:`~orbit_dataset.evaluation.scoring.evaluate_clip` against the clip's ground truth
(``Clip.world_from_camera()`` at the frame times ``Clip.timestamps``) and returns an
:class:`EvalReport`: Table 1 (:func:`~orbit_dataset.evaluation.scoring.summarize_methods`), Table 2
(:func:`~orbit_dataset.evaluation.scoring.by_group` over challenge tags), the rotation-pattern table
(``by_group`` over ``Clip.mode``) and the ATE-threshold sweep, plus what is needed to compare
two reports: the release name, version and content fingerprint, the
:func:`~orbit_dataset.evaluation.scoring.clip_set_signature` of the clips evaluated, and how many
clips had no local render or no prediction.

Which clips are evaluated: the release's clips in ``split``; with ``data_dir`` (a folder
written by ``orbit build``) only those with a local render (:func:`local_renders`); the
others are counted, never scored. Every evaluated clip gets a result for every method: a
missing prediction file, or one that cannot be read, is a failed clip (reasons
:data:`NO_PREDICTION`, :data:`UNREADABLE`; the read error is kept in the report).

Prediction folders hold one file per clip named by clip id (see
:func:`~orbit_dataset.trajectories.find_predictions`): TUM with clip times ``i / fps`` in
seconds, or KITTI / COLMAP / ``.npy`` numbered by frame. NaN/inf poses count as dropped frames;
KITTI and ``.npy`` rotation blocks that are a rotation up to a uniform scale are projected onto
SO(3), others (reflections, shears) make the file unreadable. Clips whose timestamps matched no
frame, or fewer than half (:meth:`EvalReport.match_problems`), are warned about
(:func:`~orbit_dataset.evaluation.text.format_warnings`). Library code: never prints.
"""

from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from orbit_dataset import __version__
from orbit_dataset.dataset.renders import local_renders
from orbit_dataset.errors import (
    DegenerateTrajectoryError,
    InvalidInputError,
    OrbitError,
    OrbitFileNotFoundError,
)
from orbit_dataset.evaluation.alignment import fit_alignment
from orbit_dataset.evaluation.scoring import (
    NO_MATCH,
    PAPER_THRESHOLDS,
    ClipMetrics,
    FailureSweep,
    FailureThresholds,
    GroupTable,
    Table1Row,
    by_group,
    clip_set_signature,
    evaluate_clip,
    failure_sweep,
    summarize_methods,
)
from orbit_dataset.evaluation.text import format_warnings
from orbit_dataset.files import atomic_write_text
from orbit_dataset.release.io import load_release
from orbit_dataset.trajectories.association import DEFAULT_MAX_DIFF, match_to_frames
from orbit_dataset.trajectories.container import Trajectory
from orbit_dataset.trajectories.files import detect_format, find_predictions, read_trajectory

#: ``ClipMetrics.reasons`` of a clip whose prediction file is missing / cannot be read.
NO_PREDICTION = "no_prediction"
UNREADABLE = "unreadable_prediction"
REPORT_FORMAT, REPORT_FORMAT_VERSION = "orbit-eval-report", 1
#: The run record ``orbit baseline`` writes in a predictions folder (its ``stride`` is read here).
RUN_JSON = "run.json"
#: Files :func:`write_report` writes into the output folder.
JSON_NAME = "report.json"
CSV_NAMES = {"clips": "clips.csv", "table1": "table1.csv", "table2": "table2_challenges.csv",
             "rotation": "rotation_patterns.csv"}
#: Metrics ranked (easiest / hardest group) in Table 2 and in the rotation-pattern table.
TABLE2_METRICS = ("ate_median", "rpe_r_mean")
ROTATION_METRICS = ("rpe_r_mean", "ate_median")
#: A clip whose prediction matched fewer than this fraction of its frames is warned about (the
#: other frames were filled by copying): its timestamps are likely in another unit or offset.
FEW_MATCHED_FRACTION = 0.5


# --------------------------------------------------------------------------- inputs


@dataclass(frozen=True)
class MethodInput:
    """A method's predictions and what became of them.

    Attributes:
        name: method label (the folder name, or ``NAME`` of ``NAME=PATH``).
        path: the predictions folder.
        n_predictions: prediction files found in it.
        no_prediction: evaluated clips without a prediction file (failed).
        unreadable: evaluated clip -> read error, for files that could not be read (failed).
        not_evaluated: clip ids with a prediction that were not evaluated (not in the split,
            not in the release, or without a local render).
        stride: the method was given every ``stride``-th frame (``run.json`` of ``orbit baseline``
            in the folder says so) and is scored on those frames only (:func:`given_stride`).
    """

    name: str
    path: str
    n_predictions: int = 0
    no_prediction: tuple[str, ...] = ()
    unreadable: dict = field(default_factory=dict)
    not_evaluated: tuple[str, ...] = ()
    stride: int = 1

    def to_dict(self) -> dict:
        return {"name": self.name, "path": self.path, "n_predictions": self.n_predictions, "stride": self.stride,
                "n_no_prediction": len(self.no_prediction), "n_unreadable": len(self.unreadable),
                "n_not_evaluated": len(self.not_evaluated), "no_prediction": list(self.no_prediction),
                "unreadable": dict(self.unreadable), "not_evaluated": list(self.not_evaluated)}

    @classmethod
    def from_dict(cls, d: Mapping) -> "MethodInput":
        return cls(d["name"], d["path"], d["n_predictions"], tuple(d["no_prediction"]), dict(d["unreadable"]),
                   tuple(d["not_evaluated"]), int(d.get("stride", 1)))


def parse_method(arg) -> tuple[str, Path]:
    """``"PATH"`` -> (folder name, PATH); ``"NAME=PATH"`` -> (NAME, PATH). An argument naming an
    existing folder is always a path, even if it contains ``=``."""
    text = os.fspath(arg)
    if "=" in text and not Path(text).is_dir():
        name, path = text.split("=", 1)
    else:
        path = text
        name = Path(text.rstrip("/\\") or text).name
    if not name or not path or any(c in name for c in "\n\r\t,"):
        raise InvalidInputError(f"cannot read a method from {text!r}: give a predictions folder (the method is "
                                "named after it) or NAME=FOLDER with a NAME without commas")
    return name, Path(path)


def given_stride(pred_dir) -> int:
    """The frame stride a predictions folder was made with: ``stride`` of its ``run.json`` (written by
    ``orbit baseline --stride K``), else 1. A run with stride K is scored on frames ``0, K, 2K, ...``
    of each clip (the frames it was given); frames it dropped among those still follow the fill rule.

    Raises:
        InvalidInputError: a ``run.json`` that is not JSON or whose stride is not an integer >= 1.
    """
    path = Path(pred_dir) / RUN_JSON
    if not path.is_file():
        return 1
    try:
        stride = json.loads(path.read_text(encoding="utf-8")).get("stride", 1)
    except (OSError, ValueError, AttributeError) as exc:
        raise InvalidInputError(f"{path}: cannot be read ({exc}); it should be the run.json of `orbit baseline`") \
            from None
    if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
        raise InvalidInputError(f"{path}: stride must be an integer >= 1; got {stride!r}")
    return stride


def _methods(predictions) -> list[tuple[str, Path]]:
    items = ([(str(k), Path(v)) for k, v in predictions.items()] if isinstance(predictions, Mapping)
             else [parse_method(p) for p in ([predictions] if isinstance(predictions, (str, os.PathLike))
                                             else predictions)])
    if not items:
        raise InvalidInputError("no predictions folder given; pass at least one (one per method)")
    names = [n for n, _ in items]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InvalidInputError(f"method name {dup[0]!r} is used twice; name the folders apart with NAME=FOLDER")
    return items


@dataclass(frozen=True, eq=False)
class ClipTrajectories:
    """What the top-view plot of a clip needs (kept with ``keep_trajectories=True``, not serialised):
    GT camera centres (F, 3), GT mean camera up direction (3,), and per method with an estimate
    the Sim(3)-aligned estimated centres (F, 3), on the clip's frames."""

    gt: np.ndarray
    up: np.ndarray
    estimates: dict


@dataclass(eq=False)
class EvalReport:
    """An evaluation of methods on (part of) a release; tables are derived from ``results``.

    Attributes:
        release: ``{"name", "version", "schema_version", "fingerprint"}``.
        split: the split evaluated (None: all).
        data_dir: the dataset folder checked for local renders (None: not checked).
        thresholds, max_diff: the failure rule and the time tolerance (None: per clip
            ``min(0.01, 0.49 / fps)``).
        selected: ids of the release's clips in the split, in release order.
        evaluated: the ones evaluated (with a local render when ``data_dir`` is given).
        no_local_render: clip id -> reason, for selected clips without a local render.
        clip_info: evaluated clip id -> ``{"tags", "mode", "noise", "n_frames", "fps"}``.
        methods: :class:`MethodInput` per method, in order.
        results: one :class:`~orbit_dataset.evaluation.scoring.ClipMetrics` per (method, clip).
        trajectories: clip id -> :class:`ClipTrajectories` (only with ``keep_trajectories``).
    """

    release: dict
    split: str | None
    data_dir: str | None
    thresholds: FailureThresholds
    max_diff: float | None
    selected: list
    evaluated: list
    no_local_render: dict
    clip_info: dict
    methods: list
    results: list
    trajectories: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self.signature = clip_set_signature(self.evaluated)
        self.selected_signature = clip_set_signature(self.selected)
        self.table1: list[Table1Row] = summarize_methods(self.results)
        self.table2: GroupTable = by_group(self.results, {c: i["tags"] for c, i in self.clip_info.items()},
                                           metrics=TABLE2_METRICS)
        self.rotation: GroupTable = by_group(self.results, {c: i["mode"] for c, i in self.clip_info.items()},
                                             metrics=ROTATION_METRICS)
        self.sweep: FailureSweep = failure_sweep(self.results)

    @property
    def complete(self) -> bool:
        """True when every selected clip was evaluated (nothing missing locally)."""
        return len(self.evaluated) == len(self.selected)

    def method_results(self, method: str) -> list[ClipMetrics]:
        return [r for r in self.results if r.method == method]

    def match_problems(self, method: str) -> dict:
        """Clips of ``method`` whose timestamps matched badly: ``{"no_match": {clip: association
        error}, "few_matched": {clip: {"n_estimated", "n_frames"}}}``; few is below
        :data:`FEW_MATCHED_FRACTION` of the clip's frames."""
        rs = self.method_results(method)
        return {"no_match": {r.clip_id: r.match_error or "" for r in rs if NO_MATCH in r.reasons},
                "few_matched": {r.clip_id: {"n_estimated": r.n_estimated, "n_frames": r.n_frames} for r in rs
                                if r.has_estimate and r.n_estimated < FEW_MATCHED_FRACTION * r.n_frames}}

    def to_dict(self) -> dict:
        """JSON-ready dict (no NaN: missing statistics are None)."""
        return {
            "format": REPORT_FORMAT, "format_version": REPORT_FORMAT_VERSION, "orbit_dataset_version": __version__,
            "release": dict(self.release), "split": self.split, "data_dir": self.data_dir,
            "thresholds": asdict(self.thresholds), "max_diff": self.max_diff,
            "clips": {"selected": len(self.selected), "evaluated": len(self.evaluated),
                      "no_local_render": len(self.no_local_render), "complete": self.complete,
                      "signature": self.signature, "selected_signature": self.selected_signature,
                      "selected_ids": list(self.selected), "evaluated_ids": list(self.evaluated),
                      "no_local_render_ids": dict(self.no_local_render)},
            "clip_info": {c: dict(i) for c, i in self.clip_info.items()},
            "methods": [{**m.to_dict(), **self.match_problems(m.name), "warnings": format_warnings(self, m.name)}
                        for m in self.methods],
            "table1": [r.to_dict() for r in self.table1],
            "table2": self.table2.to_dict(), "rotation_patterns": self.rotation.to_dict(),
            "ate_sweep": self.sweep.to_dict(),
            "results": [r.to_dict() for r in self.results],
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> "EvalReport":
        """Rebuild a report from :meth:`to_dict` output (tables are recomputed from the results)."""
        if not isinstance(d, Mapping) or d.get("format") != REPORT_FORMAT:
            raise InvalidInputError(f"not an orbit eval report (its 'format' is not {REPORT_FORMAT!r}); "
                                    "give a report.json written by `orbit eval`")
        if d.get("format_version") != REPORT_FORMAT_VERSION:
            raise InvalidInputError(f"eval report format version {d.get('format_version')!r} is not supported "
                                    f"(this orbit-dataset reads {REPORT_FORMAT_VERSION}); re-run `orbit eval`")
        clips = d["clips"]
        results = [ClipMetrics(**{**r, "reasons": tuple(r["reasons"])}) for r in d["results"]]
        return cls(dict(d["release"]), d["split"], d["data_dir"], FailureThresholds(**d["thresholds"]),
                   d["max_diff"], list(clips["selected_ids"]), list(clips["evaluated_ids"]),
                   dict(clips["no_local_render_ids"]), {c: dict(i) for c, i in d["clip_info"].items()},
                   [MethodInput.from_dict(m) for m in d["methods"]], results)


# --------------------------------------------------------------------------- evaluation


def _read_prediction(path: Path, fps: float) -> Trajectory:
    fmt = detect_format(path)
    options = {"nonfinite": "drop"}
    if fmt in ("kitti", "npy"):
        options["orthonormalize"] = True
    return read_trajectory(path, fmt, fps=fps, **options)


def read_prediction(path, fps: float) -> Trajectory:
    """A prediction file read as ``orbit eval`` reads it (NaN/inf poses dropped; KITTI and
    ``.npy`` rotation blocks projected onto SO(3))."""
    return _read_prediction(Path(path), fps)


def clip_tolerance(clip, max_diff: float | None = None) -> float:
    """The time tolerance (s) ``orbit eval`` matches ``clip``'s frames with: ``max_diff``, else
    ``min(0.01, 0.49 / fps)``."""
    return max_diff if max_diff is not None else min(DEFAULT_MAX_DIFF, 0.49 / clip.fps)


def scored_ground_truth(clip, stride: int = 1) -> Trajectory:
    """The ground truth ``orbit eval`` scores a method given every ``stride``-th frame on: frames
    ``0, stride, 2 stride, ...`` of ``clip`` (``Clip.timestamps``, ``Clip.world_from_camera()``)."""
    gt = Trajectory(clip.timestamps, clip.world_from_camera(), clip.id)
    return gt.subset(np.arange(0, len(gt), stride)) if stride > 1 else gt


def aligned_estimate(gt: Trajectory, est: Trajectory, max_diff: float):
    """``(FrameMatch, Similarity)``: ``est`` put on ``gt``'s frames with the fill rule and its
    Sim(3) alignment to ``gt``, exactly as the scores are computed (the top views and ``orbit
    show`` draw ``similarity.apply_poses(match.trajectory.poses)``); None when no timestamp
    matches a frame."""
    try:
        match = match_to_frames(est, gt.timestamps, max_diff=max_diff)
    except OrbitError:
        return None
    return match, fit_alignment(gt, match.trajectory, "sim3")


def _aligned(gt: Trajectory, est: Trajectory, max_diff: float) -> np.ndarray | None:
    found = aligned_estimate(gt, est, max_diff)
    return None if found is None else found[1].apply_points(found[0].trajectory.positions)


def evaluate_predictions(release, predictions, *, data_dir=None, split: str | None = "test",
                         thresholds: FailureThresholds = PAPER_THRESHOLDS, max_diff: float | None = None,
                         keep_trajectories: bool = False) -> EvalReport:
    """Score prediction folders on a release.

    Args:
        release: a :class:`~orbit_dataset.release.Release` or a ``load_release`` argument
            (``"mini"``, a release folder).
        predictions: ``{method: folder}``, or folders / ``"NAME=FOLDER"`` strings (see
            :func:`parse_method`).
        data_dir: a dataset folder written by ``orbit build``: clips without a local render
            there (:func:`local_renders`) are left out and counted. None scores every clip.
        split: the split to score (None: every clip).
        thresholds: the failure rule (paper: ATE > 0.4 m or RPE-r > 0.4).
        max_diff: time tolerance (s) between a prediction and a frame; None: per clip
            ``min(0.01, 0.49 / fps)`` (evo's 0.01 s, kept below half a frame interval).
        keep_trajectories: keep GT and aligned estimates for plots (:class:`ClipTrajectories`).

    Raises:
        InvalidInputError: no clip to score, or bad method arguments.
        OrbitFileNotFoundError / NotABuildError: a predictions folder or ``data_dir`` is missing.
        TrajectoryFormatError: two files in a folder claim the same clip.
        DegenerateTrajectoryError: a clip's ground truth is unusable (a release problem).
    """

    if max_diff is not None and not (isinstance(max_diff, (int, float)) and 0 <= max_diff < float("inf")):
        raise InvalidInputError(f"max_diff must be a finite number of seconds >= 0 (or None); got {max_diff!r}")
    release = load_release(release)
    methods = _methods(predictions)
    selected = release.select(split=split)
    if not selected:
        splits = sorted({c.split for c in release.clips})
        raise InvalidInputError(f"release {release.name!r} has no clip in split {split!r}; its splits are {splits}")
    fingerprint, missing = release.fingerprint(), {}
    if data_dir is not None:
        renders = local_renders(data_dir, release, selected, release_fingerprint=fingerprint)
        missing = {c: why for c, why in renders.items() if why}
    clips = [c for c in selected if c.id not in missing]
    if not clips:
        raise InvalidInputError(f"none of the {len(selected)} clips of {release.name!r} (split {split!r}) has a "
                                f"local render in {data_dir}; build them first: `orbit build {release.name} --out "
                                f"{data_dir}`, or leave out --data")
    found = {name: find_predictions(path) for name, path in methods}
    gts = {c.id: scored_ground_truth(c) for c in clips}
    evaluated = {c.id for c in clips}
    results, inputs, trajectories = [], [], {}
    for name, path in methods:
        preds, no_pred, unreadable, stride = found[name], [], {}, given_stride(path)
        for clip in clips:
            # scored on the frames the method was given
            gt = gts[clip.id] if stride == 1 else scored_ground_truth(clip, stride)
            tol = clip_tolerance(clip, max_diff)
            base = dict(clip_id=clip.id, method=name, has_estimate=False, n_frames=len(gt), n_filled=len(gt))
            file = preds.get(clip.id)
            if file is None:
                no_pred.append(clip.id)
                results.append(ClipMetrics(**base, reasons=(NO_PREDICTION,)))
                continue
            try:
                est = _read_prediction(file, clip.fps)
            except Exception as exc:  # noqa: BLE001 - any unreadable file fails its clip, not the report
                msg = str(exc) if isinstance(exc, OrbitError) else f"{type(exc).__name__}: {exc}"
                unreadable[clip.id] = msg if str(file) in msg else f"{file}: {msg}"
                results.append(ClipMetrics(**base, reasons=(UNREADABLE,)))
                continue
            try:
                res = evaluate_clip(gt, est, clip_id=clip.id, method=name, max_diff=tol, thresholds=thresholds)
            except DegenerateTrajectoryError as exc:
                raise DegenerateTrajectoryError(f"release {release.name!r}, clip {clip.id!r}: {exc}") from exc
            results.append(res)
            if keep_trajectories and res.has_estimate:
                aligned = _aligned(gt, est, tol)
                if aligned is not None:
                    trajectories.setdefault(clip.id, {})[name] = aligned
        inputs.append(MethodInput(name, str(path), len(preds), tuple(no_pred), unreadable,
                                  tuple(sorted(set(preds) - evaluated)), stride))
    kept = {}
    if keep_trajectories:
        for c in clips:
            up = -np.mean(gts[c.id].rotations[:, :, 1], axis=0)
            kept[c.id] = ClipTrajectories(np.array(gts[c.id].positions), up, trajectories.get(c.id, {}))
    info = {c.id: {"tags": list(c.tags), "mode": c.mode, "noise": c.noise, "n_frames": c.n_frames,
                   "fps": float(c.fps)} for c in clips}
    meta = {"name": release.name, "version": str(release.version), "schema_version": int(release.schema_version),
            "fingerprint": fingerprint}
    return EvalReport(meta, split, None if data_dir is None else str(data_dir), thresholds, max_diff,
                      [c.id for c in selected], [c.id for c in clips], missing, info, inputs, results, kept)


# --------------------------------------------------------------------------- files


def write_json(report: EvalReport, path) -> Path:
    """``report.to_dict()`` as indented JSON, atomically."""
    return atomic_write_text(path, json.dumps(report.to_dict(), indent=1, allow_nan=False) + "\n")


def read_report(path) -> EvalReport:
    """An :class:`EvalReport` from a report.json written by :func:`write_json`."""
    path = Path(path)
    if path.is_dir():
        path = path / JSON_NAME
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise OrbitFileNotFoundError(f"eval report {str(path)!r} does not exist") from None
    except (OSError, ValueError) as exc:
        raise InvalidInputError(f"{path}: cannot be read as JSON ({exc}); re-run `orbit eval`") from None
    return EvalReport.from_dict(data)


def _identity(report: EvalReport) -> dict:
    return {"release": report.release["name"], "release_version": report.release["version"],
            "clip_set_signature": report.signature}


def csv_tables(report: EvalReport) -> dict[str, list[dict]]:
    """The rows of each CSV file (keys of :data:`CSV_NAMES`); every row carries the release
    name and version and the clip-set signature, so a CSV alone stays comparable."""
    ident = _identity(report)
    clips = [{**ident, **{k: (";".join(v) if k == "reasons" else v) for k, v in r.to_dict().items()},
              "tags": ";".join(report.clip_info[r.clip_id]["tags"]), "mode": report.clip_info[r.clip_id]["mode"]}
             for r in report.results]
    table1 = [{**ident, **r.to_dict()} for r in report.table1]

    def groups(table: GroupTable) -> list[dict]:
        rows = []
        for m in table.methods:
            for g, cell in table.cells[m].items():
                flags = {f"{k}_{metric}": table_rank[m][metric] == g
                         for k, table_rank in (("easiest", table.easiest), ("hardest", table.hardest))
                         for metric in table.metrics}
                rows.append({**ident, "method": m, "group": g, **asdict(cell), **flags})
        return rows

    return {"clips": clips, "table1": table1, "table2": groups(report.table2), "rotation": groups(report.rotation)}


def _csv_text(rows: list[dict]) -> str:
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows({k: ("" if v is None else repr(v) if isinstance(v, float) else v) for k, v in r.items()}
                         for r in rows)
    return buf.getvalue()


def check_out_dir(out_dir) -> Path:
    """``out_dir`` as a Path, after checking that a report can be written there: it is a folder, or
    can be made one (the nearest existing folder above it is writable and nothing on the way is a
    file). Call it before a long evaluation.

    Raises:
        InvalidInputError: ``out_dir`` or a parent of it is a file, or the folder is not writable.
    """
    out = Path(out_dir)
    for p in (out, *out.absolute().parents):
        if not p.exists():
            continue
        if not p.is_dir():
            what = "is a file" if p == out else f"is under {str(p)!r}, which is a file"
            raise InvalidInputError(f"report folder {str(out)!r} {what}; choose a folder for --out (it is created "
                                    "if missing), or --out - to write no files")
        if not os.access(p, os.W_OK | os.X_OK):
            raise InvalidInputError(f"report folder {str(out)!r}: cannot write in {str(p)!r}; choose a writable "
                                    "folder for --out, or --out - to write no files")
        break
    return out


def write_report(report: EvalReport, out_dir) -> list[Path]:
    """Write report.json and the CSV files (:data:`CSV_NAMES`) into ``out_dir``, each atomically.
    Floats are written exactly (shortest repr); missing values are empty cells."""
    out = check_out_dir(out_dir)
    paths = [write_json(report, out / JSON_NAME)]
    for key, rows in csv_tables(report).items():
        paths.append(atomic_write_text(out / CSV_NAMES[key], _csv_text(rows)))
    return paths


__all__ = [
    "CSV_NAMES", "ClipTrajectories", "EvalReport", "FEW_MATCHED_FRACTION", "JSON_NAME", "MethodInput",
    "NO_PREDICTION", "UNREADABLE", "aligned_estimate", "check_out_dir", "clip_tolerance", "read_prediction",
    "scored_ground_truth", "csv_tables", "evaluate_predictions", "given_stride",
    "parse_method", "read_report", "write_json", "write_report"
]
