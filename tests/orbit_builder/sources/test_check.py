"""orbit_builder.sources.check: a fetched source checked against release-like metadata made here.

Every source is a tiny synthetic video (256x128, 10 fps, 30 frames) rendered by the synthetic
world, decoded once; the release-like ``Source`` carries the fingerprints of those decoded
frames (as ``builder/author.py`` computes them). The variants (shifted, dropped, doubled,
resized, EAC, truncated) are made from the decoded frames by the test itself: the EAC one
with FFmpeg's own ``v360`` filter, not with our cubemap code.
"""

from __future__ import annotations

import dataclasses
import hashlib

import cv2
import numpy as np
import pytest

from orbit_builder.sources.check import (
    SourceCheck,
    _distances_text,
    check_source,
    projection_of,
    rate_drift,
    rate_usable,
)
from orbit_builder.sources.offset import OUTSIDE, SKIPPED, choose_offset
from orbit_dataset.errors import (
    ChecksumMismatchError,
    CorruptSourceError,
    FormatUnavailableError,
    OrbitFileNotFoundError,
    SourceMismatchError,
    WrongProjectionError,
)
from orbit_dataset.media.fingerprint import FLAT_FINGERPRINT, frame_fingerprint
from orbit_dataset.media.video import VideoReader, VideoWriter, probe
from orbit_dataset.release.model import Source
from orbit_dataset.synthetic.video import render_video
from tests.support.ffmpeg_v360 import ffmpeg_eac

# tags=speed: 12 m/s, so that frames a few tenths of a second apart look different to the
# 64-bit fingerprints (a walking-pace street at 256 px changes too little: 9 frames apart can match)
URL = "synthetic://check?seed=11&w=256&h=128&fps=10&frames=30&tags=speed"
OTHER = "synthetic://check?seed=12&w=256&h=128&fps=10&frames=30&tags=none"
FPS = 10
TIMES = (0.6, 1.0, 1.4, 1.9, 2.3)  # frames 6, 10, 14, 19, 23


def _decode(path) -> list[np.ndarray]:
    with VideoReader(path) as reader:
        return [f.data.copy() for f in reader.frames(format="rgb24")]


def _write(path, frames, fps=FPS):
    h, w = frames[0].shape[:2]
    with VideoWriter(path, w, h, fps) as writer:
        for f in frames:
            writer.write_rgb(f)
    return path


@pytest.fixture(scope="module")
def media(tmp_path_factory):
    d = tmp_path_factory.mktemp("sources")
    exact = d / "exact.mp4"
    render_video(URL, exact)
    frames = _decode(exact)
    assert len(frames) == 30
    source = Source(id="src-a", url=URL, license="CC0", attribution="test", projection="equirectangular",
                    width=256, height=128, fps=float(FPS), duration_s=3.0, fingerprint_times=TIMES,
                    fingerprints=tuple(frame_fingerprint(frames[round(t * FPS)]) for t in TIMES))
    other = d / "other.mp4"
    render_video(OTHER, other)
    return {"dir": d, "source": source, "frames": frames, "exact": exact, "other": other}


def _check(media, path, tmp_path, **kw):
    return check_source(media["source"], path, work_dir=tmp_path / "work", **kw)


def test_exact_file_passes_at_offset_zero(media, tmp_path):
    res = _check(media, media["exact"], tmp_path, needed_until_s=2.9)
    assert res.path == media["exact"] and res.projection == "equirectangular"
    assert (res.width, res.height, res.fps) == (256, 128, 10.0)
    assert res.time_offset_s == 0.0 and res.max_distance == 0 and res.warnings == []
    assert res.duration_s == pytest.approx(3.0, abs=0.11)
    assert SourceCheck.from_dict(res.to_dict()) == res
    assert not (tmp_path / "work").exists()  # nothing written for a plain equirectangular file


@pytest.mark.parametrize("shift", [3, -3])
def test_prepended_and_dropped_frames_give_the_offset_with_its_sign(media, tmp_path, shift):
    frames = media["frames"]
    shifted = [frames[0]] * shift + frames if shift > 0 else frames[-shift:]
    path = _write(tmp_path / "shifted.mp4", shifted)
    res = _check(media, path, tmp_path, needed_until_s=2.4)
    # download time = release time + offset: 3 frames prepended put frame t at t + 0.3 s.
    assert res.time_offset_s == pytest.approx(shift / FPS)
    assert res.max_distance <= 4 and any("time offset" in w for w in res.warnings)
    # The offset is what the frames say: the download's frame at t + offset is the release's frame at t.
    # Checked on the pixels: the closest original frame to each is the release's frame.
    with VideoReader(path) as reader:
        got = [f.data.astype(np.float32) for f in reader.frames_at([t + res.time_offset_s for t in TIMES])]
    closest = [int(np.argmin([np.abs(g - f).mean() for f in frames])) for g in got]
    assert closest == [round(t * FPS) for t in TIMES]


