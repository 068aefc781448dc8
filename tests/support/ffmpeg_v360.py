"""FFmpeg's own ``v360`` filter (PyAV's bundled FFmpeg) on one frame: the reference the
cubemap tests compare with (tests may import ``av`` directly; the library may not)."""

from __future__ import annotations

from fractions import Fraction

import av
import numpy as np


def v360(img: np.ndarray, args: str, fmt: str = "rgb24") -> np.ndarray:
    """Run ``v360=<args>`` on one frame (``fmt`` rgb24 or gray16le) and return the result."""
    h, w = img.shape[:2]
    graph = av.filter.Graph()
    src = graph.add_buffer(width=w, height=h, format=fmt, time_base=Fraction(1, 25))
    f = graph.add("v360", args)
    sink = graph.add("buffersink")
    src.link_to(f)
    f.link_to(sink)
    graph.configure()
    frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format=fmt)
    frame.pts = 0
    src.push(frame)
    return sink.pull().to_ndarray(format=fmt)


def ffmpeg_eac(frame: np.ndarray, face: int) -> np.ndarray:
    """FFmpeg's equirectangular -> EAC 3x2 (YouTube's layout) of one RGB frame, faces ``face`` px."""
    return v360(frame, f"input=e:output=eac:w={3 * face}:h={2 * face}")
