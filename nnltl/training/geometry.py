"""The regions file (name -> {lo, hi, dims}, plus a workspace) and the MPC targets it defines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
import yaml

from nnltl.config.stages import resolve_path
from nnltl.errors import ConfigError, SpecError
from nnltl.problem.regions import Region, make_region


def load_regions(path: str | Path, n_states: int = 6) -> tuple[dict[str, Region], Region | None]:
    """Regions and workspace from a YAML file {regions: {name: {lo, hi, dims}}, workspace: {...}, region_dims}."""
    file = resolve_path(str(path))
    if not file.is_file():
        raise ConfigError(f"regions file not found: {file}")
    data = yaml.safe_load(file.read_text()) or {}
    if not isinstance(data.get("regions"), dict) or not data["regions"]:
        raise ConfigError(f"{file} has no 'regions' mapping")
    dims = data.get("region_dims", [0, 1, 2])
    try:
        regions = {name: make_region(name, spec, dims, n_states) for name, spec in data["regions"].items()}
        workspace = make_region("workspace", data["workspace"], dims, n_states) if "workspace" in data else None
    except SpecError as exc:
        raise ConfigError(f"{file}: {exc}") from None
    return regions, workspace


def rest_state_at(region: Region, n_states: int) -> npt.NDArray[np.float64]:
    """The MPC target: the region's centre on its dims, every other state (velocity) zero."""
    if max(region.dims) >= n_states:
        raise ConfigError(f"region {region.name} uses dims {list(region.dims)}, the system has {n_states} states")
    x = np.zeros(n_states)
    x[list(region.dims)] = region.center
    return x
