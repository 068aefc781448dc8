"""The dataset folder's served files: parquet rows (shards under a fingerprint-named folder), the
dataset card, and the copy of the release a build used.

The card is the single switch point (:mod:`orbit_builder.assemble.state`): shards are written into a
new folder named by the render fingerprint, then the card is replaced, then the folders it
no longer names are deleted. Call with the folder's lock held.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from orbit_builder.assemble.card import CARD_COLUMNS, ConfigCard, release_info, render_card
from orbit_dataset import __version__
from orbit_dataset.canonical import canonical_hash
from orbit_dataset.dataset.layout import DATA_DIR, LAYOUT_VERSION, Manifest, stored_releases_dir
from orbit_dataset.dataset.render_keys import RenderSettings, clip_key
from orbit_dataset.dataset.rows import clip_row, rows_table
from orbit_dataset.files import atomic_write_text
from orbit_dataset.release.io import write_release

#: Clips per parquet shard.
ROWS_PER_SHARD = 100
CARD_NAME = "README.md"


def _card_row(row: dict, vocab) -> dict:
    out = {k: row[k] for k in CARD_COLUMNS}
    out["tags"] = [vocab[i] for i in row["tags"]]
    return out


def write_dataset(root: Path, release, manifest: Manifest, settings: RenderSettings) -> tuple[str, int]:
    """Write the rows of ``release``'s verified clips (shards under a fingerprint-named folder) and
    the card; call with the lock held. Returns (render fingerprint, number of rows)."""
    cfg = manifest.config(release.name)
    rows, sig = [], []
    ids = {c.id for c in release.clips}
    for cid in sorted(cfg.clips):
        rec = cfg.clips[cid]
        clip = release.clip(cid) if cid in ids else None
        if clip is None or rec.key != clip_key(release, clip, settings):
            continue  # built from other metadata: not served (re-rendered when selected again)
        rows.append(clip_row(release, clip, rec.video, rec.frames_dir))
        sig.append([cid, rec.key, rec.video_sha256, rec.frames_dir])
    fp = canonical_hash({"layout": LAYOUT_VERSION, "release": release.fingerprint(), "clips": sig}, compact=False)
    data_rel = f"{DATA_DIR}/{release.name}/{fp[:16]}"
    splits = sorted({r["split"] for r in rows})
    vocab = list(release.tag_vocabulary)
    if cfg.render_fingerprint != fp or not (root / data_rel).is_dir() or not (root / CARD_NAME).is_file():
        final = root / data_rel
        tmp = final.with_name(f".{final.name}.{os.getpid()}.partial")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        for split in splits:
            part = sorted((r for r in rows if r["split"] == split), key=lambda r: r["clip_id"])
            n = max(1, -(-len(part) // ROWS_PER_SHARD))
            for k in range(n):
                _write_parquet(tmp / f"{split}-{k:05d}-of-{n:05d}.parquet",
                               rows_table(part[k * ROWS_PER_SHARD:(k + 1) * ROWS_PER_SHARD], vocab))
        shutil.rmtree(final, ignore_errors=True)
        os.replace(tmp, final)
        cfg.render_fingerprint, cfg.data_dir = fp, (data_rel if rows else None)
        cfg.release_fingerprint, cfg.release_version = release.fingerprint(), str(release.version)
        cfg.info, cfg.card_rows = release_info(release), [_card_row(r, vocab) for r in rows]
        cfg.splits, cfg.package_version = splits, __version__
        store_release(root, release)
        manifest.save()
        write_card(root, manifest)
        _remove_unreferenced_data(root, manifest)
    return fp, len(rows)


def _write_parquet(path: Path, table) -> None:
    import pyarrow.parquet as pq  # lazy: heavy optional dependency

    pq.write_table(table, path, compression="zstd")


def write_card(root: Path, manifest: Manifest) -> Path:
    """(Re)write ``README.md`` for every config in the manifest that has rows."""
    cards = []
    for name, cfg in sorted(manifest.configs.items()):
        if not cfg.data_dir or cfg.info is None:
            continue
        files = {s: f"{cfg.data_dir}/{s}-*.parquet" for s in cfg.splits}
        unavailable = {k: v.to_json() for k, v in cfg.sources.items() if not v.ok}
        cards.append(ConfigCard(cfg.info, cfg.render_fingerprint, files, cfg.card_rows or [], unavailable))
    root = Path(root)
    return atomic_write_text(root / CARD_NAME, render_card(root.resolve().name, cards, __version__))


def _remove_unreferenced_data(root: Path, manifest: Manifest) -> None:
    keep = {cfg.data_dir for cfg in manifest.configs.values()}
    base = root / DATA_DIR
    if not base.is_dir():
        return
    for cfg_dir in base.iterdir():
        for d in cfg_dir.iterdir() if cfg_dir.is_dir() else []:
            if f"{DATA_DIR}/{cfg_dir.name}/{d.name}" not in keep:
                shutil.rmtree(d, ignore_errors=True)


def store_release(root: Path, release) -> Path:
    """Keep a copy of the release metadata (``orbit verify`` checks against it); returns its folder."""

    return write_release(release, stored_releases_dir(root) / release.name, overwrite=True)
