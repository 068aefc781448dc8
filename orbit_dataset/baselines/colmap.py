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

Every other option is pycolmap 4.2.1's default. What is not, the paper's settings included, is
declared once in :data:`SETTINGS` (:class:`Setting` records: options object, attribute path, value,
source, reason), written into each run's ``run.json`` (``settings`` and ``deviations``) and listed
in docs/baselines.md; tests/orbit_dataset/baselines/test_colmap_options.py compares the options a run
passes to pycolmap with fresh ones plus this list. ``glomap`` has no row in the paper: each of its
non-default settings is this package's choice, listed as a deviation.

Variants: ``known_intrinsics`` fixes the clip's K (PINHOLE, COLMAP principal point ``cx + 0.5``, not
refined); ``matcher="sequential"`` matches each frame with the next ``sequential_overlap`` frames and,
COLMAP's default, the ``2**k``-th ones (quadratic overlap).
Repeatability: ``seed`` and ``num_threads=1`` by default (pycolmap's RANSAC and mapper are then
deterministic; see docs/baselines.md for what it costs): listed deviations.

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

#: Where a setting comes from: the paper's supplement, a variant the user asked for, or this
#: package's own deviation from pycolmap's default.
PAPER, VARIANT, DEVIATION = "paper", "variant", "deviation"
#: Which pycolmap options object (or call) a setting is on; ``path`` is dotted through its ``.todict()``.
STAGES = {
    "reader": "ImageReaderOptions (extract_features reader_options)",
    "extraction": "FeatureExtractionOptions (extract_features extraction_options)",
    "matching": "FeatureMatchingOptions (match_* matching_options)",
    "verification": "TwoViewGeometryOptions (match_* verification_options)",
    "sequential": "SequentialPairingOptions (match_sequential pairing_options)",
    "exhaustive": "ExhaustivePairingOptions (match_exhaustive pairing_options)",
    "incremental": "IncrementalPipelineOptions (incremental_mapping options)",
    "global": "GlobalPipelineOptions (global_mapping options)",
    "call": "an argument of the pycolmap call itself (extract_features, match_*, set_random_seed)",
}


@dataclass(frozen=True)
class Param:
    """A setting's value that depends on the run: ``seed``, ``num_threads``, ``overlap``, ``camera_params``
    (the clip's K as COLMAP parameters) or ``camera_ids`` (the clip's camera in the database)."""

    name: str


@dataclass(frozen=True)
class Setting:
    """One option of a ``colmap`` / ``glomap`` run that is not simply pycolmap 4.2.1's default.

    Attributes:
        stage: key of :data:`STAGES` (which options object).
        path: dotted attribute path in that object's ``.todict()`` (``sift.max_num_features``).
        value: what the run sets (a :class:`Param` for a per-run value).
        source: :data:`PAPER`, :data:`VARIANT` or :data:`DEVIATION`.
        reason: why (the paper's words, the variant, or the deviation's reason).
        methods: the baselines it applies to.
        when: the variant conditions that must all hold (none: always): ``known_intrinsics``,
            ``estimated_intrinsics``, ``sequential``, ``exhaustive``, ``single_thread`` (``num_threads`` != -1).
    """

    stage: str
    path: str
    value: object
    source: str
    reason: str
    methods: tuple = ("colmap", "glomap")
    when: tuple = ()


_SEEDED = "repeatability: every random choice seeded (pycolmap's default -1 is unseeded)"
_THREADS = ("repeatability: COLMAP with several threads is not deterministic; parallelism comes from "
            "--workers (clips at once); --threads -1 restores pycolmap's all-cores default")
_KNOWN_K = "--known-intrinsics: the clip's K is known and kept constant"
_GLOMAP_CHOICE = "this package's choice (the paper has no GLOMAP row)"

