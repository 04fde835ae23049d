"""How every figure draws its series, so that each one can be told apart and none is hidden.

Three rules, checked for every figure kind by tests/test_figure_legibility.py:

- a distinct look per series: a colour of the 10-colour cycle and, past 10 series, a line style
  (11 teachers once drew Uniform and the eleventh in the same blue);
- a legend entry for every series, placed beside the panels, never over the data;
- nothing drawn over a series: reference lines (a thesis value, a power target) lie beneath the
  series, and each series is drawn a little narrower than the one before, so that one that
  coincides with an earlier one (two seeds that both stay at 0) leaves the earlier one showing
  on both sides.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, no display
from matplotlib.axes import Axes
from matplotlib.figure import Figure

COLOURS = tuple(matplotlib.colormaps["tab10"].colors)
LINE_STYLES = ("-", "--", "-.", ":")
WIDEST, NARROWEST = 2.6, 1.1  # points: the first series and the last
SERIES_ZORDER, REFERENCE_ZORDER = 2.0, 1.5  # a reference line lies under every series


def series_style(index: int, count: int) -> dict[str, Any]:
    """The look of series `index` of `count` in one panel (or one shared legend): matplotlib
    keyword arguments for `plot` (color, linestyle, linewidth, zorder)."""
    if not 0 <= index < count:
        raise ValueError(f"series {index} of {count}")
    step = (WIDEST - NARROWEST) / max(count - 1, 1)
    return {
        "color": COLOURS[index % len(COLOURS)],
        "linestyle": LINE_STYLES[index // len(COLOURS) % len(LINE_STYLES)],
        "linewidth": WIDEST - step * index,
        # later series above earlier ones, all above the reference lines
        "zorder": SERIES_ZORDER + index / (10 * count),
    }


def series_colour(index: int) -> tuple[float, float, float]:
    """The colour of series `index` for a filled series (bars, bands): the same cycle."""
    return COLOURS[index % len(COLOURS)]


def reference_line(ax: Axes, y: float, label: str | None = None, **style: Any) -> None:
    """A horizontal guide at `y` (a thesis value, a target) beneath every series: a series on
    the same value is drawn over it, not hidden by it. Unlabelled it is a guide, not a series."""
    ax.axhline(
        y,
        **{"color": "0.45", "linestyle": "--", "linewidth": 1.0, "zorder": REFERENCE_ZORDER,
           "label": label if label is not None else "_reference", **style},
    )  # fmt: skip


def legend_beside(ax: Axes, **options: Any) -> None:
    """The panel's legend outside its data, at its right (constrained or tight layout makes
    room for it); nothing if the panel has no labelled series."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles, labels, **{"loc": "upper left", "bbox_to_anchor": (1.01, 1.0),
                  "borderaxespad": 0.0, "fontsize": "small", **options})  # fmt: skip


def shared_legend(fig: Figure, axes: Sequence[Axes], **options: Any) -> None:
    """One legend for panels that draw the same series (each label once, in the order first
    drawn), under the panels; the figure needs constrained layout, which keeps it off them."""
    seen: dict[str, Any] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(label, handle)
    if seen:
        columns = min(len(seen), options.pop("ncols", 4))
        fig.legend(list(seen.values()), list(seen), **{"loc": "outside lower center",
                   "ncols": columns, "fontsize": "small", **options})  # fmt: skip
