"""Make docs/images/challenges.jpg: one frame of each challenge of the synthetic world.

For each of the six challenge tags, the world of the ``mini`` source that carries
it (its URL: same seed, the tag alone at ``mini``'s severity), at 1024 x 512: the
equirectangular frame, and a 90° perspective crop looking where the challenge
shows (the crowd ahead, the bonnet below, the canal or the snowfield on the
left), rendered with :func:`orbit_dataset.render.render_perspective`.

Usage: python -m orbit_builder.authoring.readme_images [--out docs/images/challenges.jpg] [--frame 60]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from orbit_dataset.geometry.camera import intrinsics_from_hfov
from orbit_dataset.geometry.rotations import rotation_from_ypr
from orbit_dataset.media.images import write_image
from orbit_dataset.render.perspective import render_perspective
from orbit_dataset.synthetic.world import render_frame

from orbit_builder.authoring.mini import SEVERITIES, SOURCES, source_url
from orbit_dataset.synthetic.spec import parse_synthetic_url

#: tag -> (yaw, pitch) of the crop, degrees (yaw > 0 right, pitch > 0 up).
VIEWS = {
    "crowd": (0.0, -5.0),
    "ego": (0.0, -35.0),
    "fluid": (-70.0, -20.0),
    "light": (20.0, 0.0),
    "speed": (-25.0, -5.0),
    "texture": (-60.0, -10.0),
}
ORDER = ("speed", "crowd", "ego", "fluid", "light", "texture")
PANO_H, CROP_W = 256, 340


def _label(img: np.ndarray, text: str) -> np.ndarray:
    img = img.copy()
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.55, 1)
    cv2.rectangle(img, (0, 0), (w + 12, h + base + 10), (0, 0, 0), -1)
    cv2.putText(img, text, (6, h + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def panel(tag: str, frame: int) -> np.ndarray:
    """(256, 852, 3) RGB: the equirectangular frame of the one-tag world and its crop, side by side."""
    sid, seed = next((s, seed) for s, seed, tags in SOURCES if tag in tags)
    spec = parse_synthetic_url(source_url(f"readme-{tag}", seed, (tag,), frames=frame + 1, height=512))
    pano = render_frame(spec, frame)
    yaw, pitch = VIEWS[tag]
    crop = render_perspective(pano, rotation_from_ypr(yaw, pitch, 0.0), intrinsics_from_hfov(CROP_W, PANO_H, 90.0),
                              CROP_W, PANO_H)
    small = cv2.resize(pano, (2 * PANO_H, PANO_H), interpolation=cv2.INTER_AREA)
    gap = np.full((PANO_H, 4, 3), 255, np.uint8)
    return np.hstack([_label(small, f"{tag}={SEVERITIES[tag]:g}: equirectangular (seed {seed}, frame {frame})"), gap,
                      _label(crop, f"yaw {yaw:g}, pitch {pitch:g}, HFOV 90")])


def main(argv=None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[2] / "docs" / "images" / "challenges.jpg"))
    ap.add_argument("--frame", type=int, default=60)
    args = ap.parse_args(argv)
    panels = [panel(tag, args.frame) for tag in ORDER]
    w = panels[0].shape[1]
    vgap = np.full((6, w, 3), 255, np.uint8)
    hgap = np.full((3 * PANO_H + 12, 8, 3), 255, np.uint8)
    left = np.vstack([panels[0], vgap, panels[2], vgap, panels[4]])
    right = np.vstack([panels[1], vgap, panels[3], vgap, panels[5]])
    out = write_image(args.out, np.hstack([left, hgap, right]), jpeg_quality=88)
    print(f"wrote {out}")
    return out


if __name__ == "__main__":
    main()
