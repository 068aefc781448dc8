"""Built dataset folders: the folder contract shared with the builder (layout, manifest,
render keys), loading through Hugging Face ``datasets`` with frames decoded lazily, and
export of the ground truth as COLMAP, TUM or nerfstudio files. ``orbit_dataset.load``
(:mod:`orbit_dataset.dataset.loading`) builds what is missing and loads it; it is not
imported here, so that the builder can use this package without importing the loader.
"""


from orbit_dataset.dataset.export import export, export_rows
from orbit_dataset.dataset.frames import FrameDecoder, with_frames
from orbit_dataset.dataset.layout import Manifest, build_command, load_hint
from orbit_dataset.dataset.render_keys import RenderSettings, clip_key, missing_clips
from orbit_dataset.dataset.rows import features, tag_filters

__all__ = [
    "FrameDecoder", "Manifest", "RenderSettings", "build_command", "clip_key", "export",
    "export_rows", "features", "load_hint", "missing_clips", "tag_filters", "with_frames"
]
