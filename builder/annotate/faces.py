"""Stage 2 of :mod:`orbit_builder.annotate`: cut every frame into the rig's cube faces (and the
cross-validation crops), and measure what the refusals need.

Rig faces: :func:`orbit_dataset.geometry.camera.cube_faces` (front, right, back, left at yaw
0/90/180/270, 120° HFOV, overlapping), rendered by :class:`orbit_dataset.render.Projector` into
``image_dir/<face>/<NNNNNN>.png`` (NNNNNN = frame index in the range, so name order is time order;
grey unless a metric-depth hook needs RGB).
Cross-validation crops: yaw 90/180/270 with their own HFOV (default 90°, another sampling of the
sphere than the rig's faces) into ``crop_dir/<face>/``. Conventions: ``rig_from_view`` rotations
(:mod:`orbit_dataset.conventions`), square images, K with pixel centres at integers.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.geometry.camera import CubeFace, cube_faces
from orbit_dataset.geometry.rotations import make_pose
from orbit_dataset.media.images import read_image
from orbit_dataset.render import EquirectSource, Projector
from orbit_dataset.sfm.specs import import_pycolmap

#: Yaw of each cross-validated face (the paper avoids the front, which initialises the rig).
CROP_YAWS = {"right": 90.0, "back": 180.0, "left": 270.0}
#: Every crop a cross-validation can be run on (:mod:`.recheck` adds the front to an existing annotation).
ALL_CROP_YAWS = {"front": 0.0, **CROP_YAWS}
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
        face_masks, crop_masks: view name -> feature mask file (:func:`cut_masks`); empty: no mask.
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
    face_masks: dict = field(default_factory=dict)
    crop_masks: dict = field(default_factory=dict)

    def rig_from_camera(self) -> list:
        """[(face name, (4, 4) rig_from_camera)] of the rig faces (zero translation: shared centre)."""
        return [(f.name, make_pose(f.rig_from_view)) for f in self.faces]

    def face_K(self) -> np.ndarray:
        return self.faces[0].intrinsics(self.face_size)

    def crop_K(self) -> np.ndarray:
        return self.crops[0].intrinsics(self.crop_size)


def grey_like_colmap(rgb: np.ndarray) -> np.ndarray:
    """(H, W) uint8 grey of an (H, W, 3) uint8 RGB image, converted by COLMAP's own ``Bitmap``
    (Rec. 709 luma), as its feature extractor converts an RGB file: grey faces give it bit-identical
    features (tests/orbit_builder/annotate/test_faces.py). OpenCV's BT.601 grey would not."""
    bitmap = import_pycolmap().Bitmap.from_array(np.ascontiguousarray(rgb))
    return np.ascontiguousarray(bitmap.clone_as_grey().to_array().reshape(rgb.shape[:2]))


def _write(path: Path, image: np.ndarray) -> None:
    """PNG (fast compression); (H, W) grey or (H, W, 3) RGB."""
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    if not cv2.imwrite(str(path), image, [cv2.IMWRITE_PNG_COMPRESSION, 1]):
        raise OSError(f"could not write {path}")