def test_a_download_missing_its_first_frames_with_a_fingerprint_at_zero(media, tmp_path):
    """The release's first fingerprint is often at t = 0 (authoring spreads them from the first
    frame): with three frames missing at the download's start, t = 0 - 0.3 s lies before the file.
    That fingerprint is skipped for the negative offsets (not failed), so -3 is still found; a
    clip that starts inside the missing part is refused."""
    frames = media["frames"]
    times = (0.0,) + TIMES
    source = dataclasses.replace(media["source"], fingerprint_times=times,
                                 fingerprints=tuple(frame_fingerprint(frames[round(t * FPS)]) for t in times))
    path = _write(tmp_path / "late.mp4", frames[3:])
    res = check_source(source, path, work_dir=tmp_path / "work", needed_until_s=2.4, needed_from_s=0.5)
    assert res.time_offset_s == pytest.approx(-0.3)
    with pytest.raises(FormatUnavailableError, match=r"starts 0\.300 s later.*0\.100 s") as info:
        check_source(source, path, work_dir=tmp_path / "work", needed_until_s=2.4, needed_from_s=0.1)
    assert info.value.status == "format-unavailable"


def test_shift_beyond_the_search_range_is_refused(media, tmp_path):
    # 15 frames (1.5 s) of a still frame first: far enough that no offset within +-5 frames lands
    # on similar-looking frames of this slowly changing street (a 9-frame shift once matched at -3)
    path = _write(tmp_path / "fifteen.mp4", [media["frames"][0]] * 15 + media["frames"])
    with pytest.raises(SourceMismatchError, match=r"t = 0\.600 s: \d+ bits") as info:
        _check(media, path, tmp_path, max_offset_frames=5)
    assert info.value.status == "mismatch" and info.value.source_id == "src-a"
    assert str(path) in str(info.value) and "delete" in str(info.value)
    # The same file within a wide enough search: +15 frames.
    assert _check(media, path, tmp_path, max_offset_frames=16).time_offset_s == pytest.approx(1.5)


def test_another_video_is_a_mismatch(media, tmp_path):
    with pytest.raises(SourceMismatchError, match="not the release's video") as info:
        _check(media, media["other"], tmp_path)
    assert type(info.value) is SourceMismatchError


def test_truncated_and_random_files_are_corrupt(media, tmp_path):
    data = media["exact"].read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    with pytest.raises(CorruptSourceError, match="delete") as info:
        _check(media, cut, tmp_path)
    assert info.value.status == "corrupt" and str(cut) in str(info.value)
    noise = tmp_path / "noise.mp4"
    noise.write_bytes(np.random.default_rng(0).integers(0, 256, 200_000, dtype=np.uint8).tobytes())
    with pytest.raises(CorruptSourceError, match="cannot be read as a video"):
        _check(media, noise, tmp_path)
    with pytest.raises(OrbitFileNotFoundError):
        _check(media, tmp_path / "absent.mp4", tmp_path)


def test_truncated_stream_that_still_opens_says_where_it_stops(media, tmp_path):
    # Matroska keeps playing up to the cut; its header still claims the full duration.
    mkv = _write(tmp_path / "full.mkv", media["frames"])
    assert probe(mkv).duration == pytest.approx(3.0, abs=0.11)
    data = mkv.read_bytes()
    cut = tmp_path / "cut.mkv"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    decodes_to = _decode_times(cut)
    assert 0.5 < decodes_to < 2.5  # evidence: the cut file really stops early
    with pytest.raises(CorruptSourceError, match="the container says 3.000 s") as info:
        _check(media, cut, tmp_path, needed_until_s=2.9)
    assert f"truncated at t = {decodes_to:.3f} s" in str(info.value)


def _decode_times(path) -> float:
    last = 0.0
    try:
        with VideoReader(path) as reader:
            for f in reader.frames(format="gray"):
                last = f.time
    except OSError:
        pass
    return last


