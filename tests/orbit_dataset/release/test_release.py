"""orbit_dataset.release: the schema, round trips, and every validation rule with a bad release.

Each rule has its own error class; each message names where (release / source /
clip id), the field, the bad value and the fix.
"""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from orbit_dataset import errors as E
from orbit_dataset.geometry.rotations import rotation_from_ypr
from orbit_dataset.release.io import (
    embedded_releases,
    format_summary,
    load_release,
    release_summary,
    write_release,
)
from orbit_dataset.release.model import Clip, Release, Source
from orbit_dataset.release.schema import (
    CHALLENGE_TAGS,
    CLIP_COLUMNS,
    SCHEMA_VERSION,
    SOURCE_COLUMNS,
    id_problem,
    suggest_id,
    url_kind,
)
from orbit_dataset.synthetic import trajectory
from orbit_dataset.views.motion import MODES
from orbit_dataset.views.sampler import sample_clip_spec, synthesize
from tests.support.paths import REPO

URL = "synthetic://rel?seed=5&w=256&h=128&fps=30&frames=60&tags=crowd,light"
FP = "0123456789abcdef"
T, W = trajectory(URL)


def _source(**kw) -> Source:
    base = dict(id="street", url=URL, license="CC0-1.0", attribution="orbit-dataset synthetic world",
                projection="equirectangular", width=256, height=128, fps=30.0, duration_s=2.0,
                fingerprint_times=(0.0, 1.0), fingerprints=(FP, "fedcba9876543210"))
    base.update(kw)
    return Source(**base)


def _clip(k: int = 0, n: int = 40, start: int = 0, **kw) -> Clip:
    spec = sample_clip_spec(100 + k, n, 30.0, mode=MODES[k % len(MODES)])
    base = dict(id=f"clip-{k}", source_id="street", split="test", source_times=T[start:start + n],
                world_from_rig=W[start:start + n], scale_factor=1.0, rotation=spec.to_dict(),
                trajectory_hash=synthesize(spec).hash, tags=("crowd", "light"),
                frame_fingerprints=tuple(f"{(i * 7919) % 2**64:016x}" for i in range(n)), fps=30.0)
    base.update(kw)
    return Clip(**base)


def _release(sources=None, clips=None, **kw) -> Release:
    base = dict(name="test-rel", version="1.0.0", schema_version=SCHEMA_VERSION, description="A test release.",
                citation="@misc{orbit}", tag_vocabulary=CHALLENGE_TAGS,
                sources=[_source()] if sources is None else sources,
                clips=[_clip(0), _clip(1, n=30, start=20)] if clips is None else clips,
                provenance={"tool": "tests"})
    base.update(kw)
    return Release(**base)


def _expect(cls, build, *fragments):
    """``build()`` raises exactly ``cls``; its message holds every fragment and a fix."""
    with pytest.raises(E.ReleaseError) as info:
        build()
    assert type(info.value) is cls, f"expected {cls.__name__}, got {type(info.value).__name__}: {info.value}"
    msg = str(info.value)
    for fragment in fragments:
        assert fragment in msg, f"{fragment!r} not in {msg!r}"
    assert "Fix:" in msg and info.value.fix
    return info.value


@pytest.fixture()
def folder(tmp_path):
    return write_release(_release(), tmp_path / "rel")


# ----------------------------------------------------------------------------- round trip


def test_round_trip_is_exact(folder):
    rel = _release()
    back = load_release(folder)
    assert back.fingerprint() == rel.fingerprint()
    assert back.clips == rel.clips and back.sources == rel.sources
    assert back.provenance == {"tool": "tests"}
    c = back.clip("clip-1")
    assert c.world_from_rig.dtype == np.float64 and c.world_from_rig.shape == (30, 4, 4)
    np.testing.assert_array_equal(c.world_from_rig, W[20:50])  # float64, bit exact
    np.testing.assert_array_equal(c.source_times, T[20:50])
    assert not c.world_from_rig.flags.writeable
    assert sorted(p.name for p in folder.iterdir()) == ["SUMMARY.md", "clips.parquet", "release.json",
                                                        "sources.parquet"]
    meta = json.loads((folder / "release.json").read_text())
    assert meta["schema_version"] == SCHEMA_VERSION and meta["content_fingerprint"] == rel.fingerprint()
    assert meta["counts"] == {"sources": 1, "clips": 2, "frames": 70}


