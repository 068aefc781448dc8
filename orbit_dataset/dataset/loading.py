"""Load a built ORBIT dataset folder through Hugging Face ``datasets``, with frames decoded lazily by PyAV.

A folder written by ``orbit build`` (default ``./orbit``) is a plain Hugging Face
dataset: parquet shards plus a ``README.md`` whose YAML lists one config per
release. ``datasets.load_dataset("orbit", "mini", split="test")`` reads it with no
code of ours; :func:`load` adds what ``datasets`` cannot do without torch: it
builds whatever is missing and sets :class:`~orbit_dataset.dataset.frames.FrameDecoder`
as the transform, which
decodes each clip's video with PyAV (:mod:`orbit_dataset.media.video`) into
``frames`` uint8 (T, H, W, 3), keeping frames, timestamps and poses aligned.

The library never imports the builder: to build what is missing, :func:`load` looks it up
through the ``orbit_dataset.builder`` entry point that the installed package declares
(:func:`builder`; ``tests/test_layering.py`` enforces that no library module imports it). The row schema is :mod:`orbit_dataset.dataset.rows`. Conventions
(:mod:`orbit_dataset.conventions`): ``world_from_camera`` 4x4, metres, OpenCV
camera axes; ``K`` has pixel centres at integer coordinates (COLMAP adds 0.5);
``timestamps`` are clip times ``i / fps`` in seconds, ``source_times`` the same
frames on the 360° source's timeline.
"""

from __future__ import annotations

import os
from importlib.metadata import entry_points
from pathlib import Path
from typing import Iterable

from orbit_dataset.dataset.frames import with_frames
from orbit_dataset.dataset.layout import ClipState, Manifest, build_command, stored_release
from orbit_dataset.dataset.render_keys import clip_problems
from orbit_dataset.dataset.rows import tag_filters
from orbit_dataset.errors import DamagedClipError, InvalidInputError, MissingDependencyError, NotABuildError
from orbit_dataset.messages import preview
from orbit_dataset.release.io import load_release

#: Entry-point group of the builder module (see :func:`builder`).
BUILDER_ENTRY_POINT = "orbit_dataset.builder"


def load(release: str = "mini", challenges: Iterable[str] | None = None, split: str | None = "test", *,
         root: str | os.PathLike = "orbit", clip_ids: Iterable[str] | None = None, build: bool = True,
         frame_range=None, stride: int = 1, decode: bool = True, threads: int = 0,
         workers: int | None = None, format: str = "video", progress=True, source_cache=None, cache_dir=None,
         **load_kwargs):
    """Build what is missing of ``release`` in ``root`` and load it with ``datasets``, frames lazily decoded.

    Args:
        release: release name (``"mini"`` is embedded in the package) or a release folder.
        challenges: keep the clips with any of these tags (None: all).
        split: split to return (``"test"``); None returns a ``DatasetDict`` of every split.
        root: the dataset folder (created by the build when missing).
        clip_ids: keep only these clips.
        build: False only loads what is built, without the builder (raises ``NotABuildError`` if a
            selected clip is not built, ``DamagedClipError`` naming the clips whose videos changed
            since their build); an ``hf://`` release is then the copy its build stored in ``root``.
        frame_range, stride, decode, threads: :class:`FrameDecoder` options.
        workers, format: passed to the build (``orbit_builder.assemble.build``); source_cache: its
            source cache (default ``root/.orbit/sources``).
        progress: the build's progress, when something has to be built: True (default) draws
            bars on stderr on a terminal and writes plain progress lines to stderr otherwise (as
            ``datasets`` shows its own bars); None or False: silent; or a callable taking
            ``orbit_builder.progress.BuildEvent``. Nothing is shown when everything is built.
        cache_dir, load_kwargs: passed to ``datasets.load_dataset``.

    Returns:
        ``datasets.Dataset`` (or ``DatasetDict``) with :class:`FrameDecoder` set as its transform:
        ``row["frames"]`` is uint8 (T, H, W, 3), aligned with ``row["timestamps"]`` and
        ``row["world_from_camera"]`` (T, 4, 4).
    """
    import datasets  # lazy: heavy optional dependency

    root = Path(root)
    engine = builder() if build else None  # build=False never needs the builder
    rel = engine.resolve_release(release) if engine else built_release(root, release)
    selected = rel.select(challenges=challenges, clip_ids=clip_ids, split=split)
    if not selected:
        raise InvalidInputError(f"no clip of release {rel.name!r} matches challenges={challenges!r}, "
                                f"clip_ids={clip_ids!r}, split={split!r}")
    problems = clip_problems(root, rel, selected, format=format)
    if problems:
        if engine is None:
            raise _not_built(root, rel.name, problems)
        report = engine.build(rel, root, challenges=challenges, clip_ids=clip_ids, split=split,
                               workers=workers, format=format, progress=progress, wait=True,
                               cache_dir=source_cache)
        report.raise_for_failures()
    filters = tag_filters(challenges, clip_ids=[c.id for c in selected] if clip_ids is not None else None)
    if filters is not None:
        load_kwargs["filters"] = filters
    ds = datasets.load_dataset(str(root.resolve()), rel.name, split=split, cache_dir=cache_dir, **load_kwargs)
    return with_frames(ds, root, frame_range=frame_range, stride=stride, decode=decode, threads=threads)


