"""The catalogue run's own files, written by the driver alone: ``catalogue.json``, ``summary.txt``
and ``recipe.json`` (:class:`Book`).

``catalogue.json`` holds per video its row, status (:class:`~.outcome.VideoStatus`) and cause,
file SHA-256, frame count and rate, and per chunk its record (``chunk.json``: status and cause,
frames, registered fraction, segments with each crop's cross-validation verdict, scale, seconds
per frame). ``summary.txt`` is the same as a table. ``recipe.json`` merges the recipes of every
done chunk (one source per segment, its trajectory ``<video>/<chunk>/segments/NN.tum``, the row's
tags and the file's SHA-256), for ``orbit release author --recipe`` as it is. All three are
written atomically after every chunk, so they always describe what is on disk.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from orbit_builder.annotate.catalog.outcome import ADVICE, ChunkCause, ChunkStatus, VideoStatus, video_status
from orbit_builder.annotate.catalog.rows import CatalogueRow
from orbit_builder.annotate.recipe import MASTER_SEED
from orbit_dataset.files import atomic_write_text


@dataclass
class VideoEntry:
    """One catalogue video as the run knows it."""

    row: CatalogueRow
    sha256: str | None = None
    n_frames: int | None = None
    fps: float | None = None
    chunks: dict = field(default_factory=dict)  # chunk id -> record (chunk.json's content), in chunk order
    cause: ChunkCause | None = None  # why the video itself could not be used (fetch, checksum)
    fetch_status: ChunkStatus | None = None

    @property
    def status(self) -> VideoStatus:
        if self.fetch_status is not None:
            return VideoStatus.UNFETCHABLE if self.fetch_status == ChunkStatus.UNFETCHABLE else VideoStatus.FAILED
        return video_status([ChunkStatus(r["status"]) for r in self.chunks.values()])

    def to_dict(self) -> dict:
        frames = sum(r.get("frames") or 0 for r in self.chunks.values())
        return {"name": self.row.name, "row": self.row.row, "video": self.row.video, "status": self.status.value,
                "cause": None if self.cause is None else {**self.cause.to_dict(), "text": self.cause.describe()},
                "sha256": self.sha256, "n_frames": self.n_frames, "fps": self.fps, "frames": frames,
                "tags": list(self.row.tags), "chunks": [_chunk_entry(r) for r in self.chunks.values()]}


def _chunk_entry(record: dict) -> dict:
    entry = {k: v for k, v in record.items() if k != "identity"}
    cause = ChunkCause.from_dict(record.get("cause"))
    if cause is not None:
        entry["cause"] = {**cause.to_dict(), "text": cause.describe()}
    return entry


class Book:
    """The driver's record of a run: fed each chunk's record (:meth:`record`), it writes the three files."""

    def __init__(self, out: Path, catalogue: Path, rows: list[CatalogueRow], settings: dict):
        self.out, self.catalogue, self.settings = Path(out), Path(catalogue), dict(settings)
        self.videos = {r.name: VideoEntry(r) for r in rows}
        self._recipes: dict = {}  # chunk key -> its recipe.json, read once (dropped when the chunk is recorded anew)

    def unusable(self, row: CatalogueRow, status: ChunkStatus, cause: ChunkCause) -> None:
        entry = self.videos[row.name]
        entry.fetch_status, entry.cause = status, cause

    def planned(self, row: CatalogueRow, sha256, n_frames: int, fps: float, chunks) -> None:
        entry = self.videos[row.name]
        entry.sha256, entry.n_frames, entry.fps = sha256, n_frames, fps
        entry.chunks = {c.id: {"key": c.key, "video": c.video, "chunk": c.id, "range": c.to_dict(),
                               "status": ChunkStatus.PENDING.value, "frames": c.n_frames} for c in chunks}

    def record(self, record: dict) -> None:
        self.videos[record["video"]].chunks[record["chunk"]] = record
        self._recipes.pop(record["key"], None)

    def chunk_recipe(self, record: dict) -> dict:
        """A done chunk's own ``recipe.json``."""
        key = record["key"]
        if key not in self._recipes:
            path = self.out / key / record.get("recipe", "recipe.json")
            self._recipes[key] = json.loads(path.read_text(encoding="utf-8"))
        return self._recipes[key]

    @property
    def exit_status(self) -> int:
        """0: every video done; 1: anything partial, refused, failed or not fetched."""
        return 0 if all(v.status == VideoStatus.DONE for v in self.videos.values()) else 1

    def counts(self) -> dict:
        out: dict = {}
        for v in self.videos.values():
            for r in v.chunks.values():
                out[r["status"]] = out.get(r["status"], 0) + 1
        return out

    def to_dict(self) -> dict:
        return {"catalogue": str(self.catalogue), "settings": self.settings,
                "videos": [v.to_dict() for v in self.videos.values()],
                "chunks": self.counts(), "exit_status": self.exit_status}

    def write(self) -> Path | None:
        """Write ``catalogue.json``, ``summary.txt`` and ``recipe.json`` (atomically); returns the
        recipe's path (None, and no recipe file, while no chunk is done)."""
        atomic_write_text(self.out / "catalogue.json", json.dumps(self.to_dict(), indent=1, sort_keys=False))
        atomic_write_text(self.out / "summary.txt", summary_text(self))
        recipe = merged_recipe(self)
        path = self.out / "recipe.json"
        if recipe["sources"]:
            atomic_write_text(path, json.dumps(recipe, indent=1))
            return path
        path.unlink(missing_ok=True)
        return None


