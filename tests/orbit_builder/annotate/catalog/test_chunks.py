"""builder/annotate/catalog/chunks.py: the chunk plan, checked against the frames annotate really decodes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orbit_builder.annotate.catalog.chunks import frame_range, plan_chunks
from orbit_builder.annotate.frames import iter_frames
from orbit_dataset.errors import InvalidInputError


@pytest.mark.parametrize("n, chunk", [(2000, 2000), (2001, 2000), (2100, 2000), (18000, 2000), (17, 8), (9, 8)])
def test_chunks_cover_the_range_once_without_overlap_and_evenly(n, chunk):
    chunks = plan_chunks("v", n, 30.0, chunk)
    assert len(chunks) == math.ceil(n / chunk)
    assert [c.first for c in chunks] == list(np.cumsum([0] + [c.n_frames for c in chunks[:-1]]))
    assert sum(c.n_frames for c in chunks) == n
    sizes = [c.n_frames for c in chunks]
    assert max(sizes) <= chunk and max(sizes) - min(sizes) <= 1
    assert [c.id for c in chunks] == [f"k{i:02d}" for i in range(len(chunks))]


def test_2100_frames_make_two_even_chunks_not_a_short_tail():
    assert [c.n_frames for c in plan_chunks("v", 2100, 30.0)] == [1050, 1050]


@pytest.mark.parametrize("start, end", [(0.0, None), (0.4, 3.1), (1.0, 2.0)])
def test_each_chunks_time_range_decodes_exactly_its_frames(start, end):
    url = "synthetic://c?seed=7&w=64&h=32&fps=6&frames=25&tags=none"
    chunks = plan_chunks("c", 25, 6.0, 8, start=start, end=end)
    a, b = frame_range(25, 6.0, start, end)
    got = []
    for c in chunks:
        times = [t for t, _ in iter_frames(url, None, c.start_s, c.end_s)]
        assert np.allclose(times, np.arange(c.first, c.first + c.n_frames) / 6.0)
        got += times
    assert np.allclose(got, np.arange(a, b) / 6.0)  # every frame of the range, once
    assert chunks[0].start_s == start and chunks[-1].end_s == end


def test_an_empty_range_has_no_chunk_and_a_too_short_chunk_length_is_refused():
    assert plan_chunks("v", 10, 6.0, 8, start=5.0) == []
    with pytest.raises(InvalidInputError, match="--chunk-frames"):
        plan_chunks("v", 100, 6.0, 4)
