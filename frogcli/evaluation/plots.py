"""Figures for evaluation reports, drawn off-screen with matplotlib's Agg canvas.

A :class:`~matplotlib.figure.Figure` with its own Agg canvas needs no pyplot and does not
switch the process-wide backend, so reports can be written from any program that imports
frog (including one with its own GUI backend).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def agg_figure(figsize: tuple[float, float], dpi: int = 100) -> Figure:
    """A new figure (``figsize`` in inches) on an Agg canvas, ready for ``savefig``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig
