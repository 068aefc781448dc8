"""Helpers for error and progress messages (pure Python and numpy)."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np


def preview(items: Iterable, n: int = 8) -> str:
    """``a, b, c, ... (N in all)``: a list shortened for a message; ``none`` when empty."""
    items = [str(i) for i in items]
    if not items:
        return "none"
    return ", ".join(items[:n]) + (f", ... ({len(items)} in all)" if len(items) > n else "")


def show_value(value) -> str:
    """``repr`` of a value for a message, with numpy scalars shown as plain Python numbers
    (``1305031128.690449``, not ``np.float64(1305031128.690449)``)."""
    return repr(value.item() if isinstance(value, np.generic) else value)