def test_write_is_deterministic_and_atomic(tmp_path):
    a = write_release(_release(), tmp_path / "a")
    b = write_release(_release(), tmp_path / "b")
    for name in ("sources.parquet", "clips.parquet", "release.json", "SUMMARY.md"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    with pytest.raises(E.ReleaseExistsError, match="overwrite=True"):
        write_release(_release(), a)
    write_release(_release(description="changed"), a, overwrite=True)
    assert load_release(a).description == "changed"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary folders left
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(E.ReleaseExistsError, match="not a release folder"):
        write_release(_release(), tmp_path / "other", overwrite=True)


def test_parquet_columns_are_documented(folder):
    assert pq.read_schema(folder / "sources.parquet").names == list(SOURCE_COLUMNS)
    schema = pq.read_schema(folder / "clips.parquet")
    assert schema.names == list(CLIP_COLUMNS)
    assert schema.metadata[b"orbit.schema_version"] == str(SCHEMA_VERSION).encode()
    table = pq.read_table(folder / "clips.parquet")
    row = table.slice(0, 1).to_pylist()[0]
    assert row["mode"] == MODES[0] and row["n_frames"] == 40 and len(row["world_from_rig"]) == 12 * 40
    assert json.loads(row["rotation_spec"])["seed"] == row["rotation_seed"] == 100


def test_derived_clip_fields():
    c = _clip(3, n=40)
    spec = c.spec
    assert (c.mode, c.noise, c.hfov_deg, c.width, c.height) == (
        "waypoints", spec.noise_level, spec.hfov_deg, spec.width, spec.height)
    assert c.orientation == ("portrait" if spec.height > spec.width else "landscape")
    assert c.n_frames == 40 and c.seed == 103 and c.base_face == "front"
    np.testing.assert_allclose(c.timestamps, np.arange(40) / 30.0)
    assert c.source_start_s == T[0] and c.source_end_s == T[39]
    np.testing.assert_allclose(c.K, spec.K)
    r = c.rig_from_view()
    np.testing.assert_allclose(r, synthesize(spec).rig_from_view)
    wfc = c.world_from_camera()
    np.testing.assert_allclose(wfc[:, :3, :3], W[:40, :3, :3] @ r, atol=1e-12)
    np.testing.assert_allclose(wfc[:, :3, 3], W[:40, :3, 3])  # views share the rig centre


def test_rig_from_view_refuses_a_drifted_trajectory():
    c = _clip(0, trajectory_hash="0" * 64)
    with pytest.raises(E.TrajectoryMismatchError):
        c.rig_from_view()
    rel = _release(clips=[c])  # the hash format is fine: only verification catches it
    with pytest.raises(E.TrajectoryMismatchError):
        rel.validate(verify_trajectories=True)


def test_select_and_lookup():
    clips = [_clip(0, tags=("crowd",)), _clip(1, tags=("light",)), _clip(2, tags=(), split="train")]
    rel = _release(clips=clips)
    assert [c.id for c in rel.select(challenges=["crowd", "light"])] == ["clip-0", "clip-1"]
    assert [c.id for c in rel.select("light")] == ["clip-1"]
    assert [c.id for c in rel.select(split="train")] == ["clip-2"]
    assert [c.id for c in rel.select(clip_ids=["clip-2", "clip-0"])] == ["clip-0", "clip-2"]
    assert len(rel.select()) == 3
    with pytest.raises(E.UnknownTagError, match="night"):
        rel.select(challenges=["night"])
    with pytest.raises(E.ReleaseLookupError, match="nope"):
        rel.select(clip_ids=["nope"])
    with pytest.raises(E.ReleaseLookupError, match="clip-0, clip-1, clip-2"):
        rel.clip("nope")
    assert rel.source("street").url_kind == "synthetic"
    with pytest.raises(E.ReleaseLookupError):
        rel.source("nope")


def test_summary_counts():
    rel = _release(clips=[_clip(k, tags=(("crowd",), ("light",), ())[k % 3]) for k in range(6)])
    s = release_summary(rel)
    assert s["clips"] == 6 and s["frames"] == 240 and s["sources"] == 1
    assert s["per_mode"] == {m: 1 for m in MODES}
    assert s["per_tag"]["crowd"] == 2 and s["per_tag"]["speed"] == 0 and s["untagged"] == 2
    assert sum(s["per_noise"].values()) == sum(s["per_format"].values()) == 6
    text = format_summary(rel)
    assert "## Clips per challenge tag" in text and "| orbit | 1 |" in text and "clip-5" in text


def test_extended_vocabulary_is_allowed():
    rel = _release(tag_vocabulary=CHALLENGE_TAGS + ("night-rain",), clips=[_clip(0, tags=("night-rain", "crowd"))])
    assert rel.select("night-rain")[0].id == "clip-0"


@pytest.mark.parametrize("url, kind", [
    ("https://example.org/videos/a.mp4", "https"),
    ("https://www.youtube.com/watch?v=dQw4w9WgXcQ", "youtube"),
    ("https://youtu.be/dQw4w9WgXcQ", "youtube"),
    ("youtube://dQw4w9WgXcQ", "youtube"),
    ("hf://datasets/org/orbit-sources/v/a.mp4", "hf"),
    ("hf://org/repo/a.mp4", "hf"),
    ("file:///data/a.mp4", "file"),
    ("file://videos/a.mp4", "file"),
    (URL, "synthetic"),
])
def test_url_kinds(url, kind):
    assert url_kind(url) == kind


def test_ids():
    for good in ("mini", "clip-001", "a.b_c-d", "0" * 64):
        assert id_problem(good) is None
    for bad in ("", "Clip", "a b", "a/b", "a\\b", "..", "a..b", "-a", "con", "nul.txt", "a.", "x" * 65, 7):
        assert id_problem(bad), bad
    assert id_problem(suggest_id("My Clip/01")) is None and suggest_id("My Clip/01") == "my-clip-01"


# ----------------------------------------------------------------------------- rules, in memory

RULES = [
    # (case, build, error, fragments)
    ("schema version", lambda: _release(schema_version=2), E.SchemaVersionError, ["schema_version", "2", "upgrade"]),
    ("release name", lambda: _release(name="My Release"), E.UnsafeIdError, ["release 'My Release'", "name"]),
    ("release version", lambda: _release(version="one point oh"), E.FieldValueError, ["version"]),
    ("clip id traversal", lambda: _release(clips=[_clip(0, id="../evil")]), E.UnsafeIdError,
     ["clip '../evil'", "id", "'../evil'"]),
    ("clip id dots", lambda: _release(clips=[_clip(0, id="a..b")]), E.UnsafeIdError, ["'a..b'", "'..'"]),
    ("clip id case", lambda: _release(clips=[_clip(0, id="Clip-0")]), E.UnsafeIdError, ["'clip-0'"]),
    ("clip id device", lambda: _release(clips=[_clip(0, id="aux")]), E.UnsafeIdError, ["Windows"]),
    ("source id slash", lambda: _release(sources=[_source(id="a/b")], clips=[_clip(0, source_id="a/b")]),
     E.UnsafeIdError, ["source 'a/b'", "id"]),
    ("split", lambda: _release(clips=[_clip(0, split="Test Set")]), E.UnsafeIdError, ["split", "'Test Set'"]),
    ("duplicate clip", lambda: _release(clips=[_clip(0), _clip(1, id="clip-0")]), E.DuplicateIdError,
     ["clip id", "'clip-0'"]),
    ("duplicate source", lambda: _release(sources=[_source(), _source()]), E.DuplicateIdError,
     ["source id", "'street'"]),
    ("nan time", lambda: _release(clips=[_clip(0, source_times=np.r_[T[:39], np.nan])]), E.NonFiniteValueError,
     ["clip 'clip-0'", "source_times[39]", "nan"]),
    ("inf pose", lambda: _release(clips=[_clip(0, world_from_rig=_with(W[:40], (5, 0, 3), np.inf))]),
     E.NonFiniteValueError, ["world_from_rig[5]", "inf"]),
    ("nan fps", lambda: _release(clips=[_clip(0, fps=float("nan"))]), E.NonFiniteValueError, ["fps", "nan"]),
    ("inf scale", lambda: _release(clips=[_clip(0, scale_factor=float("inf"))]), E.NonFiniteValueError,
     ["scale_factor"]),
    ("nan source fps", lambda: _release(sources=[_source(fps=float("nan"))]), E.NonFiniteValueError,
     ["source 'street'", "fps"]),
    ("scaled rotation", lambda: _release(clips=[_clip(0, world_from_rig=_scaled(W[:40], 7, 1.01))]),
     E.NotOrthonormalError, ["world_from_rig[7] rotation", "nearest_rotation"]),
    ("reflection", lambda: _release(clips=[_clip(0, world_from_rig=_reflected(W[:40], 3))]),
     E.NotOrthonormalError, ["world_from_rig[3]", "det"]),
    ("last row", lambda: _release(clips=[_clip(0, world_from_rig=_with(W[:40], (2, 3, 0), 0.5))]),
     E.NotOrthonormalError, ["world_from_rig[2] last row", "(0, 0, 0, 1)"]),
    ("decreasing time", lambda: _release(clips=[_clip(0, source_times=_swap(T[:40], 10))]), E.TimestampError,
     ["source_times[11]", "strictly increasing"]),
    ("repeated time", lambda: _release(clips=[_clip(0, source_times=_with(T[:40], (11,), T[10]))]),
     E.TimestampError, ["source_times[11]", "strictly increasing"]),
    ("time past source", lambda: _release(clips=[_clip(0, source_times=T[:40] + 1.9)]), E.TimestampError,
     ["outside the source's timeline", "duration_s"]),
    ("negative time", lambda: _release(clips=[_clip(0, source_times=T[:40] - 0.5)]), E.TimestampError,
     ["-0.5", "outside"]),
    ("fingerprint times", lambda: _release(sources=[_source(fingerprint_times=(1.0, 0.5))]), E.TimestampError,
     ["source 'street'", "fingerprint_times[1]"]),
    ("poses count", lambda: _release(clips=[_clip(0, world_from_rig=W[:39])]), E.FrameCountError,
     ["39 poses", "40 source_times"]),
    ("fingerprints count", lambda: _release(clips=[_clip(0, frame_fingerprints=(FP,) * 41)]), E.FrameCountError,
     ["frame_fingerprints", "41 fingerprints"]),
    ("spec frames", lambda: _release(clips=[_clip(0, n=40, rotation=sample_clip_spec(1, 50, 30.0).to_dict())]),
     E.FrameCountError, ["rotation.n_frames", "50"]),
    ("one frame", lambda: _release(clips=[_clip(0, source_times=T[:1], world_from_rig=W[:1],
                                                frame_fingerprints=(FP,))]), E.FrameCountError, ["1 frame(s)", "at least 2"]),
    ("unknown tag", lambda: _release(clips=[_clip(0, tags=("crowd", "night"))]), E.UnknownTagError,
     ["clip 'clip-0'", "tags", "'night'", "tag_vocabulary"]),
    ("bad vocabulary", lambda: _release(tag_vocabulary=("crowd", "Night Rain")), E.UnknownTagError,
     ["tag_vocabulary", "'Night Rain'"]),
    ("repeated vocabulary", lambda: _release(tag_vocabulary=CHALLENGE_TAGS + ("crowd",)), E.UnknownTagError,
     ["'crowd'", "more than once"]),
    ("unknown source", lambda: _release(clips=[_clip(0, source_id="elsewhere")]), E.UnknownSourceError,
     ["clip 'clip-0'", "source_id", "'elsewhere'", "street"]),
    ("ftp url", lambda: _release(sources=[_source(url="ftp://host/a.mp4")]), E.SourceURLError,
     ["source 'street'", "url", "ftp", "https://"]),
    ("http url", lambda: _release(sources=[_source(url="http://host/a.mp4")]), E.SourceURLError, ["https"]),
    ("youtube id", lambda: _release(sources=[_source(url="https://www.youtube.com/watch?v=short")]),
     E.SourceURLError, ["11-character"]),
    ("synthetic url", lambda: _release(sources=[_source(url="synthetic://rel?seed=5")]), E.SourceURLError,
     ["lacks required key"]),
    ("no scheme", lambda: _release(sources=[_source(url="videos/a.mp4")]), E.SourceURLError, ["no scheme"]),
    ("bad fingerprint", lambda: _release(clips=[_clip(0, frame_fingerprints=("XYZ",) * 40)]),
     E.FingerprintFormatError, ["frame_fingerprints[0]", "'XYZ'", "16 lower-case hex"]),
    ("source fingerprint", lambda: _release(sources=[_source(fingerprints=(FP, "0123"))]),
     E.FingerprintFormatError, ["fingerprints[1]", "'0123'"]),
    ("source fingerprint count", lambda: _release(sources=[_source(fingerprints=(FP,))]),
     E.FingerprintFormatError, ["1 fingerprints", "2 fingerprint_times"]),
    ("no source fingerprint", lambda: _release(sources=[_source(fingerprints=(), fingerprint_times=())]),
     E.FingerprintFormatError, ["at least one time"]),
    ("sampler version", lambda: _release(clips=[_clip(0, rotation={**_clip(0).rotation, "sampler_version": 9})]),
     E.RotationSpecError, ["rotation", "sampler_version 9"]),
    ("spec key", lambda: _release(clips=[_clip(0, rotation=_without(_clip(0).rotation, "hfov_deg"))]),
     E.RotationSpecError, ["missing keys ['hfov_deg']"]),
    ("spec fps", lambda: _release(clips=[_clip(0, fps=25.0)]), E.RotationSpecError, ["rotation.fps", "25.0"]),
    ("hash format", lambda: _release(clips=[_clip(0, trajectory_hash="abc")]), E.RotationSpecError,
     ["trajectory_hash", "'abc'"]),
    ("projection", lambda: _release(sources=[_source(projection="cubemap")]), E.FieldValueError,
     ["projection", "'cubemap'"]),
    ("tiny size", lambda: _release(sources=[_source(url="file:///a.mp4", height=1)]), E.FieldValueError,
     ["height", "1", "below 2 pixels", "any W x H"]),
    ("synthetic mismatch", lambda: _release(sources=[_source(fps=25.0)]), E.FieldValueError,
     ["fps", "25.0", "synthetic URL"]),
    ("zero fps", lambda: _release(clips=[_clip(0, fps=0.0)]), E.FieldValueError, ["fps", "> 0"]),
    ("negative scale", lambda: _release(clips=[_clip(0, scale_factor=-1.0)]), E.FieldValueError, ["scale_factor"]),
    ("no licence", lambda: _release(sources=[_source(license=" ")]), E.FieldValueError, ["license"]),
    ("sha256", lambda: _release(sources=[_source(sha256="123")]), E.FieldValueError, ["sha256", "'123'"]),
    ("repeated tag", lambda: _release(clips=[_clip(0, tags=("crowd", "crowd"))]), E.FieldValueError,
     ["tags", "more than once"]),
    ("no clips", lambda: Release("r", "1", 1, "", "", CHALLENGE_TAGS, [_source()], ()), E.FieldValueError,
     ["clips", "at least one clip"]),
]


def _with(a, index, value):
    a = np.array(a, dtype=np.float64)
    a[index] = value
    return a


def _scaled(poses, k, s):
    p = np.array(poses)
    p[k, :3, :3] *= s
    return p


def _reflected(poses, k):
    p = np.array(poses)
    p[k, :3, 0] *= -1
    return p


def _swap(t, k):
    t = np.array(t)
    t[k], t[k + 1] = t[k + 1], t[k]
    return t


def _without(d, key):
    d = dict(d)
    d.pop(key)
    return d


@pytest.mark.parametrize("case, build, error, fragments", RULES, ids=[r[0] for r in RULES])
def test_rule(case, build, error, fragments):
    exc = _expect(error, build, *fragments)
    assert exc.where and exc.field


def test_every_rule_has_its_own_error_class():
    classes = {r[2] for r in RULES}
    expected = {E.SchemaVersionError, E.UnsafeIdError, E.DuplicateIdError, E.NonFiniteValueError,
                E.NotOrthonormalError, E.TimestampError, E.FrameCountError, E.UnknownTagError,
                E.UnknownSourceError, E.SourceURLError, E.FingerprintFormatError, E.RotationSpecError,
                E.FieldValueError}
    assert classes == expected
    assert all(issubclass(c, E.ReleaseError) and issubclass(c, ValueError) for c in classes)


# ----------------------------------------------------------------------------- rules, on disk


def _tamper(folder, file, column, values, type_=None):
    path = folder / file
    table = pq.read_table(path)
    i = table.column_names.index(column)
    field = table.schema.field(column) if type_ is None else pa.field(column, type_)
    table = table.set_column(i, field, pa.array(values, type=field.type))
    pq.write_table(table, path)


def _meta(folder, **changes):
    path = folder / "release.json"
    meta = json.loads(path.read_text())
    meta.update(changes)
    path.write_text(json.dumps(meta))


def test_disk_schema_version_is_checked_first(folder):
    _meta(folder, schema_version=7)
    _tamper(folder, "clips.parquet", "tags", [["bogus"], ["bogus"]])  # would fail later; the version wins
    _expect(E.SchemaVersionError, lambda: load_release(folder), "schema_version = 7", "upgrade orbit-dataset")


def test_disk_unknown_tag(folder):
    _tamper(folder, "clips.parquet", "tags", [["crowd"], ["crowd", "bogus"]])
    _expect(E.UnknownTagError, lambda: load_release(folder), "clip 'clip-1'", "'bogus'")


def test_disk_unsafe_id(folder):
    _tamper(folder, "clips.parquet", "id", ["clip-0", "../../etc"])
    _expect(E.UnsafeIdError, lambda: load_release(folder), "'../../etc'")


def test_disk_pose_count(folder):
    table = pq.read_table(folder / "clips.parquet")
    poses = table.column("world_from_rig").to_pylist()
    _tamper(folder, "clips.parquet", "world_from_rig", [poses[0][:-12], poses[1]])
    _expect(E.FrameCountError, lambda: load_release(folder), "clip 'clip-0'", "468 values", "40 source_times")


def test_disk_non_orthonormal(folder):
    poses = pq.read_table(folder / "clips.parquet").column("world_from_rig").to_pylist()
    poses[1][0] *= 2.0  # R[0, 0] of frame 0
    _tamper(folder, "clips.parquet", "world_from_rig", poses)
    _expect(E.NotOrthonormalError, lambda: load_release(folder), "clip 'clip-1'", "world_from_rig[0] rotation")


def test_disk_redundant_columns_must_agree(folder):
    _tamper(folder, "clips.parquet", "mode", ["orbit", "orbit"])
    _expect(E.RotationSpecError, lambda: load_release(folder), "clip 'clip-0'", "mode", "'orbit'",
            "'original'")


def test_disk_start_end_must_agree(tmp_path):
    folder = write_release(_release(), tmp_path / "r")
    _tamper(folder, "clips.parquet", "source_start_s", [0.5, float(T[20])])
    _expect(E.TimestampError, lambda: load_release(folder), "source_start_s", "0.5")
    folder = write_release(_release(), tmp_path / "r2")
    _tamper(folder, "clips.parquet", "n_frames", [41, 30], pa.int32())
    _expect(E.FrameCountError, lambda: load_release(folder), "n_frames", "41")


def test_disk_integrity(folder):
    _meta(folder, description="edited by hand")
    _expect(E.ReleaseIntegrityError, lambda: load_release(folder), "content_fingerprint", "edited")


def test_disk_format_errors(tmp_path, folder):
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    table = pq.read_table(copy / "clips.parquet").drop_columns(["trajectory_hash"])
    pq.write_table(table, copy / "clips.parquet")
    with pytest.raises(E.ReleaseFormatError, match="column 'trajectory_hash' is missing"):
        load_release(copy)
    shutil.rmtree(copy)
    shutil.copytree(folder, copy)
    _tamper(copy, "sources.parquet", "width", [256.0], pa.float64())
    with pytest.raises(E.ReleaseFormatError, match="column 'width' has type double, expected int32"):
        load_release(copy)
    (copy / "release.json").write_text("{not json")
    with pytest.raises(E.ReleaseFormatError, match="cannot be read as JSON"):
        load_release(copy)
    (copy / "release.json").write_text(json.dumps({"format": "orbit-release", "schema_version": 1}))
    with pytest.raises(E.ReleaseFormatError, match="required key 'name' is missing"):
        load_release(copy)
    (copy / "release.json").write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(E.ReleaseFormatError, match="'format' must be 'orbit-release'"):
        load_release(copy)
    (copy / "clips.parquet").write_bytes(b"garbage")
    shutil.copy(folder / "release.json", copy / "release.json")
    shutil.copy(folder / "sources.parquet", copy / "sources.parquet")
    with pytest.raises(E.ReleaseFormatError, match="cannot be read as parquet"):
        load_release(copy)


def test_not_found(tmp_path):
    with pytest.raises(E.ReleaseNotFoundError, match="neither an embedded release") as info:
        load_release(tmp_path / "nothing")
    assert isinstance(info.value, FileNotFoundError)
    with pytest.raises(E.ReleaseNotFoundError):
        load_release("no-such-release")


def test_load_accepts_release_json_and_objects(folder):
    rel = load_release(folder / "release.json")
    assert load_release(rel) is rel
    assert load_release(folder, verify_trajectories=True).fingerprint() == rel.fingerprint()


def test_disk_hash_drift_is_caught_when_verifying(tmp_path):
    folder = write_release(_release(clips=[_clip(0, trajectory_hash="f" * 64)]), tmp_path / "r")
    load_release(folder)  # the format is fine
    with pytest.raises(E.TrajectoryMismatchError):
        load_release(folder, verify_trajectories=True)


def test_embedded_names_are_safe():
    for name in embedded_releases():
        assert id_problem(name) is None


def test_dataclass_is_frozen():
    c = _clip(0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.fps = 1.0
    with pytest.raises(ValueError):
        c.source_times[0] = 5.0
    assert _clip(0) == _clip(0) and _clip(0) != _clip(1)
    assert rotation_from_ypr(0, 0, 0).shape == (3, 3)


def test_docs_describe_every_field_and_rule():

    from orbit_dataset.release.schema import RELEASE_KEYS

    doc = (REPO / "docs" / "release-format.md").read_text()
    for name in [*SOURCE_COLUMNS, *CLIP_COLUMNS, *RELEASE_KEYS]:
        assert f"`{name}`" in doc or f"`{name}`," in doc or f", `{name}`" in doc, name
    for cls in (E.SchemaVersionError, E.UnsafeIdError, E.DuplicateIdError, E.NonFiniteValueError,
                E.NotOrthonormalError, E.TimestampError, E.FrameCountError, E.UnknownTagError,
                E.UnknownSourceError, E.SourceURLError, E.FingerprintFormatError, E.RotationSpecError,
                E.FieldValueError, E.ReleaseIntegrityError, E.ReleaseFormatError, E.ReleaseNotFoundError):
        assert f"`{cls.__name__}`" in doc, cls.__name__


def test_metadata_modules_do_not_import_pyav():
    import subprocess
    import sys

    code = ("import sys\nfrom orbit_dataset.release import load_release, format_summary\n"
            "import orbit_dataset.media.fingerprint\nr = load_release('mini', verify_trajectories=True)\n"
            "format_summary(r)\nassert 'av' not in sys.modules, 'av imported'\n")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("size", [(640, 322), (1920, 1080), (643, 331), (1024, 512)])
def test_any_stored_size_of_the_sphere_validates_and_round_trips(tmp_path, size):
    """The release records the stored frame size whatever its ratio (the build renders the same
    pixels from a file of that size): 640 x 322 (sample aspect 161:160), 16:9-stretched, odd."""
    w, h = size
    rel = _release(sources=[_source(url="file:///a.mp4", width=w, height=h)])
    back = load_release(write_release(rel, tmp_path / "rel"))
    src = next(iter(back.sources.values()))
    assert (src.width, src.height) == size and src.projection == "equirectangular"