def cut_faces(frames: Iterable[tuple[float, np.ndarray]], image_dir: Path, crop_dir: Path, *, face_size: int,
              crop_size: int | None = None, crop_hfov_deg: float = 90.0, color: bool = False,
              progress: Callable[[int], None] | None = None, crop_yaws: dict | None = None,
              rig_faces: bool = True) -> CutFrames:
    """Write the rig faces and cross-validation crops of every frame; returns :class:`CutFrames`.

    Args:
        frames: (time s, (H, W, 3) uint8 RGB equirect) in time order.
        image_dir, crop_dir: output roots (one sub-folder per face).
        face_size: rig face side (px); crop_size: crop side (default face_size).
        crop_hfov_deg: HFOV of the cross-validation crops.
        color: write the rig faces in RGB (for a metric-depth hook); by default they are grey, which is
            all SIFT and the tracker read, at a third of the PNG cost: converted as COLMAP converts
            RGB (:func:`grey_like_colmap`), so its features are the same. Crops are always grey.
        progress: called with the number of frames done.
        crop_yaws: crop name -> yaw (degrees) of the cross-validation crops (default :data:`CROP_YAWS`).
        rig_faces: write the rig faces' images (False: only the crops; ``faces`` still lists them).

    The sampling maps of each face are computed once (the faces are fixed in the rig); the PNG files
    are compressed on a writer thread while the next frame is decoded and projected.
    """
    faces = cube_faces()
    crops = [CubeFace(name, yaw, 0.0, 0.0, hfov_deg=crop_hfov_deg) for name, yaw in (crop_yaws or CROP_YAWS).items()]
    crop_size = crop_size or face_size
    # one Projector per view: each keeps its own plan (maps) and sampling buffers
    views = [(Path(image_dir) / f.name, Projector(f.intrinsics(face_size), face_size, face_size), f, color)
             for f in faces] if rig_faces else []
    views += [(Path(crop_dir) / c.name, Projector(c.intrinsics(crop_size), crop_size, crop_size), c, False)
              for c in crops]
    for folder, *_ in views:
        folder.mkdir(parents=True, exist_ok=True)
    plans: list = []
    times, names, bright, thumbs, size = [], [], [], [], (0, 0)
    pending: deque = deque()
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="orbit-png") as writer:
        for k, (t, img) in enumerate(frames):
            if not plans or size != (img.shape[1], img.shape[0]):
                size = (img.shape[1], img.shape[0])
                plans = [proj.plan(view.rig_from_view, size[0], size[1]) for _, proj, view, _ in views]
            src = EquirectSource(img)
            name = frame_name(k)
            for (folder, proj, _view, rgb), plan in zip(views, plans):
                out = proj.execute(plan, src)
                pending.append(writer.submit(_write, folder / name, out if rgb else grey_like_colmap(out)))
            while len(pending) > 4 * len(views):  # bounded: at most a few frames' images in memory
                pending.popleft().result()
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
        while pending:
            pending.popleft().result()
    return CutFrames(times=np.array(times), names=names, faces=faces, crops=crops, face_size=face_size,
                     crop_size=crop_size, brightness=np.array(bright),
                     thumbs=np.stack(thumbs) if thumbs else np.zeros((0, THUMB_W // 2, THUMB_W), np.float32),
                     source_size=size, image_dir=Path(image_dir), crop_dir=Path(crop_dir))


def read_mask(mask_path) -> np.ndarray:
    """(H, W) uint8 grey equirectangular feature mask from ``mask_path``, or a typed error saying why not.

    Any W x H of at least 8 x 4 pixels: like the frames, a mask spans the whole sphere (longitude
    across its width, latitude down its height), so it need not have the video's size or ratio
    (a 2:1 mask serves a 640 x 322 or a 16:9-stretched video)."""
    grey = read_image(mask_path, grey=True)
    h, w = grey.shape
    if w < 8 or h < 4:
        raise InvalidInputError(f"feature mask {mask_path} is {w}x{h}; it must be an equirectangular image of the "
                                "whole sphere (black = no features), at least 8x4 pixels")
    return grey


def cut_masks(mask, out_dir: Path, cut: CutFrames) -> dict:
    """Project an equirectangular feature mask onto every rig face and crop of ``cut``.

    ``mask``: a path or :func:`read_mask` array, an equirectangular image of the whole sphere (any size or ratio;
    grey) that is black (0) where no feature may be
    taken: the sky, the camera's own vehicle or rider, a stitching seam, a logo. It is fixed in the
    rig, like the faces, so one mask per face serves every frame. Each face's mask is the renderer's
    projection of it, thresholded at half grey, written to ``out_dir/{faces,crops}/<name>.png``;
    ``cut.face_masks`` / ``cut.crop_masks`` are set. Returns view name -> masked fraction of its pixels.
    """
    src = EquirectSource(mask if isinstance(mask, np.ndarray) else read_mask(mask))
    fractions = {}
    for kind, views, size, target in (("faces", cut.faces, cut.face_size, cut.face_masks),
                                      ("crops", cut.crops, cut.crop_size, cut.crop_masks)):
        (Path(out_dir) / kind).mkdir(parents=True, exist_ok=True)
        for v in views:
            face = Projector(v.intrinsics(size), size, size).render(src, v.rig_from_view)
            binary = np.where(face >= 128, 255, 0).astype(np.uint8)
            path = Path(out_dir) / kind / f"{v.name}.png"
            _write(path, binary)
            target[v.name] = str(path)
            fractions[f"{kind}/{v.name}"] = float(np.mean(binary == 0))
    return fractions
