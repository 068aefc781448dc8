"""Read a rerun recording back with rerun's own API (``rerun.chunk.RrdReader``): the chunks of each
entity, and the poses and images logged there (the tests compare them with what was meant)."""

from __future__ import annotations

from collections import defaultdict

import numpy as np


def chunks(path) -> dict:
    """entity path -> list of (record batch, is_static), every chunk of the recording."""
    from rerun.chunk import RrdReader

    out = defaultdict(list)
    for ch in RrdReader(str(path)).stream():
        out[ch.entity_path].append((ch.to_record_batch(), ch.is_static))
    return dict(out)


def column(found: dict, entity: str, name: str, static: bool | None = None):
    """(index values or None, list of values) of column ``name`` over the chunks of ``entity``
    (``frame`` index; sorted by it), or ([], []) when absent."""
    idx, vals = [], []
    for rb, st in found.get(entity, []):
        if name not in rb.schema.names or (static is not None and st != static):
            continue
        frames = rb.column("frame").to_pylist() if "frame" in rb.schema.names else [None] * rb.num_rows
        for f, v in zip(frames, rb.column(name).to_pylist()):
            if v is not None:
                idx.append(f)
                vals.append(v)
    if idx and idx[0] is not None:
        order = np.argsort(idx, kind="stable")
        idx, vals = [idx[i] for i in order], [vals[i] for i in order]
    return idx, vals


def poses(found: dict, entity: str, static: bool | None = None) -> tuple[list, np.ndarray]:
    """(frames, (N, 4, 4) float64) of the ``Transform3D`` logged at ``entity`` (rerun stores the
    3x3 column-major, float32)."""
    frames, t = column(found, entity, "Transform3D:translation", static)
    _, m = column(found, entity, "Transform3D:mat3x3", static)
    out = np.tile(np.eye(4), (len(t), 1, 1))
    for k, (tk, mk) in enumerate(zip(t, m)):
        out[k, :3, 3] = np.asarray(tk[0] if isinstance(tk[0], (list, tuple)) else tk, dtype=np.float64)
        flat = np.asarray(mk[0] if isinstance(mk[0], (list, tuple)) else mk, dtype=np.float64)
        out[k, :3, :3] = flat.reshape(3, 3).T
    return frames, out
