"""Expected bytes of a release's clips, and the exact comparison ``orbit verify --exact`` makes.

Authoring (``orbit_builder.authoring``) records, in ``release.json``'s provenance under
``expected_bytes`` (outside the content fingerprint: re-recording the bytes under another encoder
does not change what the release is)::

    {"versions": {"opencv", "numpy", "pyav", "ffmpeg": {lib: version}, "x264"},
     "clips": {clip_id: {"video_sha256": 64 hex, "frame_sha256": [16 hex per frame]}}}

``frame_sha256`` hashes each frame's Y, U, V planes as handed to the encoder. A build writes
the same record beside each video (``orbit_dataset.media.video.read_frame_record``), so a
video whose bytes differ can be told apart: same frames -> a different encoder or library
version (expected; named); a different frame -> different pixels (a renderer defect; the first
such frame is named).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from orbit_dataset.errors import ReleaseError

_HEX16 = re.compile(r"^[0-9a-f]{16}$")
_HEX64 = re.compile(r"^[0-9a-f]{64}$")


def expected_bytes_record(versions: dict, clips: dict[str, dict]) -> dict:
    """The provenance entry for ``clips`` ({clip id: {"video_sha256", "frame_sha256", "x264"}})
    rendered with the libraries of ``versions`` (``orbit_dataset.media.video.encoder_versions``)."""
    x264 = sorted({c.get("x264") or "unknown" for c in clips.values()})
    return {"versions": {**versions, "x264": x264[0] if len(x264) == 1 else x264},
            "clips": {cid: {"video_sha256": c["video_sha256"], "frame_sha256": list(c["frame_sha256"])}
                      for cid, c in sorted(clips.items())}}


def expected_bytes(release) -> dict | None:
    """The release's expected-bytes record (checked), or None if it carries none."""
    rec = (release.provenance or {}).get("expected_bytes")
    if rec is None:
        return None
    if not isinstance(rec, dict) or not isinstance(rec.get("versions"), dict) or not isinstance(rec.get("clips"), dict):
        raise ReleaseError(f"release {release.name!r}: provenance.expected_bytes must hold 'versions' and 'clips' "
                           "dicts; re-author the release")
    for cid, c in rec["clips"].items():
        if not _HEX64.match(str(c.get("video_sha256", ""))) or not all(
                _HEX16.match(str(h)) for h in c.get("frame_sha256", [None])):
            raise ReleaseError(f"release {release.name!r}: expected_bytes of clip {cid!r} needs a 64-hex video_sha256 "
                               "and 16-hex frame_sha256 entries; re-author the release")
    return rec


@dataclass
class ExactResult:
    """Outcome of comparing one built clip with its expected bytes: ``status`` "identical",
    "encoder" (same frames, the video differs: ``versions`` names what differs), "pixels"
    (``first_frame`` is the first frame whose pixels differ), "unknown" (no usable frame record
    beside the video), "bytes" (same frames and versions, different bytes: a non-deterministic
    encoder)."""

    status: str
    detail: str
    first_frame: int | None = None

    @property
    def ok(self) -> bool:
        return self.status in ("identical", "encoder")


def version_differences(expected: dict, local: dict, prefix: str = "") -> list[str]:
    """'name: release X, here Y' for each library version that differs (nested dicts flattened)."""
    out = []
    for k in sorted(set(expected) | set(local)):
        a, b = expected.get(k), local.get(k)
        if isinstance(a, dict) or isinstance(b, dict):
            out += version_differences(a or {}, b or {}, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k}: release {a}, here {b}")
    return out


def compare_exact(expected_clip: dict, expected_versions: dict, video_sha256: str, record: dict | None) -> ExactResult:
    """Compare a built clip (its SHA-256 and the frame record its writer left, or None) with the
    release's expected bytes."""
    if video_sha256 == expected_clip["video_sha256"]:
        return ExactResult("identical", f"bytes identical to the release (SHA-256 {video_sha256[:16]}...)")
    if record is None or record.get("video_sha256") != video_sha256:
        return ExactResult("unknown", "video bytes differ from the release and no frame record of this video lies "
                                      "beside it, so pixels cannot be told from encoder; rebuild the clip with "
                                      "`orbit build` (it writes the record) and verify again")
    want, got = list(expected_clip["frame_sha256"]), list(record.get("frame_sha256", []))
    first = next((i for i, (a, b) in enumerate(zip(want, got)) if a != b), None)
    if first is None and len(want) != len(got):
        first = min(len(want), len(got))
    local = {**record.get("versions", {}), "x264": record.get("x264") or "unknown"}
    diffs = version_differences(expected_versions, local)
    named = "; ".join(diffs) if diffs else "all recorded library versions equal"
    if first is not None:
        return ExactResult("pixels", f"different pixels from frame {first} on (of {len(want)}): a renderer defect, "
                                     f"not an encoder difference ({named})", first)
    if diffs:
        return ExactResult("encoder", f"same pixels in all {len(want)} frames; the video bytes differ because the "
                                      f"encoder/libraries differ (expected): {named}")
    return ExactResult("bytes", f"same pixels in all {len(want)} frames and the same library versions, yet the video "
                                 "bytes differ: the encoder was not deterministic (a defect)")
