"""Still-image I/O (RGB uint8), with atomic writes."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from orbit_dataset.errors import InvalidInputError, OrbitError, OrbitFileNotFoundError
from orbit_dataset.files import atomic_write_bytes

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")


def read_image(path, grey: bool = False) -> np.ndarray:
    """Read an image file as uint8 (H, W, 3) RGB, or (H, W) grey with ``grey=True``."""
    p = Path(path)
    if not p.exists():
        raise OrbitFileNotFoundError(f"image not found: {p}")
    img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE if grey else cv2.IMREAD_COLOR)
    if img is None:
        raise InvalidInputError(f"cannot decode {p} as an image (supported: {', '.join(IMAGE_SUFFIXES)})")
    return img if grey else cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def write_image(path, rgb: np.ndarray, jpeg_quality: int = 95) -> Path:
    """Write uint8 (H, W, 3) RGB (or (H, W) gray) to ``path`` via a temporary file + rename."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in IMAGE_SUFFIXES:
        raise InvalidInputError(f"image path must end in one of {IMAGE_SUFFIXES}; got {p.name!r}")
    img = np.asarray(rgb)
    if img.dtype != np.uint8 or img.ndim not in (2, 3):
        raise InvalidInputError(f"image must be uint8 (H, W[, 3]); got {img.dtype} {img.shape}")
    data = cv2.cvtColor(img, cv2.COLOR_RGB2BGR) if img.ndim == 3 else img
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] if suffix in (".jpg", ".jpeg") else []
    ok, buf = cv2.imencode(suffix, data, params)
    if not ok:
        raise OrbitError(f"OpenCV could not encode {p.name}")
    return atomic_write_bytes(p, buf.tobytes())
