"""Regions on a figure's panels: boxes drawn in depth order, their names placed where they cover
nothing small, and a note where two regions overlap only in a projection."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.patheffects import withStroke
from matplotlib.transforms import Bbox
from mpl_toolkits.mplot3d import Axes3D
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from nnltl.figures.style import ArtistStyle, PlotStyle
from nnltl.problem.regions import Labeller, Region

REGION_ZORDER = 1.0  # regions under everything else; a region nearer the viewer a little higher
NAME_ZORDER = 6.0  # region names over the reach sets and trajectories
NAME_GAP = 8.0  # pixels between a region and a name placed outside it
NAME_STYLE: ArtistStyle = {
    "fontsize": 9,
    "weight": "bold",
    "zorder": NAME_ZORDER,
    "path_effects": [withStroke(linewidth=2.5, foreground="white")],
}  # a halo: legible over sets and lines


def opaque(colour: str, alpha: float) -> tuple[float, float, float]:
    """colour at `alpha` over white, as an opaque colour: a region in front hides the one behind
    instead of blending with it (which would read as the two overlapping)."""
    r, g, b = to_rgb(colour)
    return alpha * r + (1 - alpha), alpha * g + (1 - alpha), alpha * b + (1 - alpha)


def axes_3d(ax: Axes) -> Any:
    """A 3-D panel as the Axes3D it is (made with projection="3d"); mpl_toolkits ships no types."""
    if not isinstance(ax, Axes3D):
        raise TypeError(f"a 3-D view drawn on a {type(ax).__name__}, not an Axes3D")
    return ax


def renderer(fig: Figure) -> RendererAgg:
    """The renderer of a figure drawn on an Agg canvas (every figure here is), to measure texts."""
    if not isinstance(fig.canvas, FigureCanvasAgg):
        raise TypeError(f"a figure on a {type(fig.canvas).__name__}, not on an Agg canvas")
    agg: RendererAgg = fig.canvas.get_renderer()
    return agg


def shown(labeller: Labeller, view: tuple[int, ...]) -> list[Region]:
    """The regions over the view's axes, back to front: by their centres along the axes the view
    hides, the larger coordinate nearer the viewer (the top-down view shows the higher region in front)."""

    def depth(r: Region) -> tuple[float, ...]:
        return tuple(r.center[r.dims.index(d)] for d in r.dims if d not in view)

    return sorted((r for r in labeller.regions if set(view) <= set(r.dims)), key=depth)


def _span(r: Region, dims: tuple[int, ...]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    idx = [r.dims.index(d) for d in dims]
    return r.lo[idx], r.hi[idx]


def projection_overlaps(labeller: Labeller, view: tuple[int, ...]) -> list[tuple[Region, Region, int]]:
    """(front, back, d): pairs of regions whose boxes overlap on the view but are apart along the hidden
    axis d (front has the larger coordinate there)."""
    pairs = []
    for a, b in itertools.combinations(shown(labeller, view), 2):
        (alo, ahi), (blo, bhi) = _span(a, view), _span(b, view)
        if np.any(np.minimum(ahi, bhi) <= np.maximum(alo, blo)):
            continue  # no common area on the view
        for d in (d for d in a.dims if d in b.dims and d not in view):
            (lo_a,), (hi_a,) = _span(a, (d,))
            (lo_b,), (hi_b,) = _span(b, (d,))
            if hi_a < lo_b or hi_b < lo_a:
                pairs.append((a, b, d) if lo_a > lo_b else (b, a, d))
                break
    return pairs


def overlap_note(labeller: Labeller, view: tuple[int, ...], style: PlotStyle = PlotStyle()) -> str:
    """One line per pair that overlaps only in this view, saying which is drawn in front (axes named by `style`)."""
    return "\n".join(
        f"{f.name} in front of {b.name}: apart in {style.axis_name(d)}, they do not meet"
        for f, b, d in projection_overlaps(labeller, view)
    )


def draw_regions(ax: Axes, labeller: Labeller, view: tuple[int, ...], style: Callable[[str], ArtistStyle]) -> None:
    """Every region over the view's axes, back to front, as a rectangle (2-D) or a box (3-D) with
    its name above it (3-D; 2-D names are placed after the layout, `name_regions`). `style(name)`
    gives facecolor, edgecolor, alpha and optionally linestyle; a filled region is drawn opaque."""
    for k, r in enumerate(shown(labeller, view)):
        lo, hi = _span(r, view)
        st = dict(style(r.name))
        alpha = st.pop("alpha", 1.0)
        face = "none" if st["facecolor"] == "none" else opaque(st["facecolor"], alpha)
        if len(view) == 2:
            st.update(facecolor=face, zorder=REGION_ZORDER + 0.01 * k)
            ax.add_patch(
                Rectangle((float(lo[0]), float(lo[1])), float(hi[0] - lo[0]), float(hi[1] - lo[1]), lw=1.0, **st)
            )
        else:
            faces = {"facecolor": face, "alpha": alpha} if face != "none" else {"facecolor": (0, 0, 0, 0)}
            axes_3d(ax).add_collection3d(Poly3DCollection(box_faces(lo, hi), edgecolor=st["edgecolor"], **faces))
            axes_3d(ax).text(
                (lo[0] + hi[0]) / 2,
                (lo[1] + hi[1]) / 2,
                hi[2],
                r.name,
                ha="center",
                va="bottom",
                fontsize=8,
                weight="bold",
                zorder=NAME_ZORDER,
            )


def box_faces(lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64]) -> list[npt.NDArray[np.float64]]:
    """The six faces of the 3-D box lo..hi."""
    c = np.array(list(itertools.product(*zip(lo, hi, strict=True))))
    idx = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    return [c[i] for i in idx]


def name_regions(fig: Figure, ax: Axes, labeller: Labeller, view: tuple[int, ...]) -> None:
    """Each region's name on a 2-D panel, after the layout is final: at its centre when the name fits
    inside it, on no region drawn in front of it and no other name; else outside, on the side where it covers no
    other region and stays in the panel, with a leader line to the region."""
    measure = renderer(fig)
    ax.apply_aspect()
    regions = shown(labeller, view)
    boxes = {r.name: Bbox(ax.transData.transform(np.stack(_span(r, view)))) for r in regions}
    frame = ax.bbox
    placed: list[Bbox] = []
    for r in sorted(regions, key=lambda r: -boxes[r.name].width * boxes[r.name].height):  # large ones first
        box = boxes[r.name]
        cx, cy = np.mean(_span(r, view), axis=0)
        text = ax.text(float(cx), float(cy), r.name, ha="center", va="center", clip_on=True, **NAME_STYLE)
        extent = text.get_window_extent(measure)
        fits = extent.width + 4 <= box.width and extent.height + 2 <= box.height
        others = [b for n, b in boxes.items() if n != r.name]
        front = [
            boxes[q.name] for q in regions[regions.index(r) + 1 :]
        ]  # drawn over r: a name there would read as theirs
        if fits and not any(extent.overlaps(b) for b in front + placed):
            placed.append(extent)
            continue
        text.remove()
        at = _outside_spot(box, extent, frame, others + placed)
        label = Bbox.from_bounds(at[0] - extent.width / 2, at[1] - extent.height / 2, extent.width, extent.height)
        to = np.clip(at, box.min, box.max)  # the leader line ends on the region's nearest point
        inverse = ax.transData.inverted()
        ax.annotate(
            r.name,
            tuple(inverse.transform(to)),
            xytext=tuple(inverse.transform(at)),
            ha="center",
            va="center",
            **NAME_STYLE,
            arrowprops={"arrowstyle": "-", "lw": 0.7, "color": "black", "shrinkA": 1, "shrinkB": 0},
        )
        placed.append(label)


def _outside_spot(box: Bbox, extent: Bbox, frame: Bbox, avoid: list[Bbox]) -> npt.NDArray[np.float64]:
    """Display centre for a name of size `extent` beside `box`: below, above, right, left, or diagonal,
    the first one inside `frame` that meets nothing in `avoid`; else the one that meets least."""
    w, h = extent.width / 2 + NAME_GAP, extent.height / 2 + NAME_GAP
    cx, cy = box.corners().mean(axis=0)
    spots = [
        (cx, box.y0 - h),
        (cx, box.y1 + h),
        (box.x1 + w, cy),
        (box.x0 - w, cy),
        (box.x1 + w, box.y0 - h),
        (box.x0 - w, box.y0 - h),
        (box.x1 + w, box.y1 + h),
        (box.x0 - w, box.y1 + h),
    ]

    def cost(spot: tuple[float, float]) -> tuple[int, int]:
        label = Bbox.from_bounds(spot[0] - extent.width / 2, spot[1] - extent.height / 2, extent.width, extent.height)
        inside = (
            frame.containsx(label.x0)
            and frame.containsx(label.x1)
            and frame.containsy(label.y0)
            and frame.containsy(label.y1)
        )
        return (0 if inside else 1, sum(label.overlaps(b) for b in avoid))

    return np.array(min(spots, key=cost))