#: Every setting of the built-in baselines that is not pycolmap 4.2.1's default (and the paper's
#: settings, even where they equal it). tests/orbit_dataset/baselines/test_colmap_options.py compares
#: the options objects a run passes to pycolmap, attribute by attribute, with fresh ones plus these.
SETTINGS = (
    # --- the paper's supplement ("Benchmark Method Configurations", COLMAP)
    Setting("call", "match_exhaustive", True, PAPER, "Matcher method: EXHAUSTIVE MATCHER", methods=("colmap",),
            when=("exhaustive",)),
    Setting("call", "match_exhaustive", True, DEVIATION, f"{_GLOMAP_CHOICE}: the paper's COLMAP matcher, so both "
            "mappers start from the same matches", methods=("glomap",), when=("exhaustive",)),
    Setting("reader", "camera_model", "SIMPLE_RADIAL", PAPER, "Camera model: SIMPLE RADIAL (pycolmap's default)",
            methods=("colmap",), when=("estimated_intrinsics",)),
    Setting("reader", "camera_model", "SIMPLE_RADIAL", DEVIATION, f"{_GLOMAP_CHOICE}: the paper's COLMAP camera "
            "model (pycolmap's default)", methods=("glomap",), when=("estimated_intrinsics",)),
    Setting("incremental", "ba_global_function_tolerance", PAPER_BA_FUNCTION_TOLERANCE, PAPER,
            "Mapper bundle adjustment global function tolerance: 1e-6", methods=("colmap",)),
    Setting("incremental", "ba_local_function_tolerance", PAPER_BA_FUNCTION_TOLERANCE, PAPER,
            "Bundle Adjustment function tolerance: 1e-6", methods=("colmap",)),
    Setting("global", "mapper.bundle_adjustment.ceres.solver_options.function_tolerance",
            PAPER_BA_FUNCTION_TOLERANCE, DEVIATION,
            f"{_GLOMAP_CHOICE}: the paper's COLMAP BA tolerance 1e-6 (pycolmap's GLOMAP default 1e-5), so both "
            "mappers stop their bundle adjustment at the same tolerance", methods=("glomap",)),
    Setting("call", "extract_features.camera_mode", "SINGLE", DEVIATION,
            "one camera per clip: every frame of a clip comes from the same camera (pycolmap's AUTO makes one "
            "per image size)"),
    # --- variants
    Setting("call", "match_sequential", True, VARIANT, "--matcher sequential", when=("sequential",)),
    Setting("sequential", "overlap", Param("overlap"), VARIANT, "--overlap (pycolmap's default 10)",
            when=("sequential",)),
    Setting("reader", "camera_model", "PINHOLE", VARIANT, _KNOWN_K, when=("known_intrinsics",)),
    Setting("reader", "camera_params", Param("camera_params"), VARIANT,
            _KNOWN_K + " (fx, fy, cx + 0.5, cy + 0.5; the database camera also gets has_prior_focal_length)",
            when=("known_intrinsics",)),
    Setting("incremental", "constant_cameras", Param("camera_ids"), VARIANT, _KNOWN_K, methods=("colmap",),
            when=("known_intrinsics",)),
    *(Setting("incremental", p, False, VARIANT, _KNOWN_K, methods=("colmap",), when=("known_intrinsics",))
      for p in ("ba_refine_focal_length", "ba_refine_extra_params", "mapper.abs_pose_refine_focal_length",
                "mapper.abs_pose_refine_extra_params")),
    *(Setting("global", p, False, VARIANT, _KNOWN_K, methods=("glomap",), when=("known_intrinsics",))
      for p in ("mapper.bundle_adjustment.refine_focal_length", "mapper.bundle_adjustment.refine_extra_params")),
    # --- repeatability: seeds
    Setting("call", "set_random_seed", Param("seed"), DEVIATION, _SEEDED),
    Setting("verification", "ransac.random_seed", Param("seed"), DEVIATION, _SEEDED),
    *(Setting("incremental", p, Param("seed"), DEVIATION, _SEEDED, methods=("colmap",))
      for p in ("random_seed", "mapper.random_seed", "triangulation.random_seed")),
    *(Setting("global", p, Param("seed"), DEVIATION, _SEEDED, methods=("glomap",))
      for p in ("random_seed", "mapper.random_seed", "mapper.rotation_averaging.random_seed",
                "mapper.global_positioning.random_seed", "mapper.retriangulation.random_seed")),
    # --- repeatability: threads
    *(Setting(stage, "num_threads", Param("num_threads"), DEVIATION, _THREADS, when=("single_thread",))
      for stage in ("extraction", "matching")),
    Setting("sequential", "num_threads", Param("num_threads"), DEVIATION, _THREADS,
            when=("sequential", "single_thread")),
    *(Setting("incremental", p, Param("num_threads"), DEVIATION, _THREADS, methods=("colmap",),
              when=("single_thread",)) for p in ("num_threads", "mapper.num_threads")),
    *(Setting("global", p, Param("num_threads"), DEVIATION, _THREADS, methods=("glomap",), when=("single_thread",))
      for p in ("num_threads", "mapper.num_threads", "mapper.bundle_adjustment.ceres.solver_options.num_threads")),
    # --- the rest
    Setting("incremental", "extract_colors", False, DEVIATION,
            "the models' point colours are not used (saves reading every image again)", methods=("colmap",)),
    *(Setting("global", p, False, DEVIATION,
              f"{_GLOMAP_CHOICE}: CPU, as every other stage (pycolmap's PyPI wheels have no CUDA; on a CUDA "
              "build the default would switch solvers, and results, by machine)", methods=("glomap",))
      for p in ("mapper.global_positioning.use_gpu", "mapper.bundle_adjustment.ceres.use_gpu")),
    *(Setting("call", f"{f}.device", "cpu", DEVIATION,
              "CPU on every machine (pycolmap's auto picks CUDA where present: other results by machine)")
      for f in ("extract_features", "match")),
)


