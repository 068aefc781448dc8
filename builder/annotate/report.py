"""Stage 8 of :mod:`orbit_builder.annotate`: ``report.json``, ``summary.txt``, the plots and ``report.html``.

Every number can be recomputed from the saved files: ``mean_reprojection_px`` of a segment is
:func:`orbit_dataset.sfm.mean_reprojection_error` of its model folder; ``registered_fraction`` is
(frames posed by the mapper in the model + frames registered in ``registered.json``) / frames in
the range; ``keyframe_registered_fraction`` is the model's registered frames / keyframes.
Plots (matplotlib, optional): ``top_view.png`` (x-z of every segment), ``reprojection.png``
(per-keyframe mean reprojection error), ``scale.png`` (per-frame scale estimates with mu +- sigma).
``report.html`` (:func:`write_html`): the summary, segments and cross-validation tables (exact values in
``data-value``), the plots, and thumbnails of the faces and crops of three frames with the feature mask
drawn over them in red (in ``report-images/``).
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np

from orbit_builder.annotate.faces import CutFrames
from orbit_builder.annotate.rig import keyframe_names
from orbit_dataset.evaluation.html import esc, img, number_cell, page, table, tag_filter, text_cell
from orbit_builder.annotate.results import AnnotationRun, SegmentResult
from orbit_dataset.files import atomic_write_bytes, atomic_write_text
from orbit_dataset.media.images import read_image, write_image
from orbit_dataset.sfm.specs import import_pycolmap


def _clean(x):
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, Path):
        return str(x)
    return x


def dumps(obj) -> str:
    return json.dumps(_clean(obj), indent=2, sort_keys=False) + "\n"


def per_frame_reprojection(model) -> dict:
    """frame file name -> mean over its faces of the per-image mean reprojection error (px)."""
    acc: dict = {}
    for image, err in model.reprojection_error_per_image.items():
        if math.isfinite(err):
            acc.setdefault(image.split("/", 1)[-1], []).append(err)
    return {k: float(np.mean(v)) for k, v in sorted(acc.items())}


def registration_record(cut: CutFrames, segs) -> dict:
    """How every frame of every segment got its pose (``registered.json``)."""
    return {"segments": [{"index": s.index, "frames": [
        {"name": cut.names[i], "time_s": float(cut.times[i]), "how": h, "inliers": s.inliers.get(int(i))}
        for i, h in zip(s.frames, s.how)]} for s in segs]}


def colmap_versions() -> dict:
    """``pycolmap_version`` and ``colmap_version`` of the pycolmap in use."""
    pycolmap = import_pycolmap()
    return {"pycolmap_version": pycolmap.__version__, "colmap_version": getattr(pycolmap, "COLMAP_version", None)}


def segment_entry(r: SegmentResult, cut: CutFrames) -> dict:
    """A segment of ``report.json`` (``segments[i]``)."""
    s = r.segment
    return {
        "index": s.index, "tum": r.tum, "model_dir": str(Path("sfm") / "models" / s.model.path.name),
        "start_s": r.start_s, "end_s": r.end_s, "n_frames": r.n_frames,
        "n_keyframes_in_model": len(s.model.world_from_rig), "n_registered": sum(h == "registered" for h in s.how),
        "registration": {"tracked": sum(h == "registered" for h in s.how) - len(s.sift_registered),
                         "sift_matched": len(s.sift_registered),
                         "sift_matched_frames": [cut.names[i] for i in s.sift_registered]},
        "n_interpolated": len(s.interpolated_frames), "estimated_fraction": s.estimated_fraction,
        "interpolated_frames": [{"index": i, "name": cut.names[i], "time_s": float(cut.times[i])}
                                for i in s.interpolated_frames],
        "num_points3D": s.model.num_points3D, "mean_reprojection_px": s.model.mean_reprojection_error,
        "per_frame_reprojection_px": per_frame_reprojection(s.model),
        "gravity": _gravity(r.gravity), "scale": r.scale,
        "aligned_from_model": r.aligned_from_model, "baseline_ratio": r.baseline_ratio,
        "cross_validation": r.cross_validation.faces,
        "failed_faces": r.failed_faces,
    }


def build_report(run: AnnotationRun) -> dict:
    """``report.json`` of an annotation, from its typed stage results."""
    cut, result, cfg = run.cut, run.sfm.result, run.config
    n = len(cut.names)
    keyframes = run.keyframes
    seg_entries = [segment_entry(r, cut) for r in run.segments]
    best = seg_entries[0]
    in_models = len(set().union(*(m.world_from_rig for m in result.models)))  # a frame may be in two models
    timings = run.timings
    return _clean({
        "video": str(run.video), "range": {"start_s": float(cut.times[0]), "end_s": float(cut.times[-1]),
                                            "frames": n, "requested": {"start": cfg.start, "end": cfg.end}},
        "source_size": list(cut.source_size), "projection": run.projection, "stride": cfg.stride,
        "n_keyframes": len(keyframes),
        "registered_fraction": run.registered_fraction, "keyframe_registered_fraction": in_models / len(keyframes),
        "mean_reprojection_px": best["mean_reprojection_px"], "trajectory": "trajectory.tum",
        "segments": seg_entries, "scale": best["scale"], "gravity": best["gravity"],
        "cross_validation": best["cross_validation"], "failed_faces": best["failed_faces"],
        "interpolated_frames": best["interpolated_frames"], "refusal_checks": run.refusal_checks,
        **colmap_versions(),
        "options": {"arguments": run.arguments(), "sfm": result.options, "faces": {
            "names": [f.name for f in cut.faces], "hfov_deg": cut.faces[0].hfov_deg, "size": cut.face_size},
            "crops": {"names": [c.name for c in cut.crops], "yaw_deg": [c.yaw_deg for c in cut.crops],
                      "hfov_deg": cut.crops[0].hfov_deg, "size": cut.crop_size}},
        "timings_s": timings, "seconds_per_frame": {k: v / n for k, v in timings.items()},
        "conventions": "world_from_rig 4x4, OpenCV axes (x right, y down, z forward), -y up; times on the source "
                       "timeline (s); metres when scale.method != 'none' (else SfM units)",
    })


def _gravity(g: dict) -> dict:
    trust = ("ground plane of the point cloud: up is its normal; trusted to about bootstrap_deg degrees "
             "(spread of the normal over resampled inliers)" if g["method"] == "ground-plane" else
             "no ground plane found: up is the mean of the rig's up axes, trusted only as far as the camera was "
             "held level")
    return {**{k: v for k, v in g.items() if k != "point"}, "plane_point": g["point"], "trust": trust}


def _failed(seg: dict) -> str:
    """The summary's "failed faces" of a segment: "not run" when cross-validation was skipped."""
    if not seg.get("cross_validation"):
        return "not run"
    return ", ".join(seg["failed_faces"]) or "none"


