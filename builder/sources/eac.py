"""Convert an equi-angular cubemap (YouTube's EAC 3x2) source video to 2:1 equirectangular.

YouTube serves 360° video as EAC unless asked otherwise; the renderer reads equirectangular.
:func:`convert_eac` streams the video frame by frame through :func:`orbit_dataset.render.cubemap.eac_maps`
(FFmpeg ``v360``'s layout) into a visually lossless H.264 file in a work folder, written
under a temporary name and renamed, named by the input's path, size and mtime (so it runs
once) and serialised by a file lock (so two builds do not convert the same file at once).
The timeline is kept: output frame ``n`` (time ``n / fps``) is the input frame whose time
rounds to it; a gap repeats the previous frame.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path

import cv2

from orbit_dataset.errors import CorruptSourceError, FormatUnavailableError, VideoError, WrongProjectionError
from orbit_dataset.files import file_lock
from orbit_dataset.media.video import VideoReader, VideoWriter, probe
from orbit_dataset.render.cubemap import eac_face_size, eac_maps

#: x264 settings of the EAC -> equirectangular conversion (visually lossless).
CONVERT_CRF = 16
CONVERT_PRESET = "veryfast"
#: Bumped when the conversion's output changes (part of the converted file's name).
CONVERT_VERSION = 1


def refetch_hint(path: Path) -> str:
    """The advice every "this file is bad" message ends with."""
    return f"delete {path} so that the build fetches it again"


def converted_path(path: Path, work_dir: Path) -> Path:
    """Where the equirectangular conversion of the EAC file ``path`` goes in ``work_dir``
    (named by the file's resolved path, size and mtime, and the conversion's version)."""
    path = Path(path)
    st = path.stat()
    ident = f"{path.resolve()}|{st.st_size}|{st.st_mtime_ns}|v{CONVERT_VERSION}"
    key = hashlib.sha256(ident.encode()).hexdigest()[:16]
    return Path(work_dir) / f"{path.stem}.equirect-{key}.mp4"


def convert_eac(path: Path, work_dir: Path, *, source_id: str | None = None,
                progress: Callable[[str], None] | None = None) -> Path:
    """Convert an EAC 3x2 video (3F x 2F) to a 4F x 2F equirectangular H.264 video in ``work_dir``.

    Runs once per input file (the output is named by its identity; a lock serialises
    concurrent builds); the output appears atomically. Frame ``n`` of the output (time
    ``n / fps``) is the input frame whose timestamp rounds to it.

    Args:
        path: the EAC video. work_dir: output folder (created).
        source_id: named in errors. progress: called with a message now and then.

    Returns:
        The converted file's path.

    Raises:
        CorruptSourceError: the input stops decoding (the message says where).
        WrongProjectionError: the input is not 3:2.
    """


    path = Path(path)
    out = converted_path(path, work_dir)
    with file_lock(out.with_name(out.name + ".lock")):
        if out.is_file():
            return out
        info = probe(path)
        face = eac_face_size(info.width, info.height)
        if face is None:
            raise WrongProjectionError(f"source {source_id!r}: {path} is {info.width}x{info.height}, not an EAC "
                                       "3x2 frame (3F x 2F)", source_id=source_id)
        if not info.fps:
            raise FormatUnavailableError(f"source {source_id!r}: {path} declares no frame rate; cannot convert it",
                                         source_id=source_id)
        rate = Fraction(info.fps)
        out_w = 4 * face
        map_x, map_y = cv2.convertMaps(*eac_maps(face, out_w), cv2.CV_16SC2)
        total = info.reported_frames or (int(round(info.duration * rate)) if info.duration else 0)
        every = max(1, total // 20) if total else 100
        if progress:
            progress(f"source {source_id}: converting EAC 3x2 {info.width}x{info.height} to equirectangular "
                     f"{out_w}x{out_w // 2} ({total or '?'} frames)")
        last_t = None
        with VideoWriter(out, out_w, out_w // 2, rate, crf=CONVERT_CRF, preset=CONVERT_PRESET,
                         color=info.color) as writer, VideoReader(path) as reader:
            prev = None
            try:
                for frame in reader.frames(format="rgb24"):
                    slot = int(round(frame.time * rate))
                    if slot < writer.frames_written:
                        continue
                    img = cv2.remap(frame.data, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
                    while prev is not None and writer.frames_written < slot:
                        writer.write_rgb(prev)
                    if writer.frames_written < slot:  # the stream starts late: hold the first frame
                        while writer.frames_written < slot:
                            writer.write_rgb(img)
                    writer.write_rgb(img)
                    prev, last_t = img, frame.time
                    if progress and writer.frames_written % every == 0:
                        progress(f"source {source_id}: converted {writer.frames_written}"
                                 f"{'/' + str(total) if total else ''} frames")
            except VideoError as exc:
                at = f"t = {last_t:.3f} s" if last_t is not None else "its first frame"
                raise CorruptSourceError(
                    f"source {source_id!r}: {path} is truncated or corrupt at {at} ({exc}); {refetch_hint(path)}",
                    source_id=source_id) from exc
            if writer.frames_written == 0:
                raise CorruptSourceError(f"source {source_id!r}: {path} decodes no frame; {refetch_hint(path)}",
                                         source_id=source_id)
    if progress:
        progress(f"source {source_id}: converted to {out.name}")
    return out