def _applies(s: Setting, method: str, known_intrinsics: bool, matcher: str, num_threads: int) -> bool:
    holds = {"known_intrinsics": known_intrinsics, "estimated_intrinsics": not known_intrinsics,
             "sequential": matcher == "sequential", "exhaustive": matcher == "exhaustive",
             "single_thread": num_threads != -1}
    return method in s.methods and all(holds[w] for w in s.when)


def settings_for(method: str, *, known_intrinsics: bool, matcher: str, seed: int, num_threads: int,
                 overlap: int, params: dict | None = None) -> list[dict]:
    """The :data:`SETTINGS` of one run, values resolved (``camera_params`` / ``camera_ids`` from
    ``params`` when given, else their description): ``[{"stage", "path", "value", "source", "reason"}]``."""
    known = {"seed": seed, "num_threads": num_threads, "overlap": overlap, **(params or {})}
    out = []
    for s in SETTINGS:
        if not _applies(s, method, known_intrinsics, matcher, num_threads):
            continue
        v = s.value
        if isinstance(v, Param):
            v = known.get(v.name, f"<{v.name}>")
        out.append({"stage": s.stage, "path": s.path, "value": v, "source": s.source, "reason": s.reason})
    return out


@dataclass(frozen=True)
class SfmBaseline:
    """``colmap`` / ``glomap`` with its variant; a :class:`~orbit_dataset.baselines.protocol.Method`.

    Attributes:
        method: ``"colmap"`` (incremental mapping) or ``"glomap"`` (global mapping).
        known_intrinsics: fix the clip's K (PINHOLE, not refined) instead of estimating SIMPLE_RADIAL.
        matcher: ``"exhaustive"`` (the paper's) or ``"sequential"``.
        sequential_overlap: frames matched ahead with the sequential matcher.
        seed, num_threads: repeatability (1 thread: deterministic; -1: all cores, pycolmap's default).

    Every other option is pycolmap 4.2.1's default, or one of :data:`SETTINGS` (the paper's, the
    variant's, or a listed deviation with its reason), which :meth:`options` writes into ``run.json``.
    """

    method: str = "colmap"
    known_intrinsics: bool = False
    matcher: str = "exhaustive"
    sequential_overlap: int = 10
    seed: int = 0
    num_threads: int = 1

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
        """pycolmap's defaults (:class:`SfmOptions`' own) but for the paper's BA tolerance and the variant."""
        return SfmOptions(matcher=self.matcher, mapper=MAPPERS[self.method], seed=self.seed,
                          num_threads=self.num_threads, ba_function_tolerance=PAPER_BA_FUNCTION_TOLERANCE,
                          sequential_overlap=self.sequential_overlap)

    def settings(self, params: dict | None = None) -> list[dict]:
        """This run's :data:`SETTINGS` (values resolved; see :func:`settings_for`)."""
        return settings_for(self.method, known_intrinsics=self.known_intrinsics, matcher=self.matcher,
                            seed=self.seed, num_threads=self.num_threads, overlap=self.sequential_overlap,
                            params=params)

    def camera(self, K: np.ndarray, width: int, height: int) -> CameraSpec:
        """One camera per clip: the stored K fixed (PINHOLE), or SIMPLE_RADIAL estimated from scratch."""
        if self.known_intrinsics:
            return CameraSpec(width, height, K=K, model="PINHOLE", fixed=True)
        return CameraSpec(width, height, K=None, model="SIMPLE_RADIAL", fixed=False)

    def options(self) -> dict:
        """Every option (JSON-able): the variant, the SfmOptions with pycolmap's version, the camera
        model, the supplement settings that have no pycolmap option, and every setting that is not
        pycolmap's default (``settings``; ``deviations``: those that are neither the paper's nor the variant's)."""
        settings = self.settings()
        return {"method": self.method, "known_intrinsics": self.known_intrinsics,
                "camera_model": "PINHOLE" if self.known_intrinsics else "SIMPLE_RADIAL",
                "intrinsics": "fixed to the clip's K" if self.known_intrinsics else "estimated (one camera per clip)",
                "sfm": self.sfm_options().to_dict(), "keep": "largest model",
                "paper_settings_unmapped": dict(PAPER_SETTINGS_UNMAPPED), "settings": settings,
                "deviations": [d for d in settings if d["source"] == DEVIATION]}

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


__all__ = ["DEVIATION", "MAPPERS", "PAPER", "PAPER_BA_FUNCTION_TOLERANCE", "PAPER_SETTINGS_UNMAPPED", "SETTINGS",
           "STAGES", "VARIANT", "Param", "Setting", "SfmBaseline", "settings_for"]
