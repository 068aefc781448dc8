"""Evaluation: Sim(3)/SE(3) alignment, the paper's metrics (ATE, RPE-t, RPE-r) equal to
evo's, per-clip scoring with the fill and failure rules, the paper's tables, and the
``orbit eval`` report (JSON, CSV, text, plots).
"""


from orbit_dataset.evaluation.alignment import Similarity, fit_alignment, umeyama
from orbit_dataset.evaluation.metrics import ate, rpe_evo, trajectory_metrics
from orbit_dataset.evaluation.report import EvalReport, evaluate_predictions, read_report, write_report
from orbit_dataset.evaluation.scoring import (
    ClipMetrics,
    FailureThresholds,
    by_group,
    evaluate_clip,
    failure_sweep,
    summarize,
)

__all__ = [
    "ClipMetrics", "EvalReport", "FailureThresholds", "Similarity", "ate", "by_group",
    "evaluate_clip", "evaluate_predictions", "failure_sweep", "fit_alignment", "read_report",
    "rpe_evo", "summarize", "trajectory_metrics", "umeyama", "write_report"
]
