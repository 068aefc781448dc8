"""``orbit eval --html``: ``index.html``, a self-contained page of an
:class:`~orbit_dataset.evaluation.report.EvalReport` beside ``report.json``.

Every number on the page comes from ``report.to_dict()`` (the dict ``report.json`` holds): a
number cell carries its full value in ``data-value`` (JSON: ``json.loads(data-value)`` equals
the report's value exactly, ``null`` where the report has none) and its place in ``report.json``
in ``data-json`` (a JSON list of keys, e.g. ``["table1", 0, "ate_median"]``); the text shown is
its rounding. The page holds Table 1, Table 2, the rotation-pattern table, the ATE-sweep and
rotation figures of :mod:`~orbit_dataset.evaluation.plots`, and one row per clip: a strip of
frame thumbnails (decoded from the clip's local render, when the report was made with a dataset
folder), its tags and rotation mode, its top view (ground truth against each method) and each
method's ATE, RPE-T, RPE-R and verdict. Rows filter by challenge tag and every table sorts by
any column (plain JavaScript, :mod:`~orbit_dataset.evaluation.html_assets`). Links are
relative; nothing is fetched from the network.

The page helpers (:func:`page`, :func:`number_cell`, :func:`tag_filter`) are shared by the
other HTML pages (the annotation report, the clip gallery).
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Iterable, Sequence

import cv2
import numpy as np

from orbit_dataset.dataset.frames import decode_frames
from orbit_dataset.dataset.layout import Manifest
from orbit_dataset.errors import InvalidInputError, OrbitError
from orbit_dataset.evaluation import plots
from orbit_dataset.evaluation.html_assets import CSS, JS
from orbit_dataset.evaluation.scoring import FailureThresholds
from orbit_dataset.evaluation.text import failure_rule_text, format_warnings
from orbit_dataset.files import atomic_write_text
from orbit_dataset.media.images import write_image

INDEX_NAME = "index.html"
THUMB_DIR = "thumbs"
PLOTS_DIR = "plots"
#: Frames in a clip's thumbnail strip, and their height (px).
STRIP_FRAMES, STRIP_HEIGHT = 6, 72


# --------------------------------------------------------------------------- page helpers


def esc(x) -> str:
    return html.escape(str(x), quote=True)


def number_cell(value, path: Sequence | None = None, *, digits: int = 3, cls: str = "", suffix: str = "") -> str:
    """A ``<td>`` showing ``value`` rounded to ``digits`` (``-`` for None) with its full value in
    ``data-value`` (JSON) and, with ``path``, its place in the report in ``data-json``."""
    if value is not None and not isinstance(value, (int, float)) or isinstance(value, bool):
        raise InvalidInputError(f"a number cell needs a number or None; got {value!r}")
    text = "-" if value is None else (f"{value:d}" if isinstance(value, int) else f"{value:.{digits}f}") + suffix
    attrs = f' data-value="{esc(json.dumps(value))}"'
    if path is not None:
        attrs += f' data-json="{esc(json.dumps(list(path)))}"'
    return f'<td{f" class={chr(34)}{cls}{chr(34)}" if cls else ""}{attrs}>{esc(text)}</td>'


def text_cell(text, *, sort=None, cls: str = "text", raw: bool = False) -> str:
    """A ``<td>`` of text (escaped unless ``raw``); ``sort``: its ``data-sort`` key."""
    attr = f' data-sort="{esc(sort)}"' if sort is not None else ""
    return f'<td class="{cls}"{attr}>{text if raw else esc(text)}</td>'


def tag_filter(table_id: str, tags: Iterable[str], label: str = "challenge tag") -> str:
    """A ``<select>`` filtering the rows of table ``table_id`` by their ``data-tags``."""
    opts = "".join(f'<option value="{esc(t)}">{esc(t)}</option>' for t in tags)
    return (f'<p><label>Filter by {esc(label)}: <select class="tag-filter" id="{esc(table_id)}-filter" '
            f'data-table="{esc(table_id)}"><option value="">all</option>{opts}<option value="-">(no tag)</option>'
            f'</select></label> <span id="{esc(table_id)}-count"></span></p>')


def table(table_id: str, header: Sequence[str], rows: Sequence[str], *, filterable: bool = False,
          header_above: str = "") -> str:
    """A sortable ``<table>``: ``header`` names (escaped), ``rows`` ready ``<tr>`` strings."""
    cls = "sortable" + (" filterable" if filterable else "")
    ths = "".join(f'<th class="{"name" if i == 0 else ""}">{esc(h)}</th>' for i, h in enumerate(header))
    return (f'<table id="{esc(table_id)}" class="{cls}"><thead>{header_above}<tr>{ths}</tr></thead>'
            f'<tbody>{"".join(rows)}</tbody></table>')


def page(title: str, body: str) -> str:
    """A whole HTML page: ``body`` with the inline stylesheet and script."""
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">'
            f'<title>{esc(title)}</title><style>{CSS}</style></head>\n<body>\n{body}\n'
            f'<script>{JS}</script>\n</body></html>\n')


def img(src: str, alt: str, cls: str) -> str:
    return f'<a href="{esc(src)}"><img class="{cls}" src="{esc(src)}" alt="{esc(alt)}"></a>'


# --------------------------------------------------------------------------- thumbnails


def frame_strip(frames: np.ndarray, height: int = STRIP_HEIGHT) -> np.ndarray:
    """uint8 (N, H, W, 3) frames side by side, each resized to ``height`` px: (height, N*w, 3)."""
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or len(frames) == 0 or frames.dtype != np.uint8:
        raise InvalidInputError(f"frames must be uint8 (N >= 1, H, W, 3); got {frames.dtype} {frames.shape}")
    width = max(1, round(frames.shape[2] * height / frames.shape[1]))
    return np.concatenate([cv2.resize(f, (width, height), interpolation=cv2.INTER_AREA) for f in frames], axis=1)


def strip_indices(n_frames: int, n: int = STRIP_FRAMES) -> np.ndarray:
    """``n`` frame indices spread evenly over a clip of ``n_frames`` (first and last included)."""
    return np.unique(np.round(np.linspace(0, max(int(n_frames) - 1, 0), max(1, min(n, int(n_frames))))).astype(int))


def clip_frames(data_dir, config: str, clip_id: str, indices, fps: float) -> np.ndarray:
    """Frames ``indices`` of a clip built in ``data_dir`` (its video, decoded by timestamp i / fps).

    Raises:
        NotABuildError / FrameNotFoundError / VideoError: not built, or not decodable.
    """

    cfg = Manifest.load(Path(data_dir), must_exist=True).configs.get(config)
    record = None if cfg is None else cfg.clips.get(clip_id)
    if record is None or not record.video:
        raise InvalidInputError(f"clip {clip_id!r} of {config!r} is not built in {data_dir}")
    return decode_frames(Path(data_dir) / record.video, np.asarray(indices) / float(fps), fps)


def write_strips(report, data_dir, out_dir) -> dict:
    """``thumbs/<clip>.jpg`` (a :func:`frame_strip`) for each evaluated clip whose local render can
    be decoded; returns clip id -> path relative to ``out_dir``, or -> the reason there is none."""

    out, name = {}, report.release["name"]
    for cid in report.evaluated:
        info = report.clip_info[cid]
        if data_dir is None:
            out[cid] = ValueError("no dataset folder (--data) to take frames from")
            continue
        try:
            frames = clip_frames(data_dir, name, cid, strip_indices(info["n_frames"]), info["fps"])
        except (OrbitError, OSError, ValueError) as exc:  # a clip without frames keeps its row
            out[cid] = exc
            continue
        rel = f"{THUMB_DIR}/{cid}.jpg"
        write_image(Path(out_dir) / rel, frame_strip(frames), jpeg_quality=85)
        out[cid] = rel
    return out


# --------------------------------------------------------------------------- the eval page

_T1 = [("n_clips", "clips", 0), ("n_with_estimate", "with estimate", 0), ("n_failed", "failed", 0),
       ("failure_rate", "failure %", 1), ("ate_median", "ATE median (m)", 3), ("ate_mean", "ATE mean", 3),
       ("ate_std", "ATE std", 3), ("rpe_r_mean", "RPE-R mean", 3), ("rpe_r_std", "RPE-R std", 3),
       ("rpe_t_mean", "RPE-T mean (m)", 3), ("rpe_t_std", "RPE-T std", 3)]
_METRIC_NAMES = {"ate_median": "median ATE (m)", "rpe_r_mean": "mean RPE-R", "ate_mean": "mean ATE (m)",
                 "rpe_t_mean": "mean RPE-T (m)", "failure_rate": "failure %"}
_CLIP_METRICS = [("ate", "ATE"), ("rpe_t", "RPE-T"), ("rpe_r", "RPE-R")]


def _table1(d: dict) -> str:
    rows = [f'<tr>{text_cell(r["method"], cls="name")}'
            + "".join(number_cell(r[k], ["table1", i, k], digits=dg) for k, _, dg in _T1) + "</tr>"
            for i, r in enumerate(d["table1"])]
    return table("table1", ["method"] + [h for _, h, _ in _T1], rows)


def _group_table(d: dict, key: str, table_id: str, first: str) -> str:
    t = d[key]
    metrics, methods = t["metrics"], t["methods"]
    above = (f'<tr><th class="name"></th>' + "".join(f'<th colspan="{len(methods)}">{esc(_METRIC_NAMES.get(m, m))}'
                                                      f'</th>' for m in metrics) + "</tr>")
    rows = []
    for g in t["groups"]:
        cells = [text_cell(g, cls="name")]
        for metric in metrics:
            for m in methods:
                cell = t["cells"].get(m, {}).get(g)
                mark = ("easiest" if t["easiest"][m][metric] == g else
                        "hardest" if t["hardest"][m][metric] == g else "")
                if cell is None:
                    cells.append(text_cell("-", cls="none"))
                else:
                    cells.append(number_cell(cell[metric], [key, "cells", m, g, metric], cls=mark))
        rows.append(f'<tr>{"".join(cells)}</tr>')
    return table(table_id, [first] + [m for _ in metrics for m in methods], rows, header_above=above)


def _verdict(r: dict) -> str:
    if not r["failed"]:
        return text_cell("ok", sort="ok", cls="text ok")
    why = ", ".join(r["reasons"]) or "failed"
    return text_cell(f"failed ({why})", sort="failed " + why, cls="text failed")


def _clips_table(d: dict, strips: dict, top_views: dict) -> str:
    methods = [m["name"] for m in d["methods"]]
    index = {(r["clip_id"], r["method"]): i for i, r in enumerate(d["results"])}
    above = ('<tr><th class="name"></th><th></th><th></th><th></th><th></th>'
             + "".join(f'<th colspan="{len(_CLIP_METRICS) + 1}">{esc(m)}</th>' for m in methods) + "</tr>")
    rows = []
    for cid in d["clips"]["evaluated_ids"]:
        info = d["clip_info"][cid]
        strip = strips.get(cid)
        cells = [text_cell(cid, cls="name"),
                 text_cell(img(strip, f"frames of {cid}", "strip"), raw=True, sort=cid) if isinstance(strip, str)
                 else text_cell(f"no frames: {strip}" if strip is not None else "no frames", cls="text none"),
                 text_cell(" ".join(f'<span class="tag">{esc(t)}</span>' for t in info["tags"]) or "-", raw=True,
                           sort=" ".join(info["tags"])),
                 text_cell(info["mode"]),
                 text_cell(img(top_views[cid], f"top view of {cid}", "top"), raw=True, sort=cid)
                 if cid in top_views else text_cell("no top view", cls="text none")]
        for m in methods:
            i = index[(cid, m)]
            r = d["results"][i]
            cells += [number_cell(r[k], ["results", i, k]) for k, _ in _CLIP_METRICS] + [_verdict(r)]
        rows.append(f'<tr data-clip="{esc(cid)}" data-tags="{esc(" ".join(info["tags"]))}">{"".join(cells)}</tr>')
    header = ["clip", "frames", "tags", "mode", "top view"] + [h for _ in methods for h in
                                                               [n for _, n in _CLIP_METRICS] + ["verdict"]]
    return table("clips", header, rows, filterable=True, header_above=above)


def render_eval_page(d: dict, *, strips: dict | None = None, figures: dict | None = None,
                     top_views: dict | None = None, warnings: Sequence[str] = ()) -> str:
    """The HTML of an eval report from ``d`` (``EvalReport.to_dict()``, or a loaded report.json).

    ``strips``: clip -> relative image path (or the reason there is none); ``figures``: title ->
    relative image path; ``top_views``: clip -> relative image path."""

    rel, clips = d["release"], d["clips"]
    title = f"orbit eval: {rel['name']} {rel['version']}"
    tags = sorted({t for i in d["clip_info"].values() for t in i["tags"]})
    parts = [f"<h1>{esc(title)}</h1>",
             f'<p class="meta">split {esc(d["split"] or "all")}: {clips["evaluated"]} of {clips["selected"]} clips '
             f'evaluated; clip set signature <code>{esc(clips["signature"][:16])}</code>; release fingerprint '
             f'<code>{esc(rel["fingerprint"][:16])}</code>; orbit-dataset {esc(d["orbit_dataset_version"])}</p>',
             f'<p class="meta">failure: {esc(failure_rule_text(FailureThresholds(**d["thresholds"])))}. '
             f'Numbers are rounded; each cell holds its exact value (<code>data-value</code>), as in '
             f'<a href="report.json">report.json</a>.</p>']
    parts += [f'<p class="warn">warning: {esc(w)}</p>' for w in warnings]
    parts += ["<h2>Table 1: per method</h2>", _table1(d),
              "<h2>Table 2: per challenge tag</h2>", '<p class="meta">blue: easiest, red: hardest group of each '
              'method and metric</p>', _group_table(d, "table2", "table2", "challenge"),
              "<h2>Rotation patterns</h2>", _group_table(d, "rotation_patterns", "rotation", "rotation mode")]
    for name, src in (figures or {}).items():
        parts += [f"<h2>{esc(name)}</h2>", f'<p><img class="figure" src="{esc(src)}" alt="{esc(name)}"></p>']
    parts += ["<h2>Clips</h2>", tag_filter("clips", tags), _clips_table(d, strips or {}, top_views or {})]
    return page(title, "\n".join(parts))


def write_html(report, out_dir, *, data_dir=None) -> list[Path]:
    """Write ``index.html`` into ``out_dir`` with its images: the figures and top views
    (:func:`~orbit_dataset.evaluation.plots.write_plots` into ``plots/``; matplotlib needed; the
    report must keep its trajectories, ``keep_trajectories=True``) and the thumbnail strips
    (``thumbs/``, from the local renders in ``data_dir``). Returns the paths written.

    Raises:
        MissingDependencyError: matplotlib is not installed.
        InvalidInputError: the report kept no trajectories.
    """

    plots.require_matplotlib()
    if report.evaluated and not report.trajectories:
        raise InvalidInputError("the report keeps no trajectories to draw; evaluate with keep_trajectories=True "
                                "(orbit eval --html does)")
    out = Path(out_dir)
    written = plots.write_plots(report, out / PLOTS_DIR)
    strips = write_strips(report, data_dir, out)
    written += [out / s for s in strips.values() if isinstance(s, str)]
    figures = {"Failure rate against the ATE threshold": f"{PLOTS_DIR}/{plots.SWEEP_NAME}",
               "RPE-R per rotation pattern": f"{PLOTS_DIR}/{plots.ROTATION_NAME}"}
    top_views = {c: f"{PLOTS_DIR}/{plots.TRAJECTORY_DIR}/{c}.png" for c in report.trajectories}
    text = render_eval_page(report.to_dict(), strips=strips, figures=figures, top_views=top_views,
                            warnings=format_warnings(report))
    written.append(atomic_write_text(out / INDEX_NAME, text))
    return written


__all__ = ["INDEX_NAME", "PLOTS_DIR", "STRIP_FRAMES", "THUMB_DIR", "clip_frames", "frame_strip", "number_cell",
           "page", "render_eval_page", "strip_indices", "table", "tag_filter", "text_cell", "write_html",
           "write_strips"]
