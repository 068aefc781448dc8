"""builder/annotate/catalog/plan.py: the --plan model (the packing, the scaling, a catalogue's plan)."""

from __future__ import annotations

import pytest

from orbit_builder.annotate.catalog import plan
from orbit_builder.annotate.config import AnnotateConfig

RATES = {"source_frames": (0.1, 0, 0), "features": (0.2, 1, 1), "mapping": (0.3, 0, 1), "registration": (0.4, 1, 0),
         "cross_validation": (0.5, 1, 1)}


def test_makespan_packs_longest_first():
    assert plan.makespan([3, 3, 2, 2, 2], 2) == 7  # LPT: {3, 2, 2} and {3, 2}
    assert plan.makespan([5, 1, 1], 64) == 5
    assert plan.makespan([1] * 10, 1) == 10
    assert plan.makespan([], 4) == 0


def test_seconds_per_frame_scale_with_sift_pixels_and_keyframes():
    ref = plan.seconds_per_frame(AnnotateConfig(face_size=256, stride=3), RATES)
    assert ref["total"] == pytest.approx(1.5)
    # 512 px faces are not upsampled: the same SIFT pixels as 256 px upsampled
    assert plan.seconds_per_frame(AnnotateConfig(face_size=512, stride=3), RATES)["total"] == pytest.approx(1.5)
    big = plan.seconds_per_frame(AnnotateConfig(face_size=768, stride=6, cross_validation=False), RATES)
    px = (768 / 512) ** 2
    assert big["features"] == pytest.approx(0.2 * px / 2) and big["mapping"] == pytest.approx(0.15)
    assert big["registration"] == pytest.approx(0.4 * px) and big["cross_validation"] == 0


def test_a_catalogues_plan_counts_frames_and_chunks(tmp_path, monkeypatch):
    monkeypatch.setattr(plan, "CHUNK_OVERHEAD_S", 10.0)
    cat = tmp_path / "c.csv"
    cat.write_text("video,end,name\n"
                   "synthetic://a?seed=1&w=64&h=32&fps=6&frames=30&tags=none,,a\n"
                   "synthetic://b?seed=2&w=64&h=32&fps=6&frames=30&tags=none,2.5,b\n"
                   "https://example.org/v.mp4,,c\n")
    p = plan.plan_catalogue(cat, AnnotateConfig(face_size=256, stride=3), chunk_frames=10, cores=(1, 2, 64),
                            rates=RATES)
    assert [(v.n_frames, v.chunk_frames) for v in p.videos] == [(30, (10, 10, 10)), (15, (8, 7)), (None, None)]
    per_chunk = [n * 1.5 + 10 for n in (10, 10, 10, 8, 7)]
    assert p.hours[1] == pytest.approx(sum(per_chunk) / 3600)
    assert p.hours[64] == pytest.approx(25 / 3600)
    text = p.text()
    assert "45 frames in 5 chunks of 2 videos (1 of unknown length left out)" in text and "64 cores" in text


def test_predict_uniform_is_the_plan_of_equal_videos():
    h = plan.predict_uniform(3, 25, AnnotateConfig(face_size=256, stride=3), chunk_frames=10, cores=(1, 9),
                             rates=RATES)
    per_chunk = [n * 1.5 + plan.CHUNK_OVERHEAD_S for n in (9, 8, 8)]
    assert h[1] == pytest.approx(3 * sum(per_chunk) / 3600) and h[9] == pytest.approx(max(per_chunk) / 3600)
