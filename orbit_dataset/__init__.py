"""orbit-dataset: rebuild, load and score the ORBIT camera-pose benchmark.

The package ships metadata only (source URLs, ground-truth trajectories, rotation
seeds and render parameters); the builder re-renders every clip locally and the
loader serves it through Hugging Face ``datasets``. Conventions (pose direction,
axes, pixel centres, equirectangular mapping, Euler order) are declared once in
:mod:`orbit_dataset.conventions`.
"""

from orbit_dataset.conventions import CONVENTIONS
from orbit_dataset.errors import OrbitError

__version__ = "0.1.0"

__all__ = ["CONVENTIONS", "OrbitError", "__version__", "load"]


def __getattr__(name: str):
    """``orbit_dataset.load`` is :func:`orbit_dataset.dataset.loading.load` itself (its signature and
    docstring show in ``help``), imported on first use so that ``import orbit_dataset`` stays light."""
    if name == "load":
        from orbit_dataset.dataset.loading import load

        globals()["load"] = load
        return load
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