def test_a_complete_but_short_video_is_format_unavailable(media, tmp_path):
    with pytest.raises(FormatUnavailableError, match=r"up to 5\.000 s") as info:
        _check(media, media["exact"], tmp_path, needed_until_s=5.0)
    assert info.value.status == "format-unavailable"


def test_eac_download_made_by_ffmpeg_is_converted_and_verified(media, tmp_path):
    face = 64  # EAC 192x128 -> equirectangular 256x128, the release's size
    eac = _write(tmp_path / "eac.mp4", [ffmpeg_eac(f, face) for f in media["frames"]])
    assert (probe(eac).width, probe(eac).height) == (192, 128)
    messages = []
    res = _check(media, eac, tmp_path, needed_until_s=2.9, progress=messages.append)
    assert res.projection == "eac-3x2" and (res.width, res.height) == (192, 128)
    assert res.path != eac and res.path.parent == tmp_path / "work"
    info = probe(res.path)
    assert (info.width, info.height) == (256, 128) and info.width == 2 * info.height
    assert res.time_offset_s == 0.0 and res.max_distance <= 10
    assert len(_decode(res.path)) == 30 and messages and "EAC" in messages[0]
    assert not [p for p in res.path.parent.iterdir() if p.name.endswith(".partial")]
    mtime = res.path.stat().st_mtime_ns
    again = _check(media, eac, tmp_path, needed_until_s=2.9, progress=messages.append)
    assert again.path == res.path and res.path.stat().st_mtime_ns == mtime  # converted once


def test_other_layouts_are_wrong_projection(media, tmp_path):
    strip = _write(tmp_path / "strip.mp4", [np.full((384, 64, 3), 120, np.uint8)] * 3)  # 1:6
    with pytest.raises(WrongProjectionError, match=r"64x384.*1:6") as info:
        _check(media, strip, tmp_path)
    assert info.value.status == "wrong-projection" and "3:2" in str(info.value) and "2:1" in str(info.value)


def test_any_stored_size_of_the_sphere_is_equirectangular(media, tmp_path):
    """A release's source stored 16:9-stretched (or 640 x 322): a file of that ratio is the release's
    projection as declared; a download stretched to another ratio of the whole sphere is accepted
    (its frames show the whole sphere; the fingerprints still match: they are of the whole frame);
    the front half of the sphere (VR180-like, 1:1 here) is refused naming what its frames show."""
    stretched = [cv2.resize(f, (256, 144), interpolation=cv2.INTER_AREA) for f in media["frames"]]
    path = _write(tmp_path / "wide.mp4", stretched)
    wide = dataclasses.replace(media["source"], width=256, height=144)
    res = check_source(wide, path, work_dir=tmp_path / "work", needed_until_s=2.9)
    assert res.projection == "equirectangular" and (res.width, res.height) == (256, 144) and res.warnings == []
    assert projection_of(640, 322, (640, 322)) == "equirectangular" and projection_of(640, 322) is None
    res = _check(media, path, tmp_path, needed_until_s=2.9)  # the 2:1 release, the 16:9 download
    assert res.projection == "equirectangular" and res.max_distance <= 10
    assert any("resolution 256x144 differs" in w for w in res.warnings)
    front = _write(tmp_path / "front.mp4", [np.ascontiguousarray(f[:, 64:192]) for f in media["frames"]])
    with pytest.raises(WrongProjectionError, match=r"128x128.*left and right edges do not continue"):
        _check(media, front, tmp_path)


def test_frame_rates(media, tmp_path):
    doubled = [f for f in media["frames"] for _ in range(2)]
    res = _check(media, _write(tmp_path / "x2.mp4", doubled, fps=2 * FPS), tmp_path, needed_until_s=2.9)
    assert res.fps == 20.0 and res.time_offset_s == 0.0 and res.max_distance <= 4
    src30 = dataclasses.replace(media["source"], fps=30.0)
    at25 = _write(tmp_path / "x25.mp4", media["frames"][:10], fps=25)
    with pytest.raises(FormatUnavailableError, match=r"25 frames/s.*30 frames/s"):
        check_source(src30, at25, work_dir=tmp_path / "w")
    assert rate_usable(30000 / 1001, 29.97, 3600.0)          # metadata rounding
    assert rate_usable(29.97, 30.0, 10.0) and not rate_usable(29.97, 30.0, 60.0)  # drift 10 ms vs 60 ms
    assert rate_usable(60.0, 30.0, 3600.0) and not rate_usable(15.0, 30.0, 1.0)
    assert rate_drift(25.0, 30.0, 1.0)[0] == 1 and rate_drift(25.0, 30.0, 1.0)[1] == pytest.approx(1 / 6)


