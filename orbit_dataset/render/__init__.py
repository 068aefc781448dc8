"""Rendering: equirectangular 360° frames -> perspective views (the pixels of every clip),
equi-angular cubemap conversion; :mod:`orbit_dataset.render.panorama_view` is ``orbit view``'s
single-view render of an image or video file.
"""


from orbit_dataset.render.cubemap import eac_from_equirect, equirect_from_eac
from orbit_dataset.render.perspective import (
    Projector,
    YUV420Projector,
    max_axis_latitude_deg,
    render_perspective,
)
from orbit_dataset.render.source import EquirectSource

__all__ = [
    "EquirectSource", "Projector", "YUV420Projector", "equirect_from_eac", "eac_from_equirect",
    "max_axis_latitude_deg", "render_perspective"
]
