"""The clip gallery of a built dataset folder: ``gallery/index.html``, linked from the dataset card.

Written by every ``orbit build`` (:func:`write_gallery`, after the rows and the card). Per built
clip of every release in the folder: a poster frame (the middle frame) and a short preview strip
(:data:`PREVIEW_FRAMES` frames spread over the clip), its id, split, tags, rotation mode, HFOV,
format (frame format, width x height, fps, frames) and its source's licence and attribution.
Cards filter by challenge tag (plain JavaScript, the page helpers of
:mod:`orbit_dataset.evaluation.html`); the page is self-contained (relative links only).

The gallery is a view, not data: it is not part of the verified clip bytes (``orbit verify``
checks the videos and rows the manifest records, never ``gallery/``), ``load_dataset`` reads only
the parquet files the card's YAML names, and a clip whose frames cannot be decoded keeps its card
without images. Images are decoded again only for clips whose video changed (their
``video_sha256`` is kept in ``gallery/.index.json``).
"""

from __future__ import annotations

import json
from pathlib import Path

from orbit_dataset.dataset.layout import Manifest, stored_releases_dir
from orbit_dataset.errors import OrbitError
from orbit_dataset.evaluation.html import clip_frames, esc, frame_strip, page, strip_indices, tag_filter
from orbit_dataset.files import atomic_write_text
from orbit_dataset.media.images import write_image
from orbit_dataset.release.io import load_release

GALLERY_DIR, INDEX_NAME, IMAGE_DIR, STATE_NAME = "gallery", "index.html", "images", ".index.json"
#: Frames in a clip's preview strip; poster and strip heights (px).
PREVIEW_FRAMES, POSTER_HEIGHT, STRIP_HEIGHT = 5, 180, 48


def _images(root: Path, name: str, clip, entry, state: dict) -> dict:
    """``{"poster", "strip"}`` paths relative to ``gallery/`` for one clip, decoding only when its
    video changed; ``{"error": ...}`` when its frames cannot be decoded."""
    key = f"{name}/{clip.id}"
    rel = {"poster": f"{IMAGE_DIR}/{name}/{clip.id}_poster.jpg", "strip": f"{IMAGE_DIR}/{name}/{clip.id}_strip.jpg"}
    gallery = root / GALLERY_DIR
    if state.get(key) == entry.video_sha256 and all((gallery / p).is_file() for p in rel.values()):
        return rel
    idx = strip_indices(clip.n_frames, PREVIEW_FRAMES)
    mid = clip.n_frames // 2
    try:
        frames = clip_frames(root, name, clip.id, sorted({*idx.tolist(), mid}), clip.fps)
    except (OrbitError, OSError, ValueError) as exc:
        state.pop(key, None)
        return {"error": str(exc)}
    order = sorted({*idx.tolist(), mid})
    poster = frames[order.index(mid)]
    write_image(gallery / rel["poster"], frame_strip(poster[None], POSTER_HEIGHT), jpeg_quality=85)
    write_image(gallery / rel["strip"], frame_strip(frames[[order.index(i) for i in idx]], STRIP_HEIGHT),
                jpeg_quality=80)
    state[key] = entry.video_sha256
    return rel


def _card(name: str, clip, source, images: dict) -> str:
    tags = " ".join(f'<span class="tag">{esc(t)}</span>' for t in clip.tags) or '<span class="none">no tag</span>'
    if "error" in images:
        pics = f'<p class="none">no frames: {esc(images["error"])}</p>'
    else:
        pics = (f'<img src="{esc(images["poster"])}" alt="poster frame of {esc(clip.id)}">'
                f'<img src="{esc(images["strip"])}" alt="preview of {esc(clip.id)}">')
    facts = [("split", clip.split), ("rotation", f"{clip.mode} ({clip.noise} noise)"),
             ("HFOV", f"{clip.hfov_deg:.1f}°"),
             ("format", f"{clip.frame_format}, {clip.width}x{clip.height}, {clip.fps:g} fps, {clip.n_frames} frames"),
             ("source", source.id), ("licence", source.license), ("attribution", source.attribution)]
    rows = "".join(f"<tr><th>{esc(k)}</th><td class=\"text\">{esc(v)}</td></tr>" for k, v in facts)
    return (f'<tr data-clip="{esc(clip.id)}" data-tags="{esc(" ".join(clip.tags))}"><td class="text">'
            f'<div class="card"><b>{esc(name)} / {esc(clip.id)}</b>{pics}<p>{tags}</p>'
            f'<table>{rows}</table></div></td></tr>')


def write_gallery(root) -> Path:
    """(Re)write ``root/gallery/index.html`` (and its images) for every clip the folder's manifest
    records, of every release built there (their stored copies); returns the page's path."""
    root = Path(root)
    manifest = Manifest.load(root)
    gallery = root / GALLERY_DIR
    try:
        state = json.loads((gallery / STATE_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        state = {}
    cards, tags, count = [], set(), 0
    for name, cfg in sorted(manifest.configs.items()):
        folder = stored_releases_dir(root) / name
        if not cfg.clips or not folder.is_dir():
            continue
        release = load_release(folder)
        ids = {c.id for c in release.clips}
        for cid in sorted(c for c in cfg.clips if c in ids):
            clip = release.clip(cid)
            tags.update(clip.tags)
            cards.append(_card(name, clip, release.sources[clip.source_id],
                               _images(root, name, clip, cfg.clips[cid], state)))
            count += 1
    body = (f"<h1>Clip gallery: {esc(root.resolve().name)}</h1>"
            f'<p class="meta">{count} clips built by <code>orbit build</code>; the middle frame and {PREVIEW_FRAMES} '
            f'frames across each clip. A view of the folder, not part of the dataset: <a href="../README.md">'
            f"the dataset card</a>.</p>{tag_filter('gallery', sorted(tags))}"
            f'<table id="gallery" class="filterable grid"><tbody>{"".join(cards)}</tbody></table>')
    _write_if_changed(gallery / STATE_NAME, json.dumps(state, indent=1, sort_keys=True))
    return _write_if_changed(gallery / INDEX_NAME, page(f"Clip gallery: {root.resolve().name}", body))


def _write_if_changed(path: Path, text: str) -> Path:
    """Write ``text`` atomically unless ``path`` already holds it (a resumed build rewrites nothing)."""
    try:
        if path.read_text(encoding="utf-8") == text:
            return path
    except (OSError, ValueError):
        pass
    return atomic_write_text(path, text)


__all__ = ["GALLERY_DIR", "INDEX_NAME", "PREVIEW_FRAMES", "write_gallery"]
