"""Headless matplotlib figures saved atomically."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["new_figure", "save_figure"]


def new_figure(width_in: float = 8.0, height_in: float = 7.0):
    """A figure on the non-interactive Agg canvas (no display needed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, out: str | os.PathLike) -> Path:
    """Write ``fig`` to ``out`` (format from the suffix) atomically."""
    from cleanbot.core.atomic import atomic_open

    out = Path(out)
    fmt = out.suffix.lstrip(".").lower() or "png"
    with atomic_open(out, "wb") as fh:
        fig.savefig(fh, format=fmt, bbox_inches="tight")
    return out
