"""The render side of a build: decode a source once, render every clip cut from it
(:mod:`~orbit_builder.render.pipeline`), and the per-source unit of work a build worker
runs (:mod:`~orbit_builder.render.group`).
"""


from orbit_builder.render.group import GroupTask, render_group
from orbit_builder.render.pipeline import ClipJob, RenderStats, render_source

__all__ = [
    "ClipJob", "GroupTask", "RenderStats", "render_group", "render_source"
]
