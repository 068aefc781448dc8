"""``orbit build`` / ``verify`` / ``status``: render the selected clips of a release into a
dataset folder (state, rows, card), re-check built clips, and report what a folder holds.
"""


from orbit_builder.assemble.report import BuildReport, ClipResult
from orbit_builder.assemble.runner import BuildConfig, build, open_release, resolve_release
from orbit_builder.assemble.status import folder_status, format_status
from orbit_builder.assemble.steps import BuildPlan
from orbit_builder.assemble.verify import verify_folder

__all__ = [
    "BuildConfig", "BuildPlan", "BuildReport", "ClipResult", "build", "folder_status", "format_status",
    "open_release", "resolve_release", "verify_folder"
]
