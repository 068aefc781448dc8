"""``orbit show``: 3D views of a clip (ground truth, frames, predictions aligned as ``orbit eval``
aligns them) and of an ``orbit annotate`` folder, written as rerun recordings.

* :mod:`~orbit_dataset.viewer.scene`: what a clip view holds (no viewer library needed);
* :mod:`~orbit_dataset.viewer.annotation`: what an annotation review holds;
* :mod:`~orbit_dataset.viewer.recording`: the ``.rrd`` writer (rerun-sdk, the ``[viewer]`` extra,
  imported lazily).
"""
