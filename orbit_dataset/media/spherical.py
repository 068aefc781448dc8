"""Spherical-video metadata of a file, read from its container boxes in pure Python (no decoding).

What is read (the first video track only):

* MP4 / MOV, Spherical Video V2 (``st3d`` and ``sv3d`` boxes inside the visual sample entry,
  ``stsd``): the stereo mode (``st3d``: 0 mono, 1 top-bottom, 2 left-right), the projection
  (``proj`` holding ``equi``, ``cbmp`` or ``mshp``) and, for ``equi``, the crop bounds (top,
  bottom, left, right as 0.32 fixed-point fractions of the frame cut away);
* MP4 / MOV, Spherical Video V1 (a ``uuid`` box ``ffcc8263-f855-4a93-8814-587a02521fdd`` in the
  track, holding GSpherical XML): ``ProjectionType``, ``StereoMode`` and the cropped area
  (``CroppedAreaImageWidthPixels`` ... ``FullPanoHeightPixels``);
* Matroska / WebM: the video track's ``StereoMode`` and ``Projection`` (``ProjectionType`` 0
  rectangular, 1 equirectangular, 2 cubemap, 3 mesh; for equirectangular the
  ``ProjectionPrivate`` crop bounds, as in ``equi``).

FFmpeg reads the same boxes into stream side data, which PyAV does not expose; hence this
reader. :func:`read_spherical_metadata` returns None when the file has none of them (most
files: the two real videos in ``../shared/data/real360`` have none).
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from pathlib import Path

#: The Spherical Video V1 uuid box's UUID.
SPHERICAL_V1_UUID = bytes.fromhex("ffcc8263f8554a938814587a02521fdd")
#: MP4 boxes that only hold other boxes, on the way to the sample entry.
_MP4_CONTAINERS = {b"moov", b"trak", b"mdia", b"minf", b"stbl"}
#: Bytes of a VisualSampleEntry before its child boxes (box header included).
_VISUAL_ENTRY_HEADER = 86
#: How much of a file is searched for Matroska track headers (they precede the clusters).
_MKV_HEAD_BYTES = 16 << 20

# Matroska element ids.
_EBML, _SEGMENT, _TRACKS, _TRACK_ENTRY, _TRACK_TYPE, _VIDEO, _CLUSTER = (
    0x1A45DFA3, 0x18538067, 0x1654AE6B, 0xAE, 0x83, 0xE0, 0x1F43B675)
_STEREO_MODE, _PROJECTION, _PROJECTION_TYPE, _PROJECTION_PRIVATE = 0x53B8, 0x7670, 0x7671, 0x7672

#: Matroska StereoMode values -> this module's stereo names.
_MKV_STEREO = {0: "mono", 1: "left-right", 11: "left-right", 2: "top-bottom", 3: "top-bottom"}
_MKV_PROJECTION = {0: "rectangular", 1: "equirectangular", 2: "cubemap", 3: "mesh"}
_ST3D = {0: "mono", 1: "top-bottom", 2: "left-right", 3: "stereo-custom"}


@dataclass(frozen=True)
class SphericalMetadata:
    """What a file's container says about its spherical layout.

    Attributes:
        projection: "equirectangular", "cubemap", "mesh", "rectangular" (a flat video), or
            another name as written (V1 XML), or None when only the stereo mode is given.
        stereo: "mono", "left-right" (side by side), "top-bottom", "stereo-custom", or None
            when not given.
        crop: (top, bottom, left, right) fractions of the full panorama cut away from the
            stored frame (all 0 for the whole sphere; VR180 cuts left = right = 0.25).
        box: where it was read: "sv3d", "st3d", "GSpherical" or "matroska".
    """

    projection: str | None
    stereo: str | None
    crop: tuple[float, float, float, float]
    box: str

    def to_dict(self) -> dict:
        return {"projection": self.projection, "stereo": self.stereo, "crop": list(self.crop), "box": self.box}


# ----------------------------------------------------------------------------- MP4


def _mp4_boxes(data: bytes, start: int, end: int):
    """(position, size, header length, type) of the boxes in data[start:end]."""
    pos = start
    while pos + 8 <= end:
        size, kind = struct.unpack(">I4s", data[pos:pos + 8])
        head = 8
        if size == 1:
            if pos + 16 > end:
                return
            size, head = struct.unpack(">Q", data[pos + 8:pos + 16])[0], 16
        elif size == 0:
            size = end - pos
        if size < head or pos + size > end:
            return  # truncated or not boxes at all
        yield pos, size, head, kind
        pos += size


def _mp4_top_level(path: Path) -> bytes | None:
    """The bytes of the ``moov`` box (read without loading ``mdat``), or None."""
    with open(path, "rb") as f:
        f.seek(0, 2)
        end = f.tell()
        pos = 0
        while pos + 8 <= end:
            f.seek(pos)
            head = f.read(16)
            if len(head) < 8:
                return None
            size, kind = struct.unpack(">I4s", head[:8])
            if size == 1 and len(head) == 16:
                size = struct.unpack(">Q", head[8:16])[0]
            elif size == 0:
                size = end - pos
            if size < 8 or not re.fullmatch(rb"[ -~]{4}", kind):
                return None
            if kind == b"moov":
                f.seek(pos)
                return f.read(size)
            pos += size
    return None


def _parse_equi(body: bytes) -> tuple[float, float, float, float]:
    top, bottom, left, right = struct.unpack(">IIII", body[4:20])
    return tuple(v / 2 ** 32 for v in (top, bottom, left, right))


def _sample_entry_metadata(data: bytes, pos: int, size: int) -> SphericalMetadata | None:
    stereo, projection, crop, box = None, None, (0.0, 0.0, 0.0, 0.0), None
    for cpos, csize, chead, ckind in _mp4_boxes(data, pos + _VISUAL_ENTRY_HEADER, pos + size):
        body = data[cpos + chead:cpos + csize]
        if ckind == b"st3d" and len(body) >= 5:
            stereo, box = _ST3D.get(body[4], f"st3d-{body[4]}"), box or "st3d"
        elif ckind == b"sv3d":
            box = "sv3d"
            for ppos, psize, phead, pkind in _mp4_boxes(data, cpos + chead, cpos + csize):
                if pkind != b"proj":
                    continue
                for qpos, qsize, qhead, qkind in _mp4_boxes(data, ppos + phead, ppos + psize):
                    qbody = data[qpos + qhead:qpos + qsize]
                    if qkind == b"equi" and len(qbody) >= 20:
                        projection, crop = "equirectangular", _parse_equi(qbody)
                    elif qkind == b"cbmp":
                        projection = "cubemap"
                    elif qkind in (b"mshp", b"mesh"):
                        projection = "mesh"
    if box is None:
        return None
    return SphericalMetadata(projection, stereo, crop, box)


def _xml_tag(xml: str, name: str) -> str | None:
    m = re.search(rf"<(?:\w+:)?{name}>\s*([^<]*?)\s*</(?:\w+:)?{name}>", xml)
    return m.group(1) if m else None


def _v1_metadata(xml: str) -> SphericalMetadata:
    projection = (_xml_tag(xml, "ProjectionType") or "").lower() or None
    stereo = (_xml_tag(xml, "StereoMode") or "mono").lower()
    crop = (0.0, 0.0, 0.0, 0.0)
    try:
        cw, ch = int(_xml_tag(xml, "CroppedAreaImageWidthPixels")), int(_xml_tag(xml, "CroppedAreaImageHeightPixels"))
        fw, fh = int(_xml_tag(xml, "FullPanoWidthPixels")), int(_xml_tag(xml, "FullPanoHeightPixels"))
        left, top = int(_xml_tag(xml, "CroppedAreaLeftPixels")), int(_xml_tag(xml, "CroppedAreaTopPixels"))
        if fw > 0 and fh > 0:
            crop = (top / fh, (fh - top - ch) / fh, left / fw, (fw - left - cw) / fw)
    except (TypeError, ValueError):
        pass  # no (complete) cropped-area tags: the whole panorama
    return SphericalMetadata(projection, stereo, crop, "GSpherical")


def _mp4_metadata(path: Path) -> SphericalMetadata | None:
    moov = _mp4_top_level(path)
    if moov is None:
        return None
    for tpos, tsize, thead, tkind in _mp4_boxes(moov, 8, len(moov)):
        if tkind != b"trak":
            continue
        video, found = False, None
        stack = [(tpos + thead, tpos + tsize)]
        while stack:
            start, end = stack.pop()
            for pos, size, head, kind in _mp4_boxes(moov, start, end):
                if kind in _MP4_CONTAINERS:
                    stack.append((pos + head, pos + size))
                elif kind == b"hdlr" and moov[pos + head + 8:pos + head + 12] == b"vide":
                    video = True
                elif kind == b"uuid" and moov[pos + head:pos + head + 16] == SPHERICAL_V1_UUID:
                    found = found or _v1_metadata(moov[pos + head + 16:pos + size].decode("utf-8", "replace"))
                elif kind == b"stsd":
                    body = pos + head + 8  # version, flags, entry count
                    for epos, esize, _, _ in _mp4_boxes(moov, body, pos + size):
                        found = _sample_entry_metadata(moov, epos, esize) or found
                        break  # the first sample entry describes the track
        if video:
            return found
    return None


# ----------------------------------------------------------------------------- Matroska


def _vint(data: bytes, pos: int, keep_marker: bool) -> tuple[int, int] | None:
    """(value, length) of the EBML variable-length integer at ``pos``; ids keep their marker bit."""
    if pos >= len(data):
        return None
    first = data[pos]
    length = 1
    while length <= 8 and not first & (0x80 >> (length - 1)):
        length += 1
    if length > 8 or pos + length > len(data):
        return None
    value = first if keep_marker else first & (0xFF >> length)
    for b in data[pos + 1:pos + length]:
        value = (value << 8) | b
    if not keep_marker and value == (1 << (7 * length)) - 1:
        value = -1  # unknown size
    return value, length


def _ebml(data: bytes, start: int, end: int):
    """(id, data start, data end) of the EBML elements in data[start:end]."""
    pos = start
    while pos < end:
        eid = _vint(data, pos, True)
        if eid is None:
            return
        size = _vint(data, pos + eid[1], False)
        if size is None:
            return
        body = pos + eid[1] + size[1]
        stop = end if size[0] < 0 else min(end, body + size[0])
        yield eid[0], body, stop
        if eid[0] == _CLUSTER:
            return  # the track headers come before the first cluster
        pos = stop


def _uint(data: bytes) -> int:
    return int.from_bytes(data, "big") if data else 0


def _mkv_metadata(path: Path) -> SphericalMetadata | None:
    with open(path, "rb") as f:
        data = f.read(_MKV_HEAD_BYTES)
    for eid, s, e in _ebml(data, 0, len(data)):
        if eid != _SEGMENT:
            continue
        for tid, ts, te in _ebml(data, s, e):
            if tid != _TRACKS:
                continue
            for nid, ns, ne in _ebml(data, ts, te):
                if nid != _TRACK_ENTRY:
                    continue
                children = {cid: (cs, ce) for cid, cs, ce in _ebml(data, ns, ne)}
                if _TRACK_TYPE not in children or _uint(data[slice(*children[_TRACK_TYPE])]) != 1:
                    continue
                if _VIDEO not in children:
                    return None
                video = {cid: (cs, ce) for cid, cs, ce in _ebml(data, *children[_VIDEO])}
                stereo = projection = None
                crop = (0.0, 0.0, 0.0, 0.0)
                if _STEREO_MODE in video:
                    mode = _uint(data[slice(*video[_STEREO_MODE])])
                    stereo = _MKV_STEREO.get(mode, f"matroska-stereo-{mode}")
                if _PROJECTION in video:
                    proj = {cid: (cs, ce) for cid, cs, ce in _ebml(data, *video[_PROJECTION])}
                    kind = _uint(data[slice(*proj[_PROJECTION_TYPE])]) if _PROJECTION_TYPE in proj else 0
                    projection = _MKV_PROJECTION.get(kind, f"matroska-projection-{kind}")
                    private = data[slice(*proj[_PROJECTION_PRIVATE])] if _PROJECTION_PRIVATE in proj else b""
                    if kind == 1 and len(private) >= 20:
                        crop = _parse_equi(private)
                if stereo is None and projection is None:
                    return None
                return SphericalMetadata(projection, stereo, crop, "matroska")
            return None
    return None


def read_spherical_metadata(path) -> SphericalMetadata | None:
    """The spherical metadata of the video file ``path`` (module docstring), or None if it has none.

    The container is told by its first bytes (an EBML header: Matroska/WebM; else ISO boxes).
    A file that is neither, or is damaged, gives None: the caller then tests the decoded frames.
    """
    p = Path(path)
    with open(p, "rb") as f:
        head = f.read(4)
    if len(head) == 4 and struct.unpack(">I", head)[0] == _EBML:
        return _mkv_metadata(p)
    return _mp4_metadata(p)
