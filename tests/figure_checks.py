"""Checks every figure lfsmc writes must pass (tests/test_plot.py, the comparison's and the
studies' figures): its PNG's size, axis labels with units, legends in words and off the data.
"""

from __future__ import annotations

import re
import struct
from pathlib import Path

import numpy as np

#: The narrowest a written figure may be [pixels].
MIN_WIDTH = 1000

#: A unit in brackets at the end of an axis label: "d [m]", "$v_L$ [m/s]".
UNIT = re.compile(r"\[[^\]]+\]$")

#: What a legend entry must not be: a matplotlib format or marker code such as "(o)", "(D)".
MARKER_CODE = re.compile(r"\((?:[.,ov^<>1-8spP*hH+xXdD|_]|--|-\.|:)\)")


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) of a PNG from its header."""
    data = path.read_bytes()[:24]
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", data[16:24])


def assert_written_size(path: Path, fig, dpi: float | None = None) -> None:
    """The file is the figure at its size and ``dpi`` (default: lfsmc.plot.DPI, what lfsmc
    saves figures at), at least MIN_WIDTH wide."""
    from lfsmc.plot import DPI

    width, height = png_size(path)
    want = np.round(fig.get_size_inches() * (dpi or DPI)).astype(int)
    assert (width, height) == tuple(want), (path.name, width, height, want)
    assert width >= MIN_WIDTH, (path.name, width)


def labelled_axes(fig):
    """The figure's data axes (no colour bars)."""
    return [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]


def assert_units(fig, name: str = "") -> None:
    """Every data axes' y label, and the x label of every axes that has one, end in a unit in
    brackets, unless the axis is categorical (its ticks are names, such as plant.kind's) or
    shares its y axis with a labelled panel."""
    fig.canvas.draw()  # the tick labels
    for ax in labelled_axes(fig):
        y = ax.get_ylabel()
        assert UNIT.search(y) or _categorical(ax.get_yticklabels()) or (not y and _shares_label(ax)), (name, "y", y)
        x = ax.get_xlabel()
        if x:
            assert UNIT.search(x) or _categorical(ax.get_xticklabels()), (name, "x", x)


def _categorical(ticks) -> bool:
    """Tick labels that are names, not numbers."""
    texts = [t.get_text().replace("\u2212", "-") for t in ticks if t.get_text()]
    if not texts:
        return False
    try:
        [float(t.strip("$")) for t in texts]
    except ValueError:
        return not any(t.startswith("$") for t in texts)  # log ticks are mathtext numbers
    return False


def _shares_label(ax) -> bool:
    """A panel whose row has a labelled panel (the same quantity across a row of panels, or
    a shared y axis)."""
    shared = ax.get_shared_y_axes().get_siblings(ax)
    if any(other is not ax and UNIT.search(other.get_ylabel()) for other in shared):
        return True
    spec = ax.get_subplotspec()
    row = spec.rowspan if spec is not None else None
    return row is not None and any(
        other is not ax
        and other.get_subplotspec() is not None
        and other.get_subplotspec().rowspan == row
        and UNIT.search(other.get_ylabel())
        for other in labelled_axes(ax.figure)
    )


def legends(fig):
    """Every legend of the figure: the axes' and the figure's own."""
    out = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return out + list(fig.legends)


def assert_legends_in_words(fig, name: str = "") -> None:
    """Every legend entry is words, none a marker or line code."""
    for legend in legends(fig):
        for text in legend.get_texts():
            label = text.get_text()
            assert label.strip() and not MARKER_CODE.search(label), (name, label)


def assert_legends_off_the_data(fig, name: str = "") -> None:
    """No legend overlaps the area of a data axes."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = [ax.get_window_extent(renderer) for ax in labelled_axes(fig)]
    for legend in legends(fig):
        box = legend.get_window_extent(renderer)
        for axes_box in boxes:
            overlap_w = min(box.x1, axes_box.x1) - max(box.x0, axes_box.x0)
            overlap_h = min(box.y1, axes_box.y1) - max(box.y0, axes_box.y0)
            assert overlap_w <= 1 or overlap_h <= 1, (name, [t.get_text() for t in legend.get_texts()][:3])


def assert_readable(fig, name: str = "") -> None:
    """Units, legends in words and off the data."""
    assert_units(fig, name)
    assert_legends_in_words(fig, name)
    assert_legends_off_the_data(fig, name)