def test_other_resolution_is_a_warning(media, tmp_path):
    half = [cv2.resize(f, (128, 64), interpolation=cv2.INTER_AREA) for f in media["frames"]]
    res = _check(media, _write(tmp_path / "half.mp4", half), tmp_path, needed_until_s=2.9)
    assert (res.width, res.height) == (128, 64) and res.time_offset_s == 0.0
    assert any("128x64 differs from the release's 256x128" in w for w in res.warnings)


def test_checksum(media, tmp_path):
    digest = hashlib.sha256(media["exact"].read_bytes()).hexdigest()
    ok = dataclasses.replace(media["source"], sha256=digest.upper())
    assert check_source(ok, media["exact"], work_dir=tmp_path).time_offset_s == 0.0
    bad = dataclasses.replace(media["source"], sha256="0" * 64)
    with pytest.raises(ChecksumMismatchError, match=digest) as info:
        check_source(bad, media["exact"], work_dir=tmp_path)
    assert info.value.status == "checksum-mismatch"


# ----------------------------------------------------------------------------- the offset rule on its own

A, B = "f0f0f0f0f0f0f0f0", "0f0f0f0f0f0f0f0f"  # 64 bits apart


def _flip(fp: str, bits: int) -> str:
    return f"{int(fp, 16) ^ ((1 << bits) - 1):016x}"


def test_choose_offset_rules():
    exp = [A, B, A]
    # Offset 0 matches, +1 is no better by more than the margin: keep 0.
    m = {k: [_flip(x, 2) for x in exp] for k in range(-3, 4)}
    m[0] = [_flip(x, 1) for x in exp]
    assert choose_offset(exp, m, 2).offset == 0
    # A clearly better non-zero offset wins even though 0 also matches.
    m[2] = list(exp)
    m[0] = [_flip(x, 4) for x in exp]
    assert choose_offset(exp, m, 2).offset == 2
    # Equal best totals at -2 and +2: ambiguous, refused.
    m[-2] = list(exp)
    res = choose_offset(exp, m, 2)
    assert res.offset is None and res.problem == "ambiguous" and "[-2, 2]" in res.detail
    # Adjacent tie: the smaller |k|.
    m[-2] = [_flip(x, 2) for x in exp]
    m[1] = list(exp)
    assert choose_offset(exp, m, 2).offset == 1
    # Best at the edge and still falling beyond it: refused.
    m = {k: [_flip(x, max(0, 9 - 3 * k)) for x in exp] for k in range(-3, 4)}
    res = choose_offset(exp, m, 2)
    assert res.offset is None and res.problem == "beyond-range"
    # Flat expected frames match anything; all flat: offset 0.
    assert choose_offset([FLAT_FINGERPRINT] * 2, {0: [A, B], 1: [B, A]}, 1).offset == 0
    # Missing frames at an offset make it unusable, not a match.
    res = choose_offset(exp, {0: [None, B, A], 1: [A, B, None]}, 1)
    assert res.offset is None and res.problem == "mismatch"


def test_skipped_fingerprints_are_never_shown_as_perfect_matches(media, tmp_path):
    # A release fingerprint at t = 0 lies before the file's start at every negative offset.
    # The distances of such an offset must say "skipped", never "0 bits" (which reads as a match).
    exp = [A, B, A]
    m = {k: [OUTSIDE if k < 0 else _flip(A, 30), _flip(B, 30), _flip(A, 30)] for k in range(-2, 3)}
    res = choose_offset(exp, m, 1)
    assert res.offset is None and res.problem == "mismatch"
    assert list(res.distances[-1]) == [SKIPPED, 30, 30]  # not 0 for the skipped one
    assert res.totals[-1] == round(60 * 3 / 2)  # scaled from the two it could compare
    wrong = tmp_path / "wrong.mp4"
    _write(wrong, list(reversed(media["frames"])))
    with pytest.raises(SourceMismatchError) as info:
        _check(media, wrong, tmp_path, max_offset_frames=2)
    text = str(info.value)
    assert "\n" in text and all(len(line) < 400 for line in text.splitlines())  # one finding per line
    shown = _distances_text((0.0, 0.6, 1.0), res.distances[-1])
    assert shown == "t = 0.000 s: skipped (before the file's start), t = 0.600 s: 30 bits, t = 1.000 s: 30 bits"
