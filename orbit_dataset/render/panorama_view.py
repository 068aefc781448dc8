"""Render one view of a panorama file (what ``orbit view`` does)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orbit_dataset.geometry.camera import intrinsics_from_hfov, view_rotation
from orbit_dataset.media.full_sphere import image_projection, refusal, require_full_sphere
from orbit_dataset.media.images import IMAGE_SUFFIXES, read_image, write_image
from orbit_dataset.media.video import read_frame
from orbit_dataset.render.perspective import Projector
from orbit_dataset.synthetic.spec import is_synthetic_url, parse_synthetic_url
from orbit_dataset.synthetic.world import render_frame


@dataclass(frozen=True)
class ViewResult:
    """What was rendered: the view's K (3, 3) and rig_from_view (3, 3), and its source."""

    K: np.ndarray
    rig_from_view: np.ndarray
    image: np.ndarray
    source_width: int
    source_height: int
    time: float | None


def load_panorama(path, time: float | None = None) -> tuple[np.ndarray, float | None]:
    """An equirectangular RGB frame from an image file, a video at ``time`` seconds,
    or a ``synthetic://`` world URL (the frame nearest ``time``, default the first).

    Returns (uint8 (H, W, 3), the frame's time, or None for images).
    """
    if is_synthetic_url(str(path)):
        spec = parse_synthetic_url(str(path))
        index = min(max(int(round((time or 0.0) * spec.fps)), 0), spec.n_frames - 1)
        return render_frame(spec, index), index / spec.fps
    p = Path(path)
    if p.suffix.lower() in IMAGE_SUFFIXES:
        return read_image(p), None

    return read_frame(p, 0.0 if time is None else time)[::-1]


def check_panorama(pano, image: np.ndarray, time: float | None, projection: str | None = None) -> None:
    """Refuse (:class:`~orbit_dataset.errors.NotFullSphereError`) a panorama file that is not the
    whole sphere: a video by its spherical metadata or frames around ``time``, an image by its
    pixels (:mod:`orbit_dataset.media.projection`); ``projection="equirectangular"`` declares it.
    ``synthetic://`` worlds are the whole sphere by construction."""
    if is_synthetic_url(str(pano)):
        return
    if Path(pano).suffix.lower() in IMAGE_SUFFIXES:
        decision = image_projection(image, override=projection)
        if not decision.full_sphere:
            raise refusal(str(pano), decision)
        return
    start = 0.0 if time is None else max(0.0, float(time))
    require_full_sphere(pano, override=projection, start=start, end=None, what=str(pano))


def render_view_file(pano, output, *, yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0,
                     hfov_deg: float = 90.0, size: tuple[int, int] = (640, 360), time: float | None = None,
                     antialias: bool = True, projection: str | None = None) -> ViewResult:
    """Render the view (yaw, pitch, roll, HFOV; degrees) of ``pano`` to the image file ``output``.

    ``pano`` is stored at any size of the whole sphere (2:1, stretched to 16:9, odd); one that is
    not (VR180, a stereo pair, a cropped panorama) is refused (:func:`check_panorama`) unless
    ``projection="equirectangular"`` declares it.

    Conventions: rig_from_view = Ry(yaw) Rx(pitch) Rz(roll); K with square pixels and
    pixel centres at integer coordinates (see :mod:`orbit_dataset.conventions`).
    """
    image, frame_time = load_panorama(pano, time)
    check_panorama(pano, image, time, projection)
    width, height = size
    K = intrinsics_from_hfov(width, height, hfov_deg)
    R = view_rotation(yaw, pitch, roll)
    out = Projector(K, width, height, antialias=antialias).render(image, R)
    write_image(output, out)
    return ViewResult(K, R, out, image.shape[1], image.shape[0], frame_time)
