"""orbit-dataset: rebuild, load and score the ORBIT camera-pose benchmark.

The package ships metadata only (source URLs, ground-truth trajectories, rotation
seeds and render parameters); the builder re-renders every clip locally and the
loader serves it through Hugging Face ``datasets``. Conventions (pose direction,
axes, pixel centres, equirectangular mapping, Euler order) are declared once in
:mod:`orbit_dataset.conventions`.
"""

from .conventions import CONVENTIONS
from .errors import OrbitError

__version__ = "0.1.0"

__all__ = ["CONVENTIONS", "OrbitError", "__version__", "load"]
def load(*args, **kwargs): from .loading import load as _load; return _load(*args, **kwargs)  # noqa: E702,E704 - see orbit_dataset.loading.load