def summary_text(rep: dict) -> str:
    lines = [f"orbit annotate: {rep['video']}",
             f"  range {rep['range']['start_s']:.3f}-{rep['range']['end_s']:.3f} s, {rep['range']['frames']} frames, "
             f"{rep['n_keyframes']} keyframes (stride {rep['stride']})",
             f"  registered fraction {rep['registered_fraction']:.3f} (keyframes in models "
             f"{rep['keyframe_registered_fraction']:.3f}), mean reprojection {rep['mean_reprojection_px']:.3f} px",
             f"  segments: {len(rep['segments'])}"]
    for s in rep["segments"]:
        reg = s.get("registration") or {}
        lines.append(f"    {s['index']:02d}: {s['start_s']:.3f}-{s['end_s']:.3f} s, {s['n_frames']} frames "
                     f"({reg.get('tracked', 0)} tracked, {reg.get('sift_matched', 0)} SIFT-registered, "
                     f"{s['n_interpolated']} interpolated), {s['num_points3D']} points, "
                     f"{s['mean_reprojection_px']:.3f} px, failed faces {_failed(s)}")
    args = rep["options"]["arguments"]
    sift = "2x-upsampled faces" if args.get("sift_first_octave") == -1 else "the faces' own resolution"
    retry = args.get("upsample_retry")
    lines.append(f"  SIFT on {sift}" + (f" (retried: {retry['reason']})" if retry else ""))
    sc, g = rep["scale"], rep["gravity"]
    lines.append(f"  scale: {sc['method']} value {sc.get('value')} accepted {sc.get('accepted')} "
                 f"(mu {sc.get('mu')}, sigma {sc.get('sigma')})")
    lines.append(f"  gravity: {g['method']}, {g['inliers']} plane inliers, bootstrap {g.get('bootstrap_deg')} deg")
    for face, e in rep["cross_validation"].items():
        lines.append(f"  cross-validation {face}: {'passed' if e.get('passed') else 'FAILED'} "
                     f"ATE {e.get('ate')} (< {(e.get('thresholds') or {}).get('ate')}), RPE-r {e.get('rpe_r')}, "
                     f"RPE*-t {e.get('rpe_t')}" + (f" [{e['error']}]" if e.get("error") else ""))
    return "\n".join(lines) + "\n"


