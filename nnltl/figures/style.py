"""The figures' style settings from the `plots:` config (colour map, size, resolution, state names), checked
before the run without importing matplotlib (it is imported where the figures are drawn)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from nnltl.errors import ConfigError

# Keyword arguments of a matplotlib artist (facecolor, edgecolor, lw, ...), as the figures pass them on.
ArtistStyle = dict[str, Any]

DEFAULT_AXIS_NAMES = ("p_x", "p_y", "p_z", "v_x", "v_y", "v_z")


@dataclass(frozen=True)
class PlotStyle:
    """colour_map: the matplotlib colour map of the reach sets' step colouring; panel_size: inches (width,
    height) of one projection panel; dpi: the PNGs' pixels per inch; axis_names: state dimension d is
    called axis_names[d] (x<d> beyond the list)."""

    colour_map: str = "viridis"
    panel_size: tuple[float, float] = (4.6, 5.2)
    dpi: int = 110
    axis_names: tuple[str, ...] = DEFAULT_AXIS_NAMES

    def axis_name(self, d: int) -> str:
        return self.axis_names[d] if d < len(self.axis_names) else f"x{d}"


def style_from_config(plots: Mapping[str, Any]) -> PlotStyle:
    """The style the `plots:` keys set (a missing key keeps its default); a bad value is a one-line ConfigError."""
    default = PlotStyle()
    colour_map = plots.get("colour_map", default.colour_map)
    if not isinstance(colour_map, str) or (colour_map != default.colour_map and not _known_colour_map(colour_map)):
        raise ConfigError(
            f"plots.colour_map must be a matplotlib colour map name (e.g. viridis, plasma, cividis), got {colour_map!r}"
        )
    size = plots.get("panel_size", default.panel_size)
    if not (_sequence(size) and len(size) == 2 and all(_number(v) and 1 <= v <= 40 for v in size)):
        raise ConfigError(
            f"plots.panel_size must be [width, height] in inches, each >= 1 and <= 40, got {_shown(size)}"
        )
    dpi = plots.get("dpi", default.dpi)
    if not (_number(dpi) and float(dpi).is_integer() and 20 <= dpi <= 600):
        raise ConfigError(f"plots.dpi must be an integer >= 20 and <= 600, got {dpi!r}")
    names = plots.get("axis_names", default.axis_names)
    if not (_sequence(names) and all(isinstance(n, str) and n.strip() for n in names)):
        raise ConfigError(
            f"plots.axis_names must be a list of names of the state dimensions (e.g. [p_x, p_y]), got {_shown(names)}"
        )
    return PlotStyle(colour_map, (float(size[0]), float(size[1])), int(dpi), tuple(names))


def _known_colour_map(name: str) -> bool:
    """True when matplotlib registers a colour map of this name (matplotlib alone, not pyplot: a fraction of a second)."""
    import matplotlib

    return name in matplotlib.colormaps


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _sequence(value: Any) -> bool:
    return isinstance(value, Sequence) and not isinstance(value, str)  # a list, a tuple, OmegaConf's ListConfig


def _shown(value: Any) -> str:
    return repr(list(value)) if _sequence(value) else repr(value)
