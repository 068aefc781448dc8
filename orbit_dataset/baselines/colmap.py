"""The built-in baselines ``colmap`` (incremental mapping) and ``glomap`` (COLMAP 4's global mapper),
both through the pycolmap layer :mod:`orbit_dataset.sfm` (:func:`~orbit_dataset.sfm.reconstruct`).

``colmap`` is configured as the paper's supplement ("Benchmark Method Configurations") states:

==========================================================  ===========================================
paper setting                                               pycolmap 4.2 option used here
==========================================================  ===========================================
Matcher method: EXHAUSTIVE MATCHER                          ``SfmOptions.matcher = "exhaustive"``
Camera model: SIMPLE RADIAL (intrinsics estimated)          ``CameraSpec(model="SIMPLE_RADIAL", K=None)``,
                                                            one camera per clip
Mapper bundle adjustment global function tolerance: 1e-6    ``IncrementalPipelineOptions.ba_global_function_tolerance``
Bundle Adjustment function tolerance: 1e-6                  ``IncrementalPipelineOptions.ba_local_function_tolerance``
                                                            (both via ``SfmOptions.ba_function_tolerance``)
Target percent images initial SfM pass: 1.0                 none in pycolmap 4.2 (recorded as unmapped)
Min images initial SfM pass: 500                            none in pycolmap 4.2 (recorded as unmapped)
Max images initial SfM pass: 1024                           none in pycolmap 4.2 (recorded as unmapped)
==========================================================  ===========================================

The three "initial SfM pass" settings have no counterpart in pycolmap 4.2's
``IncrementalPipelineOptions`` (its only ``init_*`` options choose the initial image pair). Taken
together (100% of the images, at least 500) they ask for one pass over every image, which is what
``incremental_mapping`` does on clips of at most 1024 frames; they are recorded in ``run.json`` under
``paper_settings_unmapped``.

Variants: ``known_intrinsics`` fixes the clip's K (PINHOLE, COLMAP principal point ``cx + 0.5``, not
refined); ``matcher="sequential"`` matches each frame with the next ``sequential_overlap`` frames only.
Repeatability: ``seed`` and ``num_threads=1`` by default (pycolmap's RANSAC and mapper are then
deterministic; see docs/baselines.md for what it costs).

When mapping gives several models, the largest (most registered frames) is kept; the others are
recorded in ``MethodOutput.info["models"]``. Poses are ``world_from_camera`` (OpenCV axes).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orbit_dataset.baselines.protocol import NO_MODEL, ClipFrames, MethodOutput
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.sfm.colmap import reconstruct
from orbit_dataset.sfm.specs import CameraSpec, SfmOptions

#: The supplement's COLMAP settings that pycolmap 4.2 has no option for (recorded, not applied).
PAPER_SETTINGS_UNMAPPED = {
    "target_percent_images_initial_sfm_pass": 1.0,
    "min_images_initial_sfm_pass": 500,
    "max_images_initial_sfm_pass": 1024,
}
#: Bundle-adjustment function tolerance of the supplement (local and global BA).
PAPER_BA_FUNCTION_TOLERANCE = 1e-6
MAPPERS = {"colmap": "incremental", "glomap": "global"}


@dataclass(frozen=True)
class SfmBaseline:
    """``colmap`` / ``glomap`` with its variant; a :class:`~orbit_dataset.baselines.protocol.Method`.

    Attributes:
        method: ``"colmap"`` (incremental mapping) or ``"glomap"`` (global mapping).
        known_intrinsics: fix the clip's K (PINHOLE, not refined) instead of estimating SIMPLE_RADIAL.
        matcher: ``"exhaustive"`` (the paper's) or ``"sequential"``.
        sequential_overlap: frames matched ahead with the sequential matcher.
        seed, num_threads: repeatability (1 thread: deterministic; -1: all cores).
        max_num_features: SIFT features per frame.
    """

    method: str = "colmap"
    known_intrinsics: bool = False
    matcher: str = "exhaustive"
    sequential_overlap: int = 10
    seed: int = 0
    num_threads: int = 1
    max_num_features: int = 4096

    def __post_init__(self):
        if self.method not in MAPPERS:
            raise InvalidInputError(f"SfM baseline must be one of {sorted(MAPPERS)}; got {self.method!r}")
        self.sfm_options()  # validates matcher, threads, seed

    @property
    def name(self) -> str:
        """Run folder name: ``colmap``, ``colmap-known-k``, ``glomap-known-k-sequential``, ..."""
        return self.method + ("-known-k" if self.known_intrinsics else "") + \
            ("-sequential" if self.matcher == "sequential" else "")

    def sfm_options(self) -> SfmOptions:
        return SfmOptions(matcher=self.matcher, mapper=MAPPERS[self.method], seed=self.seed,
                          num_threads=self.num_threads, ba_function_tolerance=PAPER_BA_FUNCTION_TOLERANCE,
                          sequential_overlap=self.sequential_overlap, max_num_features=self.max_num_features)

    def camera(self, K: np.ndarray, width: int, height: int) -> CameraSpec:
        """One camera per clip: the stored K fixed (PINHOLE), or SIMPLE_RADIAL estimated from scratch."""
        if self.known_intrinsics:
            return CameraSpec(width, height, K=K, model="PINHOLE", fixed=True)
        return CameraSpec(width, height, K=None, model="SIMPLE_RADIAL", fixed=False)

    def options(self) -> dict:
        """Every option (JSON-able): the variant, the SfmOptions with pycolmap's version, the camera
        model and the supplement settings that have no pycolmap option."""
        return {"method": self.method, "known_intrinsics": self.known_intrinsics,
                "camera_model": "PINHOLE" if self.known_intrinsics else "SIMPLE_RADIAL",
                "intrinsics": "fixed to the clip's K" if self.known_intrinsics else "estimated (one camera per clip)",
                "sfm": self.sfm_options().to_dict(), "keep": "largest model",
                "paper_settings_unmapped": dict(PAPER_SETTINGS_UNMAPPED)}

    def __call__(self, frames: ClipFrames, K: np.ndarray, timestamps: np.ndarray, *,
                 work_dir: Path) -> MethodOutput:
        """Reconstruct the clip; poses of the largest model's frames, NaN for the others."""
        result = reconstruct(frames.folder, self.camera(K, frames.width, frames.height),
                             work_dir=Path(work_dir) / "sfm", options=self.sfm_options(), frames=list(frames.names))
        poses = np.full((len(frames), 4, 4), np.nan)
        info = {"timings": dict(result.timings), "n_models": len(result.models),
                "models": [m.summary() for m in result.models], "mapper_options": result.options.get("mapper_options"),
                "cameras": result.options.get("cameras"), "registered": 0, "mean_reprojection_error": None}
        if not result.models:
            return MethodOutput(poses, info, failure=NO_MODEL)
        best = result.models[0]
        for i, name in enumerate(frames.names):
            if name in best.world_from_camera:
                poses[i] = best.world_from_camera[name]
        info.update(registered=best.num_images, mean_reprojection_error=best.mean_reprojection_error,
                    model_path=str(best.path), intrinsics=best.intrinsics)
        return MethodOutput(poses, info)


__all__ = ["MAPPERS", "PAPER_BA_FUNCTION_TOLERANCE", "PAPER_SETTINGS_UNMAPPED", "SfmBaseline"]