def built_release(root: Path, release):
    """The release to load from ``root`` without the builder: a release object as is, an
    embedded name or a release folder loaded, an ``hf://`` reference the copy a build of ``root``
    stored for it (nothing is fetched).

    Raises:
        NotABuildError: ``release`` is an ``hf://`` reference no build of ``root`` used.
    """
    if hasattr(release, "clips") and hasattr(release, "sources"):
        return release
    ref = str(release)
    if not ref.startswith("hf://"):
        return load_release(ref)
    try:
        configs = Manifest.load(root).configs
    except NotABuildError:
        configs = {}
    for name, cfg in sorted(configs.items()):
        origin = cfg.origin or {}
        if ref in (origin.get("ref"), origin.get("pinned_url")):
            return stored_release(root, name)
    raise NotABuildError(f"no build of {root} used release {ref}; build it (`orbit build {ref} --out {root}`) or "
                         "call load(..., build=True)")


def _not_built(root: Path, config: str, problems: dict[str, str]) -> NotABuildError:
    """The error for ``load(build=False)`` with clips to build: damaged ones named as such."""
    damaged = sorted(c for c, why in problems.items() if why == ClipState.DAMAGED)
    rest = sorted(c for c in problems if c not in damaged)
    parts = []
    if damaged:
        parts.append(f"{len(damaged)} clip(s) changed since their build (damaged: {preview(damaged)}; their videos "
                     "are not the files the build verified)")
    if rest:
        parts.append(f"{len(rest)} selected clip(s) are not built (first: {rest[0]})")
    text = (f"{root}, release {config!r}: " + "; ".join(parts) +
            f"; build them with `{build_command(root, config, sorted(problems))}` or call load(..., build=True)")
    return DamagedClipError(text, clip_ids=damaged) if damaged else NotABuildError(text)


def builder():
    """The module that builds releases (``resolve_release``, ``build``), found through the
    ``orbit_dataset.builder`` entry point (pyproject.toml), so that the library never imports it.

    Raises:
        MissingDependencyError: no builder is installed (reinstall orbit-dataset).
    """
    found = entry_points(group=BUILDER_ENTRY_POINT, name="default")
    if not found:
        raise MissingDependencyError(f"no {BUILDER_ENTRY_POINT!r} entry point is installed, so load(build=True) "
                                     "cannot build: reinstall orbit-dataset (pip install -e . or pip install "
                                     "orbit-dataset), or build with `orbit build` first and load with build=False")
    return next(iter(found)).load()
