"""Media I/O: video decoding and encoding (the only PyAV user), still images, and the
perceptual frame fingerprints that verify sources and renders. Video I/O is
:mod:`orbit_dataset.media.video` (not imported here, so that metadata code never loads PyAV).
"""


from orbit_dataset.media.fingerprint import check_fingerprint, fingerprint_distance, frame_fingerprint
from orbit_dataset.media.images import read_image, write_image

__all__ = [
    "check_fingerprint", "fingerprint_distance",
    "frame_fingerprint", "read_image", "write_image"
]
