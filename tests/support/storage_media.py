"""Tiny 360° test videos in the storage kinds real footage comes in (tests may import ``av``;
the library may not): any size and sample aspect, H.264 in MP4, VP8/VP9/AV1 in WebM; and spherical
metadata boxes added to an MP4 (Spherical Video V2 ``st3d``/``sv3d``, V1 GSpherical XML) the way
cameras write them, for the metadata reader's tests."""

from __future__ import annotations

import contextlib
import os
import struct
from fractions import Fraction
from pathlib import Path

import av
import cv2
import numpy as np

from orbit_dataset.media.images import read_image
from tests.support.paths import shared_file

#: (codec, container, encoder options) of each storage kind's encoder.
CODECS = {
    "h264": ("libx264", "mp4", {"crf": "6", "preset": "ultrafast"}),
    "vp9": ("libvpx-vp9", "webm", {"crf": "6", "b": "0", "deadline": "realtime", "cpu-used": "8"}),
    "vp8": ("libvpx", "webm", {"crf": "4", "b": "40M", "deadline": "realtime", "cpu-used": "8"}),
    "av1": ("libsvtav1", "webm", {"preset": "12", "crf": "12"}),  # decoded by dav1d
}


def smooth_panorama(width: int = 1280) -> np.ndarray:
    """The pannellum photo (a real 2:1 panorama) at ``width`` x ``width / 2``, blurred by 1.2 px
    (with wrap-around) so that every storage size below keeps its detail: (H, W, 3) uint8."""
    pano = read_image(shared_file("real360", "pannellum_examplepano.jpg"))
    small = cv2.resize(pano, (width, width // 2), interpolation=cv2.INTER_AREA)
    pad = 16
    wrapped = cv2.copyMakeBorder(small, 0, 0, pad, pad, cv2.BORDER_WRAP)
    return np.ascontiguousarray(cv2.GaussianBlur(wrapped, (0, 0), 1.2)[:, pad:-pad])


def stored(pano: np.ndarray, width: int, height: int) -> np.ndarray:
    """``pano`` stored at ``width`` x ``height`` (the sphere stretched to any ratio), resized as
    three copies side by side so that the seam columns see each other (wrap-around) and the
    scale is exactly ``width / W`` (pixel centres map as the conventions say)."""
    tiled = np.concatenate([pano] * 3, axis=1)
    flag = cv2.INTER_AREA if width < pano.shape[1] else cv2.INTER_CUBIC
    out = cv2.resize(tiled, (3 * width, height), interpolation=flag)
    return np.ascontiguousarray(out[:, width:2 * width])


@contextlib.contextmanager
def kept_scheduling():
    """Restore the calling thread's scheduling policy and priority on exit.

    SVT-AV1 (``libsvtav1``, PyAV's AV1 encoder) moves the thread that opens it to real-time
    ``SCHED_FIFO`` priority 99 when the process runs as root (CI does), and every process started
    from that thread afterwards inherits it: in the test suite rerun's web viewer and Chromium then
    spun at full CPU without drawing (tests/test_scheduling.py guards every test against this)."""
    if not hasattr(os, "sched_getscheduler"):
        yield
        return
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        yield
    finally:
        if (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) != (policy, param.sched_priority):
            os.sched_setscheduler(0, policy, param)


def encode(path: Path, frames, codec: str = "h264", sar: Fraction | None = None, fps: int = 10) -> Path:
    """Encode RGB ``frames`` (any size, odd too for VP8/VP9) with the storage kind ``codec``
    (the calling thread's scheduling is kept: :func:`kept_scheduling`)."""
    name, fmt, options = CODECS[codec]
    h, w = frames[0].shape[:2]
    with kept_scheduling(), av.open(str(path), "w", format=fmt) as c:
        s = c.add_stream(name, rate=fps)
        s.width, s.height, s.pix_fmt = w, h, "yuv420p"
        if sar is not None:
            s.codec_context.sample_aspect_ratio = sar
        s.options = dict(options)
        for i, f in enumerate(frames):
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(f), format="rgb24")
            frame.pts = i
            for p in s.encode(frame):
                c.mux(p)
        for p in s.encode(None):
            c.mux(p)
    return Path(path)


# ----------------------------------------------------------------------------- MP4 metadata boxes


def box(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I4s", 8 + len(body), kind) + body


def full_box(kind: bytes, body: bytes, version: int = 0, flags: int = 0) -> bytes:
    return box(kind, struct.pack(">I", (version << 24) | flags) + body)


def st3d(mode: int) -> bytes:
    """``st3d``: 0 mono, 1 top-bottom, 2 left-right."""
    return full_box(b"st3d", bytes([mode]))


def sv3d_equi(top=0.0, bottom=0.0, left=0.0, right=0.0) -> bytes:
    bounds = struct.pack(">IIII", *(min(int(round(v * 2 ** 32)), 2 ** 32 - 1) for v in (top, bottom, left, right)))
    proj = box(b"proj", full_box(b"prhd", struct.pack(">iii", 0, 0, 0)) + full_box(b"equi", bounds))
    return box(b"sv3d", full_box(b"svhd", b"test\x00") + proj)


def sv3d_cubemap() -> bytes:
    proj = box(b"proj", full_box(b"prhd", struct.pack(">iii", 0, 0, 0)) + full_box(b"cbmp", struct.pack(">II", 0, 0)))
    return box(b"sv3d", full_box(b"svhd", b"test\x00") + proj)


def gspherical_v1(projection="equirectangular", stereo="mono", crop=None) -> bytes:
    """The V1 ``uuid`` box; ``crop`` (cropped w, h, full w, h, left, top) in pixels, or None."""
    tags = ["<GSpherical:Spherical>true</GSpherical:Spherical>",
            f"<GSpherical:ProjectionType>{projection}</GSpherical:ProjectionType>",
            f"<GSpherical:StereoMode>{stereo}</GSpherical:StereoMode>"]
    if crop:
        names = ("CroppedAreaImageWidthPixels", "CroppedAreaImageHeightPixels", "FullPanoWidthPixels",
                 "FullPanoHeightPixels", "CroppedAreaLeftPixels", "CroppedAreaTopPixels")
        tags += [f"<GSpherical:{n}>{v}</GSpherical:{n}>" for n, v in zip(names, crop)]
    xml = ('<?xml version="1.0"?><rdf:SphericalVideo xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#" '
           'xmlns:GSpherical="http://ns.google.com/videos/1.0/spherical/">' + "".join(tags) + "</rdf:SphericalVideo>")
    return box(b"uuid", bytes.fromhex("ffcc8263f8554a938814587a02521fdd") + xml.encode())


def _walk(data: bytearray, start: int, end: int):
    pos = start
    while pos + 8 <= end:
        size, kind = struct.unpack(">I4s", data[pos:pos + 8])
        yield pos, size, kind
        pos += size


def add_boxes(src: Path, dest: Path, entry_boxes: bytes = b"", track_boxes: bytes = b"") -> Path:
    """Copy the MP4 ``src`` (``moov`` after ``mdat``, as PyAV writes it, so no chunk offset
    moves) with ``entry_boxes`` appended to the video sample entry and ``track_boxes`` to its
    ``trak``; every enclosing box's size grows to match."""
    data = bytearray(Path(src).read_bytes())
    top = {kind: (pos, size) for pos, size, kind in _walk(data, 0, len(data))}
    mpos, msize = top[b"moov"]
    assert top[b"mdat"][0] < mpos, "moov must come last"
    moov = bytearray(data[mpos:mpos + msize])

    def grow(buf, chain, insert_at, payload):
        for pos in chain:
            (size,) = struct.unpack(">I", buf[pos:pos + 4])
            buf[pos:pos + 4] = struct.pack(">I", size + len(payload))
        buf[insert_at:insert_at] = payload

    for tpos, tsize, tkind in _walk(moov, 8, len(moov)):
        if tkind != b"trak" or b"vide" not in bytes(moov[tpos:tpos + tsize]):
            continue
        chain, pos, end = [tpos], tpos + 8, tpos + tsize
        for name in (b"mdia", b"minf", b"stbl", b"stsd"):
            found = next((p, s) for p, s, k in _walk(moov, pos, end) if k == name)
            chain.append(found[0])
            pos, end = found[0] + (16 if name == b"stsd" else 8), found[0] + found[1]
        epos, esize, _ = next(_walk(moov, pos, end))
        if entry_boxes:
            grow(moov, [0] + chain + [epos], epos + esize, entry_boxes)
        if track_boxes:
            (tsize,) = struct.unpack(">I", moov[tpos:tpos + 4])
            grow(moov, [0, tpos], tpos + tsize, track_boxes)
        break
    Path(dest).write_bytes(bytes(data[:mpos]) + bytes(moov) + bytes(data[mpos + msize:]))
    return Path(dest)


# ----------------------------------------------------------------------------- Matroska elements


def _ebml_id(data: bytes, pos: int) -> tuple[int, int]:
    first, length = data[pos], 1
    while not first & (0x80 >> (length - 1)):
        length += 1
    return int.from_bytes(data[pos:pos + length], "big"), length


def _ebml_size(data: bytes, pos: int) -> tuple[int, int]:
    first, length = data[pos], 1
    while not first & (0x80 >> (length - 1)):
        length += 1
    value = int.from_bytes(data[pos:pos + length], "big") & ((1 << (7 * length)) - 1)
    return value, length


def _size_bytes(value: int, width: int) -> bytes:
    while value >= (1 << (7 * width)) - 1:
        width += 1
    return ((1 << (7 * width)) | value).to_bytes(width, "big")


def ebml_element(eid: int, body: bytes) -> bytes:
    return eid.to_bytes((eid.bit_length() + 7) // 8, "big") + _size_bytes(len(body), 1) + body


def ebml_uint(eid: int, value: int) -> bytes:
    return ebml_element(eid, value.to_bytes(max(1, (value.bit_length() + 7) // 8), "big"))


def mkv_projection(kind: int, crop=(0.0, 0.0, 0.0, 0.0)) -> bytes:
    """A Matroska ``Projection`` element (0x7670): ``ProjectionType`` ``kind``; for 1
    (equirectangular) a ``ProjectionPrivate`` with the crop bounds (top, bottom, left, right)."""
    body = ebml_uint(0x7671, kind)
    if kind == 1:
        bounds = struct.pack(">IIII", *(min(int(round(v * 2 ** 32)), 2 ** 32 - 1) for v in crop))
        body += ebml_element(0x7672, b"\x00\x00\x00\x00" + bounds)
    return ebml_element(0x7670, body)


def mkv_stereo(mode: int) -> bytes:
    """A Matroska ``StereoMode`` element (0x53B8): 1 side by side, 3 top-bottom."""
    return ebml_uint(0x53B8, mode)


def add_to_mkv_video(src: Path, dest: Path, payload: bytes) -> Path:
    """Copy the WebM/MKV ``src`` with ``payload`` (elements) appended to its video track's
    ``Video`` element; the sizes of Video, TrackEntry, Tracks and Segment are rewritten (the
    seek index is not: enough for a reader of the track headers, which is what this serves)."""
    data = Path(src).read_bytes()
    path = []  # (position, id length, size, size length) from Segment down to Video
    targets = [0x18538067, 0x1654AE6B, 0xAE, 0xE0]
    pos, end = 0, len(data)
    for target in targets:
        while pos < end:
            eid, il = _ebml_id(data, pos)
            size, sl = _ebml_size(data, pos + il)
            body = pos + il + sl
            stop = end if size == (1 << (7 * sl)) - 1 else body + size
            if eid == target and (target != 0xAE or b"\xe0" in data[body:stop][:200]):
                path.append((pos, il, size, sl, stop))
                pos, end = body, stop
                break
            pos = stop
        else:
            raise ValueError(f"element {target:#x} not found in {src}")
    # rebuild from the Video element outwards
    vpos, vil, vsize, vsl, vstop = path[-1]
    inner = data[vpos + vil + vsl:vstop] + payload
    new = data[vpos:vpos + vil] + _size_bytes(len(inner), vsl) + inner
    for ppos, pil, psize, psl, pstop in reversed(path[:-1]):
        child_pos = path[path.index((ppos, pil, psize, psl, pstop)) + 1]
        before = data[ppos + pil + psl:child_pos[0]]
        after = data[child_pos[4]:pstop]
        body = before + new + after
        unknown = psize == (1 << (7 * psl)) - 1
        size = data[ppos + pil:ppos + pil + psl] if unknown else _size_bytes(len(body), psl)
        new = data[ppos:ppos + pil] + size + body
    seg = path[0]
    Path(dest).write_bytes(data[:seg[0]] + new + data[seg[4]:])
    return Path(dest)


# ----------------------------------------------------------------------------- not the whole sphere


def not_full_sphere(pano: np.ndarray) -> dict:
    """Frames that are not one whole sphere, made from the 2:1 ``pano``: VR180 (the front
    half), side-by-side and top-bottom 360 stereo (the second eye turned by a few pixels, a
    parallax stand-in), a panorama cropped in latitude, one cropped in longitude, a flat 16:9
    perspective video's frame... each the layout cameras store."""
    h, w = pano.shape[:2]
    other = np.roll(pano, 4, axis=1)
    front = pano[:, w // 4: 3 * w // 4]
    return {
        "vr180": front,
        "vr180-side-by-side": np.concatenate([front, other[:, w // 4: 3 * w // 4]], axis=1),
        "side-by-side": np.concatenate([pano, other], axis=1),
        "top-bottom": np.concatenate([pano, other], axis=0),
        "cropped-latitude": pano[h // 5: h - h // 5],
        "cropped-longitude": pano[:, : 3 * w // 4],
    }
