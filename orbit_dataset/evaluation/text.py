"""Plain-text tables of an :class:`~orbit_dataset.evaluation.report.EvalReport` (what ``orbit eval`` prints).

* Table 1: one row per method (ATE median, ATE / RPE-R / RPE-T mean +- std, failure %).
* Table 2: one row per challenge tag, median ATE and mean RPE-R per method.
* Rotation patterns: one row per rotation mode, mean RPE-R per method.

In Tables 2 and 3 the easiest group of each method and metric is marked ``*`` and the
hardest ``!`` (the paper's blue and red); ``highlight(text, kind)`` can colour them too
(kind ``"easiest"`` / ``"hardest"``). Missing values print as ``-``.
"""

from __future__ import annotations

from typing import Callable, Sequence

from orbit_dataset.evaluation.scoring import GroupTable
from orbit_dataset.views.motion import MODES

MARKS = {"easiest": "*", "hardest": "!"}
Highlight = Callable[[str, str], str]


def _num(v, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def _pm(mean, std) -> str:
    return "-" if mean is None else f"{mean:.3f} ± {std:.3f}"


def render_table(header: Sequence[str], rows: Sequence[Sequence], highlight: Highlight | None = None,
                 header2: Sequence[str] | None = None) -> str:
    """Aligned text table. A cell is a string or ``(text, kind)``; the first column is
    left-aligned, the others right-aligned; ``highlight`` is applied after padding."""
    heads = [list(header)] + ([list(header2)] if header2 else [])
    cells = [[c if isinstance(c, tuple) else (str(c), None) for c in row] for row in rows]
    width = [max([len(h[i]) for h in heads] + [len(r[i][0]) for r in cells]) for i in range(len(header))]

    def pad(i, text):
        return text.ljust(width[i]) if i == 0 else text.rjust(width[i])

    lines = ["  ".join(pad(i, h) for i, h in enumerate(head)).rstrip() for head in heads]
    lines.append("  ".join("-" * w for w in width))
    for row in cells:
        out = []
        for i, (text, kind) in enumerate(row):
            p = pad(i, text)
            out.append(highlight(p, kind) if highlight and kind else p)
        lines.append("  ".join(out).rstrip())
    return "\n".join(lines)


def format_header(report) -> str:
    """What was evaluated: release, clip counts and signature, per-method prediction counts."""
    rel = report.release
    n_sel, n_ev = len(report.selected), len(report.evaluated)
    lines = [f"release {rel['name']} {rel['version']} (fingerprint {rel['fingerprint'][:16]}), "
             f"split {report.split or 'all'}: {_count(n_sel, 'clip')}"]
    if report.data_dir is None:
        lines.append(f"local renders: not checked (no dataset folder); {_count(n_ev, 'clip')} evaluated")
    else:
        lines.append(f"local renders in {report.data_dir}: {n_ev} of {_count(n_sel, 'clip')}; "
                     f"{len(report.no_local_render)} without a local render (not evaluated)")
    subset = "" if report.complete else f" (a subset; all {n_sel} clips: {report.selected_signature[:16]})"
    lines.append(f"clip set signature {report.signature[:16]} over {_count(n_ev, 'clip')}{subset}")
    lines.append(f"failure: {failure_rule_text(report.thresholds)}")
    for m in report.methods:
        problems = report.match_problems(m.name)
        extra = "".join(f", {_count(n, noun)} {what}" for n, noun, what in (
            (len(problems["no_match"]), "clip", "matching no frame"),
            (len(problems["few_matched"]), "clip", "with under half of the frames matched"),
            (len(m.not_evaluated), "prediction", "not evaluated")) if n)
        lines.append(f"  {m.name}: {_count(m.n_predictions, 'prediction file')}; {len(m.no_prediction)} of the "
                     f"evaluated clips without a prediction, {len(m.unreadable)} unreadable{extra}")
    return "\n".join(lines)


def failure_rule_text(t) -> str:
    """The failure rule of :class:`~orbit_dataset.evaluation.scoring.FailureThresholds` ``t`` in words,
    e.g. ``"no estimate, or ATE > 0.4 or RPE-R > 0.4"``."""
    always = "no estimate" + (f", fewer than {_count(t.min_estimated, 'estimated frame')}"
                              if t.min_estimated is not None else "")
    tests = [f"{name} > {v:g}" for name, v in (("ATE", t.ate), ("RPE-R", t.rpe_r), ("RPE-T", t.rpe_t))
             if v is not None]
    if not tests:
        return f"{always} or a constant estimate only (no ATE / RPE-R / RPE-T threshold)"
    if len(tests) > 1 and t.rule == "all":
        return f"{always}, or all of {' and '.join(tests)}"
    return f"{always}, or {' or '.join(tests)}"


#: The likely cause of clips that matched no frame, or few of them.
TIME_HINT = ("the timestamps are likely in another unit (frame indices, Unix time) or offset: TUM files need the "
             "clip time i / fps in seconds, frame 0 at 0.0")


def format_warnings(report, method: str | None = None) -> list[str]:
    """What ``orbit eval`` warns about, one line each (without ``"warning: "``), for ``method`` or
    every method: unreadable predictions, and clips whose timestamps matched no frame or fewer than
    half of the frames (:meth:`~orbit_dataset.evaluation.report.EvalReport.match_problems`), with the cause."""
    tol = f"{report.max_diff:g} s" if report.max_diff is not None else "min(0.01 s, 0.49 / fps)"
    out = []
    for m in report.methods:
        if method is not None and m.name != method:
            continue
        out += [f"{m.name}: clip {c}: unreadable prediction ({why})" for c, why in m.unreadable.items()]
        problems = report.match_problems(m.name)
        none, few = problems["no_match"], problems["few_matched"]
        if none:
            out.append(f"{m.name}: {_listed(list(none), 'clip')} matched no frame within --max-diff {tol}, so "
                       f"{'they count' if len(none) > 1 else 'it counts'} as failed without an estimate; "
                       f"{TIME_HINT} (first: {next(iter(none.values()))})")
        if few:
            counts = [f"{c}: {v['n_estimated']} of {v['n_frames']}" for c, v in few.items()]
            out.append(f"{m.name}: {_listed(counts, 'clip')} matched fewer than half of the frames within "
                       f"--max-diff {tol}; the other frames were filled with copies of the last estimate. "
                       f"Unless the method really dropped them, {TIME_HINT}")
    return out


def _listed(labels: Sequence[str], noun: str, limit: int = 5) -> str:
    """``"3 clips (c0, c1, c2)"``, the labels cut after ``limit``."""
    more = f", and {len(labels) - limit} more" if len(labels) > limit else ""
    return f"{_count(len(labels), noun)} ({', '.join(labels[:limit])}{more})"


def format_table1(report) -> str:
    """Table 1 (paper): one row per method."""
    rows = [(r.method, r.n_clips, r.n_with_estimate, _num(r.ate_median), _pm(r.ate_mean, r.ate_std),
             _pm(r.rpe_r_mean, r.rpe_r_std), _pm(r.rpe_t_mean, r.rpe_t_std), f"{r.failure_rate:.2f}")
            for r in report.table1]
    return render_table(["method", "clips", "w/ est", "ATE med (m)", "ATE (m)", "RPE-R", "RPE-T", "fail %"], rows)


def _ordered(groups: Sequence[str], order: Sequence[str]) -> list[str]:
    return [g for g in order if g in groups] + [g for g in groups if g not in order]


def format_group_table(table: GroupTable, metrics: Sequence[tuple[str, str]], group_title: str,
                       order: Sequence[str] = (), highlight: Highlight | None = None) -> str:
    """Rows = groups (in ``order``, then the rest), columns = method x ``metrics``
    (``(attribute, label)`` pairs), easiest ``*`` / hardest ``!`` per method and metric."""
    if len(metrics) > 1:  # two header lines: method names over their metric columns
        header = [group_title, "clips"] + [m if j == 0 else "" for m in table.methods for j in range(len(metrics))]
        header2 = ["", ""] + [label for _ in table.methods for _, label in metrics]
    else:
        header, header2 = [group_title, "clips"] + [f"{m} {metrics[0][1]}" for m in table.methods], None
    rows = []
    for g in _ordered(table.groups, order):
        n = max((table.cells[m][g].n_clips for m in table.methods if g in table.cells[m]), default=0)
        row = [g, str(n)]
        for m in table.methods:
            cell = table.cells[m].get(g)
            for attr, _ in metrics:
                v = None if cell is None else getattr(cell, attr)
                kind = ("easiest" if table.easiest[m].get(attr) == g else
                        "hardest" if table.hardest[m].get(attr) == g else None) if v is not None else None
                row.append((_num(v) + (MARKS[kind] if kind else " "), kind))
        rows.append(row)
    return render_table(header, rows, highlight, header2)


def format_report(report, highlight: Highlight | None = None, tag_order: Sequence[str] = ()) -> str:
    """Header, Table 1, Table 2 and the rotation-pattern table, as printed by ``orbit eval``."""

    order = tuple(tag_order) or ("speed", "crowd", "ego", "fluid", "light", "texture")
    parts = [format_header(report), "",
             "Table 1: methods (ATE and RPE-T in metres; RPE-R sqrt of mean radians; mean ± std over clips with an estimate)",
             format_table1(report), "",
             "Table 2: median ATE (m) and mean RPE-R per challenge (* easiest, ! hardest per method and metric)",
             format_group_table(report.table2, [("ate_median", "ATE"), ("rpe_r_mean", "RPE-R")], "challenge",
                                order, highlight)]
    untagged = sum(1 for i in report.clip_info.values() if not i["tags"])
    if untagged:
        parts.append(f"({_count(untagged, 'clip')} without a challenge tag: in Table 1 only)")
    parts += ["",
             "Rotation patterns: mean RPE-R (* easiest, ! hardest per method)",
             format_group_table(report.rotation, [("rpe_r_mean", "RPE-R")], "pattern", MODES, highlight)]
    return "\n".join(parts)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


__all__ = ["MARKS", "TIME_HINT", "failure_rule_text", "format_group_table", "format_header", "format_report",
           "format_table1", "format_warnings", "render_table"]