def write_report(out: Path, rep: dict, cut: CutFrames, segs) -> None:
    atomic_write_text(out / "report.json", dumps(rep))
    atomic_write_text(out / "summary.txt", summary_text(rep))
    write_plots(out, rep, segs)
    write_html(out, json.loads(dumps(rep)), cut)


# --------------------------------------------------------------------------- report.html

HTML_NAME, HTML_DIR = "report.html", "report-images"
#: Frames of the face thumbnails (first, middle, last of the range) and their side (px).
THUMB_FRAMES, THUMB_PX = 3, 128


def face_thumbnail(image: np.ndarray, mask: np.ndarray | None, size: int = THUMB_PX) -> np.ndarray:
    """A face image (H, W) grey or (H, W, 3) RGB as an RGB thumbnail of ``size`` px, the feature mask's
    black pixels (no feature taken) tinted red over it."""
    import cv2  # lazy: as the faces

    rgb = np.repeat(image[..., None], 3, axis=2) if image.ndim == 2 else image
    rgb = cv2.resize(rgb, (size, size), interpolation=cv2.INTER_AREA).astype(np.float32)
    if mask is not None:
        off = cv2.resize(mask, (size, size), interpolation=cv2.INTER_NEAREST) < 128
        rgb[off] = 0.45 * rgb[off] + 0.55 * np.array([255.0, 0.0, 0.0])
    return np.round(rgb).astype(np.uint8)


def _face_images(out: Path, cut: CutFrames) -> list:
    """(frame name, face name, relative path) of the thumbnails written to ``report-images/``."""
    # frames with every view (crops are cut on keyframes only)
    names = [n for n in cut.names if all((Path(cut.crop_dir) / c.name / n).is_file() for c in cut.crops)] or cut.names
    picks = sorted({names[i] for i in np.linspace(0, len(names) - 1, THUMB_FRAMES).round().astype(int)})
    written = []
    for name in picks:
        for kind, view, folder, masks in [("face", f, cut.image_dir, cut.face_masks) for f in cut.faces] + \
                                         [("crop", c, cut.crop_dir, cut.crop_masks) for c in cut.crops]:
            path = Path(folder) / view.name / name
            if not path.is_file():
                continue
            mask = read_image(masks[view.name], grey=True) if masks.get(view.name) else None
            rel = f"{HTML_DIR}/{Path(name).stem}_{kind}_{view.name}.jpg"
            write_image(out / rel, face_thumbnail(read_image(path), mask), jpeg_quality=85)
            written.append((name, f"{kind} {view.name}", rel))
    return written


