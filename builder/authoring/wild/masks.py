"""The feature masks of the ``wild`` release's two real videos, drawn by looking at their frames.

Each mask is an equirectangular image at the video's stored size: white where features may be
taken, black where they may not (``orbit annotate --mask``). What is masked is rigid with the
camera, so one mask holds for the whole video:

* ``valiant360_overpass.png`` (2048 x 1024): the convertible the camera rides on (bonnet, wings,
  windscreen frame, the two passengers, the boot) and its radio antenna, with a ~15 px margin, and
  the black nadir rows below. Polygon vertices read off frames 0, 60 and 119.
* ``vrview_alcatraz.png`` (640 x 322 stored; the sample aspect 161:160 does not change the rows
  and columns): the holder's hand and thumb across the bottom, the two tour-group members who walk
  beside the camera at the left and right edges for the whole walk, and the nadir. Read off frames
  0, 300, 600, 900 and 1200.

Run ``python -m orbit_builder.authoring.wild.masks`` to rewrite them; their SHA-256 are recorded
in the ``wild`` release's provenance (``orbit_builder.authoring.wild``).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent

#: name -> (width, height, polygons (x, y) in stored pixels, thick polylines (points, width px)).
MASKS = {
    "valiant360_overpass.png": (2048, 1024, [
        [(0, 615), (180, 625), (330, 670), (480, 680), (600, 598), (760, 592), (860, 572), (1000, 565),
         (1140, 567), (1300, 585), (1400, 590), (1560, 625), (1700, 625), (1850, 615), (2047, 613),
         (2047, 1023), (0, 1023)],
    ], [([(368, 492), (318, 716)], 16)]),
    "vrview_alcatraz.png": (640, 322, [
        [(0, 205), (25, 200), (60, 212), (140, 205), (200, 212), (300, 214), (420, 218), (470, 222),
         (540, 230), (560, 200), (595, 175), (640, 170), (640, 322), (0, 322)],
        [(0, 180), (50, 180), (60, 215), (0, 215)],
    ], []),
}


def draw(width: int, height: int, polygons, lines) -> np.ndarray:
    """The (height, width) uint8 mask: 255 usable, 0 masked."""
    mask = np.full((height, width), 255, np.uint8)
    for poly in polygons:
        cv2.fillPoly(mask, [np.asarray(poly, np.int32)], 0)
    for points, thickness in lines:
        cv2.polylines(mask, [np.asarray(points, np.int32)], False, 0, thickness)
    return mask


def main() -> None:
    for name, (w, h, polys, lines) in MASKS.items():
        cv2.imwrite(str(HERE / name), draw(w, h, polys, lines))


if __name__ == "__main__":
    main()
