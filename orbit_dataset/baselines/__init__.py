"""Baselines for ``orbit baseline``: run SfM methods (or any program) over built clips and write
predictions that ``orbit eval`` scores (docs/baselines.md).

* :mod:`orbit_dataset.baselines.protocol`: ``method(frames, K, timestamps) -> poses``;
* :mod:`orbit_dataset.baselines.colmap`: ``colmap`` / ``glomap`` (pycolmap, through :mod:`orbit_dataset.sfm`);
* :mod:`orbit_dataset.baselines.external`: ``cmd:'...'``, any external program;
* :mod:`orbit_dataset.baselines.runner`: the resumable per-clip runner (``run.json``, timeouts).
"""

from orbit_dataset.baselines.colmap import SfmBaseline
from orbit_dataset.baselines.external import CommandMethod
from orbit_dataset.baselines.protocol import ClipFrames, Method, MethodOutput
from orbit_dataset.baselines.runner import BaselineRun, read_run, run_baseline

__all__ = ["BaselineRun", "ClipFrames", "CommandMethod", "Method", "MethodOutput", "SfmBaseline", "read_run",
           "run_baseline"]
