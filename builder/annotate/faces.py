"""Stage 2 of :mod:`orbit_builder.annotate`: cut every frame into the rig's cube faces (and the
cross-validation crops), and measure what the refusals need.

Rig faces: :func:`orbit_dataset.geometry.camera.cube_faces` (front, right, back, left at yaw
0/90/180/270, 120° HFOV, overlapping), rendered by :class:`orbit_dataset.render.Projector` into
``image_dir/<face>/<NNNNNN>.png`` (NNNNNN = frame index in the range, so name order is time order).
Cross-validation crops: yaw 90/180/270 with their own HFOV (default 90°, another sampling of the
sphere than the rig's faces) into ``crop_dir/<face>/``. Conventions: ``rig_from_view`` rotations
(:mod:`orbit_dataset.conventions`), square images, K with pixel centres at integers.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from orbit_dataset.geometry.camera import CubeFace, cube_faces
from orbit_dataset.geometry.rotations import make_pose
from orbit_dataset.render import EquirectSource, Projector

#: Yaw of each cross-validated face (the paper avoids the front, which initialises the rig).
CROP_YAWS = {"right": 90.0, "back": 180.0, "left": 270.0}
#: Side of the grey thumbnail kept per frame for the refusal checks (width; height is half).
THUMB_W = 64


def frame_name(index: int) -> str:
    return f"{index:06d}.png"


@dataclass
class CutFrames:
    """What :func:`cut_faces` wrote and measured.

    Attributes:
        times: (N,) source times (s) of the frames, increasing.
        names: N image file names (same in every face folder).
        faces: the rig's :class:`CubeFace` list; crops: the cross-validation :class:`CubeFace` list.
        face_size, crop_size: square image sides (px).
        brightness: (N,) mean luma (0-255) of each equirect frame, the nadir mask excluded.
        thumbs: (N, THUMB_W / 2, THUMB_W) float32 blurred grey thumbnails (refusal checks).
        source_size: (width, height) of the equirect frames.
    """

    times: np.ndarray
    names: list
    faces: list
    crops: list
    face_size: int
    crop_size: int
    brightness: np.ndarray
    thumbs: np.ndarray
    source_size: tuple
    image_dir: Path = field(default=Path("."))
    crop_dir: Path = field(default=Path("."))

    def rig_from_camera(self) -> list:
        """[(face name, (4, 4) rig_from_camera)] of the rig faces (zero translation: shared centre)."""
        return [(f.name, make_pose(f.rig_from_view)) for f in self.faces]

    def face_K(self) -> np.ndarray:
        return self.faces[0].intrinsics(self.face_size)

    def crop_K(self) -> np.ndarray:
        return self.crops[0].intrinsics(self.crop_size)


def _write(path: Path, rgb: np.ndarray) -> None:
    cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 1])


def cut_faces(frames: Iterable[tuple[float, np.ndarray]], image_dir: Path, crop_dir: Path, *, face_size: int,
              crop_size: int | None = None, crop_hfov_deg: float = 90.0,
              progress: Callable[[int], None] | None = None) -> CutFrames:
    """Write the rig faces and cross-validation crops of every frame; returns :class:`CutFrames`.

    Args:
        frames: (time s, (H, W, 3) uint8 RGB equirect) in time order.
        image_dir, crop_dir: output roots (one sub-folder per face).
        face_size: rig face side (px); crop_size: crop side (default face_size).
        crop_hfov_deg: HFOV of the cross-validation crops.
        progress: called with the number of frames done.
    """
    faces = cube_faces()
    crops = [CubeFace(name, yaw, 0.0, 0.0, hfov_deg=crop_hfov_deg) for name, yaw in CROP_YAWS.items()]
    crop_size = crop_size or face_size
    proj = Projector(faces[0].intrinsics(face_size), face_size, face_size)
    crop_proj = Projector(crops[0].intrinsics(crop_size), crop_size, crop_size)
    for f in faces:
        (Path(image_dir) / f.name).mkdir(parents=True, exist_ok=True)
    for c in crops:
        (Path(crop_dir) / c.name).mkdir(parents=True, exist_ok=True)
    times, names, bright, thumbs, size = [], [], [], [], (0, 0)
    for k, (t, img) in enumerate(frames):
        size = (img.shape[1], img.shape[0])
        src = EquirectSource(img)
        name = frame_name(k)
        for f in faces:
            _write(Path(image_dir) / f.name / name, proj.render(src, f.rig_from_view))
        for c in crops:
            _write(Path(crop_dir) / c.name / name, crop_proj.render(src, c.rig_from_view))
        grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
        h = grey.shape[0]
        band = grey[h // 8: h - h // 8]  # leave out the poles (nadir masks, logos, a blank sky)
        bright.append(float(band.mean()))
        small = cv2.resize(band, (THUMB_W, THUMB_W // 2), interpolation=cv2.INTER_AREA).astype(np.float32)
        thumbs.append(cv2.GaussianBlur(small, (3, 3), 0))
        times.append(float(t))
        names.append(name)
        if progress is not None:
            progress(k + 1)
    return CutFrames(times=np.array(times), names=names, faces=faces, crops=crops, face_size=face_size,
                     crop_size=crop_size, brightness=np.array(bright),
                     thumbs=np.stack(thumbs) if thumbs else np.zeros((0, THUMB_W // 2, THUMB_W), np.float32),
                     source_size=size, image_dir=Path(image_dir), crop_dir=Path(crop_dir))