def summary_text(book: Book) -> str:
    """The run as a table: per video its status, frames and chunks; per chunk its numbers or cause."""
    lines = [f"orbit annotate --catalog {book.catalogue}", ""]
    for v in book.videos.values():
        head = f"{v.row.name}: {v.status.value}"
        if v.n_frames is not None:
            head += f", {v.n_frames} frames at {v.fps:g} fps, {len(v.chunks)} chunks"
        lines.append(head)
        if v.cause is not None:
            lines.append(f"  {v.cause.describe()}")
        for r in v.chunks.values():
            rng = r.get("range", {})
            text = f"  {r['chunk']} frames {rng.get('first')}-{rng.get('first', 0) + rng.get('n_frames', 0) - 1}: " \
                   f"{r['status']}"
            if r.get("segments") is not None:
                scale = r.get("scale") or {}
                text += (f", registered {r['registered_fraction']:.3f}, {len(r['segments'])} segments, scale "
                         f"{scale.get('method')} {scale.get('value') if scale.get('accepted') else '(not accepted)'}"
                         f", {r.get('seconds_per_frame') or 0:.3f} s/frame")
                for s in r["segments"]:
                    crops = " ".join(f"{c}:{'pass' if ok else 'FAIL'}" for c, ok in s["crops"].items()) or "not run"
                    text += f"\n    segment {s['index']:02d} {s['start_s']:.3f}-{s['end_s']:.3f} s, {s['n_frames']} " \
                            f"frames, crops {crops}"
            cause = ChunkCause.from_dict(r.get("cause"))
            if cause is not None:
                text += f"\n    {cause.describe()}"
            lines.append(text)
    counts = book.counts()
    lines += ["", "chunks: " + ", ".join(f"{n} {s}" for s, n in sorted(counts.items())) if counts else "chunks: none"]
    for status, advice in ADVICE.items():
        if counts.get(status.value):
            lines.append(f"  {status.value}: {advice}")
    lines.append("everything is done" if book.exit_status == 0 else "not everything is done (exit status 1)")
    return "\n".join(lines) + "\n"


def merged_recipe(book: Book) -> dict:
    """Every done chunk's recipe in one, paths relative to the output folder (see the module docstring)."""
    sources, clips, chunks = [], [], {}
    for v in book.videos.values():
        for r in v.chunks.values():
            if not ChunkStatus(r["status"]).ok:
                continue
            chunk_recipe = book.chunk_recipe(r)
            for s in chunk_recipe["sources"]:
                s = {**s, "trajectory": f"{r['key']}/{s['trajectory']}"}
                if v.row.tags:
                    s["tags"] = list(v.row.tags)
                if v.sha256:
                    s["sha256"] = v.sha256
                sources.append(s)
            clips.extend(chunk_recipe["clips"])
            chunks[r["key"]] = chunk_recipe.get("provenance", {})
    name = re.sub(r"[^a-z0-9._-]+", "-", book.catalogue.stem.lower()).strip("-._")[:48] or "catalogue"
    return {"name": name, "version": "1.0.0", "master_seed": MASTER_SEED,
            "description": f"Clips of the videos of catalogue {book.catalogue.name} with rig-SfM ground truth from "
                           "orbit annotate --catalog (see provenance).",
            "sources": sources, "clips": clips,
            "provenance": {"annotation_tool": "orbit annotate --catalog", "catalogue": book.catalogue.name,
                           "settings": book.settings, "chunks": chunks}}
