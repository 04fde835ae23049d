"""What makes a figure legible, checked on the drawn figure itself (matplotlib's artists in
display coordinates), independently of how tscl/reports/style.py draws it:

- every labelled series (line, filled area, bar group) has a legend entry that looks like it;
- two series with different labels do not look alike (colour, line style, hatch);
- no legend covers any drawn data (a line, a band, an area, a bar);
- no labelled line is hidden under a solid line at least as wide drawn after it.

`problems(fig)` lists what fails, in words, so that a test shows which series and why.
"""

from __future__ import annotations

import numpy as np
from matplotlib.collections import Collection
from matplotlib.colors import to_hex
from matplotlib.container import BarContainer
from matplotlib.lines import Line2D
from matplotlib.patches import Patch


def _look(artist) -> tuple:
    if isinstance(artist, Line2D):
        return (
            "line",
            to_hex(artist.get_color()),
            str(artist.get_linestyle()),
            artist.get_marker(),
        )
    if isinstance(artist, Collection):
        faces = artist.get_facecolor()
        return ("area", to_hex(faces[0]) if len(faces) else "none", artist.get_hatch() or "")
    if isinstance(artist, Patch):
        return ("area", to_hex(artist.get_facecolor()), artist.get_hatch() or "")
    raise TypeError(artist)


def _series(fig) -> list[tuple[object, str, object]]:
    """(axes, label, representative artist) of every labelled series of the figure."""
    found = []
    for ax in fig.axes:
        for artist in (*ax.lines, *ax.collections):
            label = artist.get_label()
            if label and not label.startswith("_"):
                found.append((ax, label, artist))
        for container in ax.containers:
            if isinstance(container, BarContainer) and not container.get_label().startswith("_"):
                found.append((ax, container.get_label(), container.patches[0]))
    return found


def _legend_entries(fig) -> dict[str, list[tuple]]:
    entries: dict[str, list[tuple]] = {}
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend()] + list(fig.legends)
    for legend in legends:
        for handle, text in zip(legend.legend_handles, legend.get_texts(), strict=True):
            entries.setdefault(text.get_text(), []).append(_look(handle))
    return entries


def _data_paths(fig):
    """(what, display path, filled) of everything drawn in the figure's axes."""
    for ax in fig.axes:
        for line in ax.lines:
            yield _named(line, "line"), line.get_transform().transform_path(line.get_path()), False
        for collection in ax.collections:
            transform = collection.get_transform()
            for path in collection.get_paths():
                yield _named(collection, "band"), transform.transform_path(path), True
        for patch in ax.patches:
            if patch.get_height() if hasattr(patch, "get_height") else True:
                yield "bar", patch.get_transform().transform_path(patch.get_path()), True


def _named(artist, kind: str) -> str:
    label = artist.get_label()
    return f"an unlabelled {kind}" if label.startswith("_") else repr(label)


def _densify(points: np.ndarray, per_segment: int = 8) -> np.ndarray:
    if len(points) < 2:
        return points
    t = np.linspace(0, 1, per_segment, endpoint=False)[None, :, None]
    starts, ends = points[:-1, None, :], points[1:, None, :]
    return np.concatenate([(starts + (ends - starts) * t).reshape(-1, 2), points[-1:]])


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    if len(line) == 1:
        return np.linalg.norm(points - line[0], axis=1)
    a, b = line[:-1], line[1:]
    ab = b - a
    length = np.maximum((ab**2).sum(1), 1e-12)
    t = np.clip(((points[:, None, :] - a[None]) * ab[None]).sum(2) / length[None], 0, 1)
    nearest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - nearest, axis=2).min(1)


def _hidden_lines(fig) -> list[str]:
    found = []
    px_per_point = fig.dpi / 72
    for ax in fig.axes:
        lines = [
            ln for ln in ax.lines if not ln.get_label().startswith("_") and len(ln.get_xdata())
        ]
        order = sorted(range(len(lines)), key=lambda i: (lines[i].get_zorder(), i))
        for position, i in enumerate(order):
            below = lines[i]
            points = _densify(below.get_transform().transform(below.get_xydata()))
            for j in order[position + 1 :]:
                above = lines[j]
                if above.get_linestyle() != "-" or above.get_linewidth() < below.get_linewidth():
                    continue  # a dashed or a narrower line leaves the one under it showing
                path = above.get_transform().transform(above.get_xydata())
                reach = above.get_linewidth() * px_per_point / 2
                if (_distance_to_polyline(points, path) <= reach + 0.5).all():
                    found.append(f"{below.get_label()!r} is hidden under {above.get_label()!r}")
    return found


def problems(fig) -> list[str]:
    """What keeps `fig` from showing every series it draws (empty: none)."""
    fig.canvas.draw()  # legends and layout placed, as they will be saved
    found: list[str] = []
    series = _series(fig)
    entries = _legend_entries(fig)
    looks: dict[tuple, str] = {}
    for _, label, artist in series:
        look = _look(artist)
        if label not in entries:
            found.append(f"series {label!r} has no legend entry")
        elif look not in entries[label]:
            found.append(f"series {label!r} looks {look}, its legend entry {entries[label]}")
        other = looks.setdefault(look, label)
        if other != label:
            found.append(f"series {label!r} and {other!r} look alike: {look}")
    renderer = fig.canvas.get_renderer()
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend()] + list(fig.legends)
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for what, path, filled in _data_paths(fig):
            if len(path.vertices) and path.intersects_bbox(box, filled=filled):
                found.append(f"a legend covers {what}")
    found += _hidden_lines(fig)
    return sorted(set(found))


def series_count(fig) -> int:
    return len({label for _, label, _ in _series(fig)})
