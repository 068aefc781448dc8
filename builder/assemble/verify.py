"""Check rendered clips against their release: frame count, timestamps, frame fingerprints.

Used by the build (every new clip is decoded back before it is recorded as complete)
and by ``orbit verify DIR`` (:func:`verify_folder`), which re-checks every built clip
against the copy of the release its build stored.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from orbit_builder.render.clip_check import check_clip_video
from orbit_dataset.canonical import sha256_file
from orbit_dataset.dataset.layout import Manifest, build_command, stored_release
from orbit_dataset.errors import NotABuildError, OrbitError, ReleaseLookupError
from orbit_dataset.media.frame_record import read_frame_record
from orbit_dataset.messages import preview
from orbit_dataset.release.expected import compare_exact, expected_bytes


@dataclass
class ClipVerdict:
    """``orbit verify`` result of one built clip: ``status`` "ok", "missing" (video gone),
    "damaged" (changed since its build: size or bytes differ from the build's record) or
    "mismatch" (decoded frames do not match the release); ``detail`` says what was found."""

    config: str
    clip_id: str
    status: str
    detail: str = ""
    match_fraction: float | None = None
    first_differing_frame: int | None = None

    @property
    def ok(self) -> bool:
        return self.status in ("ok", "encoder")


def verify_folder(root, configs=None, clip_ids=None, *, decode: bool = True, exact: bool = False,
                  progress=None) -> list[ClipVerdict]:
    """Re-check every clip recorded in ``root``'s manifest against the stored release copy.

    Args:
        root: a folder written by ``orbit build``.
        configs: only these releases (default all in the folder); clip_ids: only these clips.
        decode: decode each clip and compare frame count, timestamps and fingerprints (else
            only the recorded SHA-256 is checked).
        exact: also compare each clip's bytes with the release's expected bytes
            (:mod:`orbit_dataset.release.expected`): status "ok" when identical, "encoder" when
            the frames are identical but a different encoder/library version (named) wrote other
            bytes (still ok), "pixels" with the first differing frame, "bytes" (same frames and
            versions, other bytes), "unknown" (no frame record beside the video) or "no-expected"
            (the release carries no expected bytes).
        progress: optional ``callable(verdict)`` called after each clip.

    Returns:
        One :class:`ClipVerdict` per clip, in (config, clip id) order.

    Raises:
        ReleaseLookupError: a clip id of ``clip_ids`` is in none of the releases checked
            (the message lists the clips the folder holds).
        NotABuildError: the folder is no build, holds none of ``configs``, or a clip of
            ``clip_ids`` is in the release but not built (the message gives the build command).
    """


    root = Path(root)
    manifest = Manifest.load(root, must_exist=True)
    names = sorted(manifest.configs) if configs is None else list(configs)
    for name in names:
        if name not in manifest.configs:
            raise NotABuildError(f"{root} holds no release {name!r}; it has {sorted(manifest.configs)}")
    releases = {name: stored_release(root, name) for name in names}
    wanted = None if clip_ids is None else set(clip_ids)
    if wanted is not None:
        _check_clip_ids(root, manifest, releases, wanted)
    verdicts = []
    for name in names:
        release = releases[name]
        ids = {c.id for c in release.clips}
        expected = expected_bytes(release) if exact else None
        for cid, rec in sorted(manifest.configs[name].clips.items()):
            if wanted is not None and cid not in wanted:
                continue
            video = root / rec.video
            if not video.is_file():
                v = ClipVerdict(name, cid, "missing", f"{rec.video} does not exist; `orbit build` re-renders it")
            elif cid not in ids:
                v = ClipVerdict(name, cid, "mismatch", f"clip {cid!r} is not in the stored release {name!r}")
            elif video.stat().st_size != rec.video_size or (sha := sha256_file(video)) != rec.video_sha256:
                v = ClipVerdict(name, cid, "damaged", f"{rec.video} changed since its build (not the file the build "
                                                      "verified); `orbit build` re-renders it")
            elif not decode:
                v = ClipVerdict(name, cid, "ok", "SHA-256 as built")
            else:
                try:
                    check = check_clip_video(video, release.clip(cid))
                except OrbitError as exc:
                    v = ClipVerdict(name, cid, "mismatch", str(exc))
                else:
                    v = ClipVerdict(name, cid, "ok" if check.ok else "mismatch",
                                    check.problem or f"{check.n_frames} frames, {check.match_fraction:.0%} match "
                                                     f"their fingerprints (worst {check.max_distance} bits)",
                                    check.match_fraction)
            if exact and v.ok:
                v = _exact_verdict(name, cid, video, sha, expected)
            verdicts.append(v)
            if progress is not None:
                progress(v)
    return verdicts


def _exact_verdict(config: str, cid: str, video: Path, sha: str, expected: dict | None) -> ClipVerdict:
    """``--exact``: the clip's bytes against the release's expected bytes."""
    if expected is None or cid not in expected["clips"]:
        return ClipVerdict(config, cid, "no-expected", f"release {config!r} records no expected bytes for {cid!r}: "
                                                       "re-author it with this version of orbit to check bytes")
    r = compare_exact(expected["clips"][cid], expected["versions"], sha, read_frame_record(video))
    status = {"identical": "ok"}.get(r.status, r.status)
    return ClipVerdict(config, cid, status, r.detail, first_differing_frame=r.first_frame)


def _check_clip_ids(root: Path, manifest, releases: dict, wanted: set) -> None:
    """Refuse clip ids that are in none of ``releases`` (a typo would otherwise verify nothing
    and pass) and ids that are in a release but not built there."""


    built = {name: set(manifest.configs[name].clips) for name in releases}
    held = sorted(set().union(*built.values()))
    unknown = sorted(wanted - {c.id for r in releases.values() for c in r.clips})
    where = f"release {next(iter(releases))!r}" if len(releases) == 1 else f"releases {sorted(releases)}"
    if unknown:
        raise ReleaseLookupError(f"--clips: {where} of {root} has no clip(s) {unknown}; the folder holds "
                                 f"{preview(held)} (`orbit status {root}` lists every clip)")
    unbuilt = sorted(wanted - set(held))
    if unbuilt:
        name = next(n for n, r in releases.items() if any(c.id == unbuilt[0] for c in r.clips))
        raise NotABuildError(f"--clips: clip(s) {unbuilt} of {where} are not built in {root} (it holds "
                             f"{preview(held)}); build them with `{build_command(root, name, unbuilt)}`")
