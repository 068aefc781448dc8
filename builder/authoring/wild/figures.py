"""The pictures of ``wild`` in the docs: per clip, a frame of the built clip beside its ground-truth top view.

    python -m orbit_builder.authoring.wild.figures --data DIR [--out docs/images/wild]

``DIR`` is a folder ``orbit build wild`` wrote. Writes ``<clip id>.jpg`` (the clip's middle frame,
its tags, and the top view: camera centres of ``world_from_camera`` seen from above, the world's
``-y`` up, so x to the right and z up the picture; the frame's position marked) for every clip of
every split, and ``wild.jpg``, the benchmark's (split ``test``) in one picture (the README's).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from orbit_dataset.dataset.loading import load
from orbit_dataset.media.images import write_image

PANEL = 360  # px: height of each panel


def top_view(centres: np.ndarray, mark: int, size: int = PANEL) -> np.ndarray:
    """(size, size, 3) uint8 RGB: the (N, 3) centres seen from above (x right, z up), equal axes, frame ``mark``
    as a dot, the start as a ring."""
    img = np.full((size, size, 3), 255, np.uint8)
    xz = centres[:, [0, 2]].astype(np.float64)
    lo, hi = xz.min(0), xz.max(0)
    span = max(float((hi - lo).max()), 1e-9)
    px = (xz - (lo + hi) / 2) / span * (size * 0.8) + size / 2
    px[:, 1] = size - px[:, 1]  # z up the picture
    pts = np.round(px).astype(np.int32)
    cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, (40, 90, 200), 2, cv2.LINE_AA)
    cv2.circle(img, tuple(int(v) for v in pts[0]), 7, (30, 150, 30), 2, cv2.LINE_AA)
    cv2.circle(img, tuple(int(v) for v in pts[mark]), 6, (210, 40, 40), -1, cv2.LINE_AA)
    bar = 10 ** np.floor(np.log10(span / 2)) if span > 0 else 1
    length = int(round(bar / span * size * 0.8))
    cv2.line(img, (12, size - 14), (12 + length, size - 14), (0, 0, 0), 2)
    cv2.putText(img, f"{bar:g} GT units", (12, size - 22), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def clip_panel(frame: np.ndarray, centres: np.ndarray, mark: int, title: str) -> np.ndarray:
    """A frame (resized to PANEL px high) beside its top view, with a title bar."""
    h, w = frame.shape[:2]
    f = cv2.resize(frame, (max(1, round(w * PANEL / h)), PANEL), interpolation=cv2.INTER_AREA)
    row = np.concatenate([f, top_view(centres, mark)], axis=1)
    bar = np.full((28, row.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, title, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([bar, row], axis=0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, required=True, help="a folder `orbit build wild` wrote")
    ap.add_argument("--out", type=Path, default=Path("docs/images/wild"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    splits = load("wild", root=str(args.data), build=False, split=None)
    panels = []
    for split, row in ((name, row) for name, ds in sorted(splits.items()) for row in ds):
        frames = row["frames"]
        mid = len(frames) // 2
        poses = np.asarray(row["world_from_camera"], dtype=np.float64)
        tags = [k[4:] for k, v in row.items() if k.startswith("tag_") and v]
        title = f"{row['clip_id']}  [{', '.join(tags)}]  frame {mid} of {len(frames)}"
        panel = clip_panel(np.asarray(frames[mid]), poses[:, :3, 3], mid, title)
        write_image(args.out / f"{row['clip_id']}.jpg", panel)
        if split == "test":
            panels.append(panel)
    width = max(p.shape[1] for p in panels)
    padded = [np.pad(p, ((0, 0), (0, width - p.shape[1]), (0, 0)), constant_values=255) for p in panels]
    write_image(args.out.parent / "wild.jpg", np.concatenate(padded, axis=0))
    n = sum(len(ds) for ds in splits.values())
    print(f"wrote {n} clip pictures to {args.out} and {args.out.parent / 'wild.jpg'} ({len(panels)} test clips)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
