"""Figures without pyplot: an Agg canvas and PNG saving, shared by the studies, assess --plot and history --plot."""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

#: Every PNG is saved at DPI with no tight bbox, so its pixel size is its size in inches x DPI.
DPI = 100


def new_figure(width: float, height: float) -> Figure:
    """A pyplot-free figure on an Agg canvas, width x height inches (no GUI, no global state)."""
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: Path) -> str:
    """Save as PNG at DPI and return the file name (for the report's relative links)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, format="png")
    return path.name
