"""ONE annotated synthetic source shared by the annotate tests (session-scoped, small).

``orbit annotate`` (the CLI, in-process) on a 24-frame 6 fps synthetic street with 192 px faces,
stride 2 and ``--camera-height`` at the world's true height (``--keep-images``: the depth-hook and
segment tests read the cut faces in ``out/work/images``), so the tests compare its outputs with
the exact ground truth (:func:`orbit_dataset.synthetic.trajectory`).
"""

from __future__ import annotations

import contextlib
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from orbit_dataset.cli import main
from orbit_dataset.synthetic import parse_synthetic_url, trajectory

URL = "synthetic://annot?seed=7&w=1024&h=512&fps=6&frames=24&tags=none"
FACE_SIZE = 192
STRIDE = 2


@dataclass
class Annotated:
    out: Path
    report: dict
    recipe: dict
    gt_times: np.ndarray
    gt_poses: np.ndarray
    camera_height: float
    stderr: str
    url: str = URL
    face_size: int = FACE_SIZE
    stride: int = STRIDE


def run_annotate(out: Path, *extra: str, url: str = URL) -> int:
    return main(["annotate", url, "--out", str(out), "--face-size", str(FACE_SIZE), "--stride", str(STRIDE),
                 "--workers", "2", "--license", "CC0-1.0", "--attribution", "orbit synthetic", *extra])


@pytest.fixture(scope="session")
def annotated(tmp_path_factory) -> Annotated:
    out = tmp_path_factory.mktemp("annotated") / "street"
    spec = parse_synthetic_url(URL)
    height = spec.resolved().camera_height_m
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert run_annotate(out, "--camera-height", str(height), "--keep-images") == 0
    t, w = trajectory(spec)
    return Annotated(out, json.loads((out / "report.json").read_text()), json.loads((out / "recipe.json").read_text()),
                     t, w, height, err.getvalue())
