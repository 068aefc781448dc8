"""Rerun recordings (``.rrd``) of the scenes of :mod:`orbit_dataset.viewer.scene` and
:mod:`orbit_dataset.viewer.annotation`: what ``orbit show`` writes; open one with ``rerun FILE.rrd``.

rerun-sdk is optional (``pip install 'orbit-dataset[viewer]'``) and imported on first use
(:func:`require_rerun`). Entity paths of a clip recording (timelines ``frame`` (index) and
``time`` (seconds, ``i / fps``)):

* ``world``: view coordinates RIGHT_HAND_Y_DOWN (OpenCV axes, ``-y`` up);
* ``world/ground_truth/path``: the GT camera centres of every frame (a line strip);
* ``world/ground_truth/frustums/fNNNNNN``: a frustum every k frames (``ClipScene.frustums``):
  ``Transform3D`` = the GT ``world_from_camera`` of frame NNNNNN; its child ``image``: ``Pinhole``
  = K and the frame itself (JPEG), drawn in the frustum;
* ``world/camera``: the GT camera on the timeline (a ``Transform3D`` for **every** frame, its
  image at the frustum frames);
* ``world/predictions/NAME/path`` (labelled with the verdict), ``.../error`` (centres coloured
  by the per-frame error: green 0, red from the failure ATE threshold), ``.../unregistered``
  (frames the method gave no pose for, grey), ``.../camera`` (the aligned camera on the timeline);
* ``errors/NAME``: the per-frame error (m) on the timeline;
* ``summary``: a Markdown table: each method's verdict, ATE, RPE and status.

Rerun stores poses as float32.
"""

from __future__ import annotations

import sys
from pathlib import Path
from urllib.parse import quote

import cv2
import numpy as np

from orbit_dataset.errors import MissingDependencyError
from orbit_dataset.viewer.scene import ClipScene, error_colours

APP_ID = "orbit_show"
#: Texture width (px) of a frustum's frame.
TEXTURE_WIDTH = 192
GT_COLOUR = (255, 170, 0)  # orange: visible on a light and a dark background
UNREGISTERED_COLOUR = (128, 128, 128)


def require_rerun():
    """The ``rerun`` module, or :class:`MissingDependencyError` saying what to install."""
    try:
        import rerun  # lazy: optional viewer dependency
    except ImportError:
        raise MissingDependencyError("orbit show needs rerun-sdk, which is not installed; install it with "
                                     "pip install 'orbit-dataset[viewer]'") from None
    return rerun


def jpeg(frame: np.ndarray, width: int = TEXTURE_WIDTH) -> bytes:
    """uint8 (H, W, 3) RGB -> JPEG bytes, resized to ``width`` px wide (never enlarged)."""
    h, w = frame.shape[:2]
    if w > width:
        frame = cv2.resize(frame, (width, max(1, round(h * width / w))), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(frame, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 80])
    return buf.tobytes()


def _extent(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.ptp(points, axis=0))) if len(points) > 1 else 1.0


def layout(kind: str):
    """The default blueprint (the viewer's layout) of a ``"clip"`` or ``"annotation"`` recording: the
    3D world large; beside it the camera image and the error curves (clips), and the summary."""
    import rerun.blueprint as rrb  # lazy: optional viewer dependency

    side = [rrb.TextDocumentView(origin="summary", name="summary")]
    if kind == "clip":
        side = [rrb.Spatial2DView(origin="world/camera", name="camera"),
                rrb.TimeSeriesView(origin="errors", name="per-frame error (m)")] + side
    return rrb.Blueprint(rrb.Horizontal(rrb.Spatial3DView(origin="world", name="3D"), rrb.Vertical(*side),
                                        column_shares=[3, 2]),
                         rrb.TimePanel(timeline="frame", state="collapsed" if kind != "clip" else "expanded"),
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"))


def web_viewer_command(path, web_port: int = 9090, grpc_port: int = 9876) -> list[str]:
    """The command that serves ``path`` in rerun's web viewer on loopback only (``127.0.0.1``): HTTP on
    ``web_port``, the recording over gRPC on ``grpc_port``; open :func:`web_viewer_url`."""
    return [sys.executable, "-m", "rerun", "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web_port),
            "--port", str(grpc_port), "--hide-welcome-screen", str(path)]


def web_viewer_url(web_port: int = 9090, grpc_port: int = 9876) -> str:
    """The page of :func:`web_viewer_command`'s viewer, connected to its recording."""
    return f"http://127.0.0.1:{web_port}/?url={quote(f'rerun+http://127.0.0.1:{grpc_port}/relay', safe='')}"


def open_recording(path, recording_id: str, kind: str = "clip"):
    """A rerun ``RecordingStream`` saving to ``path`` (its folder is made) with :func:`layout`."""
    rr = require_rerun()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
    rec.set_log_time_enabled(False)  # the recording's timelines are its frames and clip times only
    rec.save(str(path), default_blueprint=layout(kind))
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Y_DOWN, static=True)
    return rr, rec