def render_html(rep: dict, faces: list, plots: list) -> str:
    """report.html of an annotation report ``rep`` (the dict report.json holds): the summary, the
    segments and cross-validation tables (each number with its exact value in ``data-value`` and its
    place in report.json in ``data-json``), the plots and the face thumbnails with the masks drawn."""
    seg_cols = ["n_frames", "n_keyframes_in_model", "n_registered", "n_interpolated", "estimated_fraction",
                "num_points3D", "mean_reprojection_px"]
    seg_rows = [f'<tr data-segment="{s["index"]}">{text_cell("%02d" % s["index"], cls="name")}'
                + "".join(number_cell(s[k], ["segments", i, k]) for k in seg_cols) + "</tr>"
                for i, s in enumerate(rep["segments"])]
    cv_rows = []
    for i, s in enumerate(rep["segments"]):
        for face, e in (s.get("cross_validation") or {}).items():
            cells = [number_cell(e.get(k), ["segments", i, "cross_validation", face, k])
                     for k in ("ate", "rpe_r", "rpe_t", "tau", "n_frames")]
            lim = e.get("thresholds") or {}
            cells.append(number_cell(lim.get("ate"), ["segments", i, "cross_validation", face, "thresholds", "ate"])
                         if "ate" in lim else text_cell("-", cls="none"))
            verdict = "passed" if e.get("passed") else "FAILED" + (f" ({e['error']})" if e.get("error") else "")
            cv_rows.append(f'<tr data-face="{esc(face)}" data-tags="{"passed" if e.get("passed") else "failed"}">'
                           f'{text_cell(face, cls="name")}{text_cell("%02d" % s["index"])}{"".join(cells)}'
                           f'{text_cell(verdict, cls="text " + ("ok" if e.get("passed") else "failed"))}</tr>')
    head = [number_cell(rep[k], [k]) for k in ("registered_fraction", "keyframe_registered_fraction",
                                                 "mean_reprojection_px", "n_keyframes", "stride")]
    parts = [f"<h1>orbit annotate: {esc(Path(str(rep['video'])).name)}</h1>",
             f'<p class="meta">{esc(rep["video"])}; range {rep["range"]["start_s"]:.3f}-{rep["range"]["end_s"]:.3f} s, '
             f'{rep["range"]["frames"]} frames; scale {esc(rep["scale"].get("method"))}, gravity '
             f'{esc(rep["gravity"].get("method"))}; exact values in <a href="report.json">report.json</a></p>',
             "<h2>Summary</h2>", table("summary", ["registered fraction", "keyframes in models", "mean reprojection "
                                                   "(px)", "keyframes", "stride"],
                                       [f"<tr>{''.join(head)}</tr>"]),
             f"<pre>{esc(summary_text(rep))}</pre>",
             "<h2>Segments</h2>", table("segments", ["segment", "frames", "keyframes in model", "registered",
                                                     "interpolated", "estimated fraction", "points",
                                                     "reprojection (px)"], seg_rows),
             "<h2>Cross-validation crops</h2>",
             tag_filter("crops", ["passed", "failed"], "verdict") if cv_rows else "",
             table("crops", ["crop", "segment", "ATE", "RPE-r", "RPE*-t", "tau", "frames", "ATE limit", "verdict"],
                   cv_rows, filterable=True) if cv_rows else "<p>not run</p>"]
    titles = {"top_view.png": "Trajectory, top view", "reprojection.png": "Reprojection error per keyframe",
              "scale.png": "Per-frame scale"}
    for name in plots:
        parts.append(f'<h2>{esc(titles.get(name, name))}</h2><p><img class="figure" src="{esc(name)}" '
                     f'alt="{esc(name)}"></p>')
    if faces:
        parts.append('<h2>Faces and crops</h2><p class="meta">red: the feature mask (no feature is taken there)</p>'
                     '<div class="cards">')
        for name, view, rel in faces:
            parts.append(f'<div class="card" style="width:140px">{img(rel, f"{view} {name}", "")}'
                         f'{esc(view)} {esc(name)}</div>')
        parts.append("</div>")
    return page(f"orbit annotate: {Path(str(rep['video'])).name}", "\n".join(parts))


def write_html(out: Path, rep: dict, cut: CutFrames) -> Path:
    """Write ``report.html`` (and the face thumbnails in ``report-images/``) into ``out``."""
    faces = _face_images(out, cut)
    plots = [n for n in ("top_view.png", "reprojection.png", "scale.png") if (out / n).is_file()]
    return atomic_write_text(out / HTML_NAME, render_html(rep, faces, plots))


def write_plots(out: Path, rep: dict, segs) -> None:
    try:
        import matplotlib  # lazy: heavy optional dependency

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt  # lazy: heavy optional dependency
    except ImportError:
        return


    def save(fig, name):
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=90)
        plt.close(fig)
        atomic_write_bytes(out / name, buf.getvalue())

    fig, ax = plt.subplots(figsize=(5, 5))
    for s in segs:
        c = s.world_from_rig[:, :3, 3]
        ax.plot(c[:, 0], c[:, 2], "-", label=f"segment {s.index}")
        interp = np.array([h == "interpolated" for h in s.how])
        if interp.any():
            ax.plot(c[interp, 0], c[interp, 2], "rx", label="interpolated")
    ax.set_xlabel("x"), ax.set_ylabel("z"), ax.set_aspect("equal", adjustable="datalim"), ax.legend()
    ax.set_title("trajectory, top view (x-z)")
    save(fig, "top_view.png")
    fig, ax = plt.subplots(figsize=(6, 3))
    for s in rep["segments"]:
        v = s["per_frame_reprojection_px"]
        ax.plot(range(len(v)), list(v.values()), ".-", label=f"segment {s['index']}")
    ax.set_xlabel("keyframe"), ax.set_ylabel("mean reprojection error (px)"), ax.legend()
    save(fig, "reprojection.png")
    fig, ax = plt.subplots(figsize=(6, 3))
    sc = rep["scale"]
    vals = [v for v in (sc.get("per_frame") or {}).values() if v is not None]
    if vals:
        ax.plot(vals, ".")
        ax.axhline(sc["mu"], color="k")
        ax.axhspan(sc["mu"] - sc["sigma"], sc["mu"] + sc["sigma"], alpha=0.2)
    ax.set_title(f"per-frame scale ({sc['method']})"), ax.set_xlabel("frame"), ax.set_ylabel("S(f)")
    save(fig, "scale.png")
