"""Move an MP4's ``moov`` box in front of ``mdat`` ("faststart"), in pure Python, for tests.

:class:`orbit_dataset.media.video.VideoWriter` writes the index at the end (FFmpeg's default);
web hosts serve it first. The chunk offsets (``stco``/``co64`` in every ``trak``) are shifted
by the size of the moved box. Only what the test videos hold is handled (no fragmented MP4).
"""

from __future__ import annotations

import struct
from pathlib import Path

_CONTAINERS = {b"moov", b"trak", b"mdia", b"minf", b"stbl", b"edts", b"dinf"}


def _boxes(data: bytes, start: int, end: int):
    pos = start
    while pos + 8 <= end:
        size, kind = struct.unpack(">I4s", data[pos:pos + 8])
        head = 8
        if size == 1:
            size, head = struct.unpack(">Q", data[pos + 8:pos + 16])[0], 16
        elif size == 0:
            size = end - pos
        yield pos, size, head, kind
        pos += size


def _shift(moov: bytearray, start: int, end: int, delta: int) -> None:
    for pos, size, head, kind in list(_boxes(bytes(moov), start, end)):
        if kind in _CONTAINERS:
            _shift(moov, pos + head, pos + size, delta)
        elif kind in (b"stco", b"co64"):
            body = pos + head + 4  # version + flags
            (count,) = struct.unpack(">I", moov[body:body + 4])
            fmt, width = (">I", 4) if kind == b"stco" else (">Q", 8)
            for i in range(count):
                at = body + 4 + i * width
                (value,) = struct.unpack(fmt, moov[at:at + width])
                moov[at:at + width] = struct.pack(fmt, value + delta)


def faststart(src: Path, dest: Path) -> Path:
    """Write ``src`` to ``dest`` with its ``moov`` box moved before ``mdat``; returns ``dest``."""
    data = Path(src).read_bytes()
    boxes = list(_boxes(data, 0, len(data)))
    kinds = [k for _, _, _, k in boxes]
    if b"moov" not in kinds or b"mdat" not in kinds:
        raise ValueError(f"{src}: no moov or mdat box")
    moov_at = kinds.index(b"moov")
    mdat_at = kinds.index(b"mdat")
    if moov_at < mdat_at:
        Path(dest).write_bytes(data)
        return Path(dest)
    pos, size, _, _ = boxes[moov_at]
    moov = bytearray(data[pos:pos + size])
    if size > 0xFFFFFFFF:
        raise ValueError("moov too large for this helper")
    _shift(moov, 8, len(moov), len(moov))
    first = boxes[mdat_at][0]
    rest = b"".join(data[p:p + s] for i, (p, s, _, _) in enumerate(boxes) if i >= mdat_at and i != moov_at)
    Path(dest).write_bytes(data[:first] + bytes(moov) + rest)
    return Path(dest)