def close_recording(rec, path, tmp) -> Path:
    rec.flush()
    rec.disconnect()
    Path(tmp).replace(path)
    return Path(path)


def _timeline(rr, frames: np.ndarray, fps: float):
    return [rr.TimeColumn("frame", sequence=frames), rr.TimeColumn("time", duration=frames / fps)]


def _poses(rr, rec, entity: str, frames, fps, poses) -> None:
    rec.send_columns(entity, indexes=_timeline(rr, np.asarray(frames), fps),
                     columns=rr.Transform3D.columns(translation=poses[:, :3, 3], mat3x3=poses[:, :3, :3]))


def _summary(scene: ClipScene) -> str:
    lines = [f"# {scene.release} / {scene.clip_id}", "",
             f"{len(scene.timestamps)} frames at {scene.fps:g} fps, {scene.width}x{scene.height}, rotation "
             f"{scene.mode}, tags: {', '.join(scene.tags) or 'none'}; {len(scene.frustums)} frustums drawn "
             f"(every {int(scene.frustums[1] - scene.frustums[0]) if len(scene.frustums) > 1 else 1} frames)."]
    if scene.frames_missing:
        lines += ["", f"**No frames**: {scene.frames_missing}"]
    if scene.predictions:
        lines += ["", "| method | verdict | ATE (m) | RPE-T (m) | RPE-R | estimated / frames | scale | status |",
                  "|---|---|---|---|---|---|---|---|"]

    def num(v):
        return "-" if v is None else f"{v:.4f}"

    for t in scene.predictions:
        m = t.metrics
        status = t.status + (f": {t.cause}" if t.cause else "")
        lines.append(f"| {t.name} | {t.verdict()} | {num(m.ate)} | {num(m.rpe_t)} | {num(m.rpe_r)} | "
                     f"{m.n_estimated} / {m.n_frames} | {num(t.scale)} | {status} |")
    return "\n".join(lines) + "\n"


