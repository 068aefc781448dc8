"""Exceptions raised by orbit-dataset.

Every error derives from :class:`OrbitError`, and each subclass also derives
from the built-in exception a caller would naturally catch (``ValueError``,
``FileNotFoundError``, ...), so ``except ValueError`` keeps working. Messages
name the offending value and say how to fix it.
"""

from __future__ import annotations


class OrbitError(Exception):
    """Base class of every error raised by orbit-dataset."""


class InvalidInputError(OrbitError, ValueError):
    """An argument has the wrong shape, range or type (the message names it)."""


class ConventionError(InvalidInputError):
    """A pose, rotation or intrinsics matrix violates the declared conventions
    (not orthonormal, not finite, wrong shape)."""


class OrbitFileNotFoundError(OrbitError, FileNotFoundError):
    """A file the caller named does not exist."""


class VideoError(OrbitError, OSError):
    """A video could not be opened, decoded or encoded."""


class FrameNotFoundError(OrbitError, LookupError):
    """No decoded frame lies within the tolerance of a requested timestamp."""