def write_clip_recording(scene: ClipScene, path) -> Path:
    """Write ``scene`` as a rerun recording to ``path`` (``.rrd``), atomically; returns it."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.partial")
    rr, rec = open_recording(tmp, f"{scene.release}/{scene.clip_id}")
    gt, n = scene.world_from_camera, len(scene.world_from_camera)
    centres = gt[:, :3, 3]
    plane = 0.04 * _extent(centres) if n > 1 else 0.1
    pinhole = rr.Pinhole(image_from_camera=scene.K, resolution=[scene.width, scene.height], image_plane_distance=plane)
    rec.log("world/ground_truth/path", rr.LineStrips3D([centres], colors=[GT_COLOUR], labels=["ground truth"]),
            static=True)
    _poses(rr, rec, "world/camera", np.arange(n), scene.fps, gt)
    rec.log("world/camera", pinhole, static=True)
    textures = {}
    if scene.frames is not None and len(scene.frustums):
        images = scene.frames(scene.frustums)
        textures = {int(i): jpeg(im) for i, im in zip(scene.frustums, images)}
    tex_pinhole = pinhole
    if textures:  # the textures are smaller than the clip: the same camera at their pixel size
        tw, th = cv2.imdecode(np.frombuffer(next(iter(textures.values())), np.uint8), cv2.IMREAD_COLOR).shape[1::-1]
        s = tw / scene.width
        K_tex = np.array(scene.K, dtype=np.float64)
        K_tex[:2, :2] *= s
        K_tex[:2, 2] = s * (K_tex[:2, 2] + 0.5) - 0.5  # pixel centres at integers (conventions)
        tex_pinhole = rr.Pinhole(image_from_camera=K_tex, resolution=[tw, th], image_plane_distance=plane)
    for i in scene.frustums:
        i = int(i)
        entity = f"world/ground_truth/frustums/f{i:06d}"
        rec.log(entity, rr.Transform3D(translation=gt[i, :3, 3], mat3x3=gt[i, :3, :3]), static=True)
        rec.log(f"{entity}/image", tex_pinhole if i in textures else pinhole, static=True)
        if i in textures:
            rec.log(f"{entity}/image", rr.EncodedImage(contents=textures[i], media_type="image/jpeg"), static=True)
            rec.set_time("frame", sequence=i)
            rec.set_time("time", duration=i / scene.fps)
            rec.log("world/camera", rr.EncodedImage(contents=textures[i], media_type="image/jpeg"))
    rec.reset_time()
    for t in scene.predictions:
        base = f"world/predictions/{t.name}"
        if t.poses is None:
            rec.log(base, rr.TextDocument(f"{t.name}: {t.verdict()}; {t.status}" + (f": {t.cause}" if t.cause else "")),
                    static=True)
            continue
        c = t.poses[:, :3, 3]
        colour = (220, 40, 40) if t.failed else (60, 140, 255)
        rec.log(f"{base}/path", rr.LineStrips3D([c], colors=[colour], labels=[f"{t.name}: {t.verdict()}"]),
                static=True)
        rec.log(f"{base}/error", rr.Points3D(c, colors=error_colours(t.errors, scene.error_limit),
                                             radii=0.004 * _extent(centres)), static=True)
        missing = ~t.estimated
        if missing.any():
            rec.log(f"{base}/unregistered", rr.Points3D(c[missing], colors=[UNREGISTERED_COLOUR],
                                                        radii=0.008 * _extent(centres),
                                                        labels=[f"frame {int(f)}: no pose" for f in t.frames[missing]],
                                                        show_labels=False),
                    static=True)
        _poses(rr, rec, f"{base}/camera", t.frames, scene.fps, t.poses)
        rec.log(f"{base}/camera", rr.Pinhole(image_from_camera=scene.K, resolution=[scene.width, scene.height],
                                             image_plane_distance=plane, color=colour), static=True)
        rec.send_columns(f"errors/{t.name}", indexes=_timeline(rr, t.frames, scene.fps),
                         columns=rr.Scalars.columns(scalars=t.errors))
    rec.log("summary", rr.TextDocument(_summary(scene), media_type=rr.MediaType.MARKDOWN), static=True)
    return close_recording(rec, path, tmp)




# --------------------------------------------------------------------------- annotation review

#: Colours of a rig frame by how it got its pose (:data:`orbit_dataset.viewer.annotation.HOWS`).
HOW_COLOURS = {"keyframe": (255, 255, 255), "registered": (60, 200, 90), "interpolated": (240, 60, 60)}


def _annotation_summary(scene) -> str:
    rep = scene.report
    lines = [f"# Annotation review: {scene.folder.name}", "", f"video `{rep.get('video')}`, "
             f"{rep['range']['frames']} frames, {rep['n_keyframes']} keyframes (stride {rep['stride']}); registered "
             f"fraction {rep['registered_fraction']:.3f}; mean reprojection {rep['mean_reprojection_px']:.3f} px.",
             f"Scale: {rep['scale'].get('method')} (accepted {rep['scale'].get('accepted')}); gravity: "
             f"{rep['gravity'].get('method')}, {rep['gravity'].get('inliers')} plane inliers.", "",
             "| segment | frames | keyframes | registered | interpolated | points |", "|---|---|---|---|---|---|"]
    for seg, s in zip(scene.segments, rep["segments"]):
        lines.append(f"| {seg.index:02d} | {len(seg.how)} | {seg.how.count('keyframe')} | "
                     f"{seg.how.count('registered')} | {seg.how.count('interpolated')} | {s.get('num_points3D')} |")
    lines += ["", "| crop | segment | verdict | ATE | RPE-r | RPE*-t | note |", "|---|---|---|---|---|---|---|"]
    for c in scene.crops:
        e = c.entry
        lines.append(f"| {c.name} | {c.segment:02d} | {c.verdict()} | {e.get('ate')} | {e.get('rpe_r')} | "
                     f"{e.get('rpe_t')} | {c.note or ''} |")
    lines += [f"*{n}*" for n in scene.notes]
    return "\n".join(lines) + "\n"


def write_annotation_recording(scene, path) -> Path:
    """Write an :class:`~orbit_dataset.viewer.annotation.AnnotationScene` as a rerun recording.

    Entities: ``world/segments/NN/path`` (rig centres), ``.../frames`` (one point per frame,
    coloured by how it got its pose, :data:`HOW_COLOURS`, labelled), ``.../rig`` (the rig pose on
    the ``frame`` timeline), ``world/points`` (sparse points, their colours), ``world/ground``
    (the ground plane: a grid through the plane point, normal to up), ``world/up`` (the up axis),
    ``world/crops/NN/NAME/{ground_truth,aligned}`` (the crop camera's path and the aligned crop
    model, labelled with the verdict), ``summary`` (Markdown)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.partial")
    rr, rec = open_recording(tmp, f"annotation/{scene.folder.name}", "annotation")
    all_c = np.concatenate([s.world_from_rig[:, :3, 3] for s in scene.segments])
    size = _extent(all_c)
    for seg in scene.segments:
        base = f"world/segments/{seg.index:02d}"
        c = seg.world_from_rig[:, :3, 3]
        rec.log(f"{base}/path", rr.LineStrips3D([c], labels=[f"segment {seg.index:02d}"]), static=True)
        rec.log(f"{base}/frames", rr.Points3D(c, colors=[HOW_COLOURS.get(h, (128, 128, 128)) for h in seg.how],
                                              radii=0.01 * size,
                                              labels=[f"{n or i}: {h}" for i, (n, h) in enumerate(zip(seg.names,
                                                                                                     seg.how))],
                                              show_labels=False),
                static=True)
        _poses(rr, rec, f"{base}/rig", np.arange(len(c)), 1.0, seg.world_from_rig)
        rec.log(f"{base}/rig", rr.TransformAxes3D(axis_length=0.1 * size), static=True)
    if len(scene.points):
        rec.log("world/points", rr.Points3D(scene.points, colors=scene.point_colours, radii=0.003 * size), static=True)
    centre = scene.plane_point if scene.plane_point is not None else all_c.mean(axis=0)
    a = np.cross(scene.up, [1.0, 0, 0] if abs(scene.up[0]) < 0.9 else [0, 0, 1.0])
    a /= np.linalg.norm(a)
    b = np.cross(scene.up, a)
    ticks = np.linspace(-1, 1, 9) * size
    grid = [[centre + t * a - size * b, centre + t * a + size * b] for t in ticks]
    grid += [[centre + t * b - size * a, centre + t * b + size * a] for t in ticks]
    rec.log("world/ground", rr.LineStrips3D(grid, colors=[(150, 120, 60)], labels=["ground plane"]), static=True)
    rec.log("world/up", rr.Arrows3D(origins=[centre], vectors=[scene.up * 0.5 * size], colors=[(60, 120, 255)],
                                    labels=["up (-y)"]), static=True)
    for c in scene.crops:
        base = f"world/crops/{c.segment:02d}/{c.name}"
        if c.aligned is None:
            rec.log(base, rr.TextDocument(f"{c.name}: {c.verdict()}; {c.note}"), static=True)
            continue
        colour = (60, 140, 255) if c.passed else (220, 40, 40)
        rec.log(f"{base}/ground_truth", rr.LineStrips3D([c.gt[:, :3, 3]], colors=[(200, 200, 200)]), static=True)
        rec.log(f"{base}/aligned", rr.LineStrips3D([c.aligned[:, :3, 3]], colors=[colour],
                                                    labels=[f"{c.name}: {c.verdict()}"]), static=True)
    rec.log("summary", rr.TextDocument(_annotation_summary(scene), media_type=rr.MediaType.MARKDOWN), static=True)
    return close_recording(rec, path, tmp)


__all__ = ["APP_ID", "HOW_COLOURS", "TEXTURE_WIDTH", "close_recording", "jpeg", "layout", "open_recording",
           "require_rerun", "web_viewer_command", "web_viewer_url", "write_annotation_recording",
           "write_clip_recording"]
