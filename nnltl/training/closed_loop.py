"""Closed-loop simulation checks of trained controllers from the case studies' initial sets."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from nnltl.problem.plant import LinearSystem
from nnltl.problem.regions import Region

Policy = Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]]


def sample_ellipsoid(
    rng: np.random.Generator, centre: npt.ArrayLike, semi_axes: npt.ArrayLike, k: int, surface_fraction: float = 0.5
) -> npt.NDArray[np.float64]:
    """k points of the axis-aligned ellipsoid: a fraction on its surface (the extremes), the rest uniform inside."""
    c, a = np.asarray(centre, dtype=float), np.asarray(semi_axes, dtype=float)
    d = rng.standard_normal((k, c.size))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    n_surface = round(surface_fraction * k)
    radius = np.ones(k)
    radius[n_surface:] = rng.random(k - n_surface) ** (1.0 / c.size)
    points: npt.NDArray[np.float64] = c + a * d * radius[:, None]
    return points


def rollout(system: LinearSystem, policy: Policy, x0: npt.NDArray[np.float64], steps: int) -> npt.NDArray[np.float64]:
    """Trajectories (steps + 1, k, n) of u = Proj_U(policy(x)) from the batch x0."""
    traj = np.empty((steps + 1, *x0.shape))
    traj[0] = x0
    for t in range(steps):
        traj[t + 1] = system.step(traj[t], policy(traj[t]), t)
    return traj


def first_true_step(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.intp]:
    """Per column, the first row index where mask is True (-1 if never)."""
    hit = mask.any(axis=0)
    return np.where(hit, mask.argmax(axis=0), -1)


def summarise(traj: npt.NDArray[np.float64], goal: Region, others: Mapping[str, Region]) -> dict[str, Any]:
    """Settling steps into goal (and into its inner half), contact with the other regions at steps
    1..H before each trajectory's entry, clearance (inf-norm; < 0: inside), spread of the final states."""
    T, k, _ = traj.shape
    inside = np.stack([goal.contains_points(x) for x in traj])  # (T, k)
    entry = first_true_step(inside)
    all_inside = np.flatnonzero(inside.all(axis=1))
    h_all = int(all_inside[0]) if all_inside.size else None
    stays = bool(h_all is not None and inside[h_all:].all())
    half_width = (goal.hi - goal.lo).min() / 2
    deep = np.flatnonzero([goal.margin(x).min() >= half_width / 2 for x in traj])
    horizon = h_all if h_all is not None else T - 1
    contacts: dict[str, dict[str, Any]] = {}
    for name, region in others.items():
        hits = np.stack([region.contains_points(x) for x in traj[1 : horizon + 1]])  # x_0's symbol is already read
        before_entry = hits & (np.arange(1, horizon + 1)[:, None] < np.where(entry < 0, T, entry)[None, :])
        margins = np.stack([region.margin(x) for x in traj[1 : horizon + 1]])
        contacts[name] = {
            "trajectories_touching_before_entry": int(before_entry.any(axis=0).sum()),
            "clearance": float(-margins.max()),
        }
    final = traj[-1]
    return {
        "samples": k,
        "steps_simulated": T - 1,
        "steps_until_all_inside": h_all,
        "all_stay_inside_after": stays,
        "entry_step": {
            "min": int(entry[entry >= 0].min()) if (entry >= 0).any() else None,
            "max": int(entry.max()) if (entry >= 0).all() else None,
            "never": int((entry < 0).sum()),
        },
        "steps_until_all_in_inner_half": int(deep[0]) if deep.size else None,
        "goal_margin_at_all_inside": float(goal.margin(traj[h_all]).min()) if h_all is not None else None,
        "contacts": contacts,
        "final_position_min": final[:, list(goal.dims)].min(0).tolist(),
        "final_position_max": final[:, list(goal.dims)].max(0).tolist(),
        "final_goal_margin_min": float(goal.margin(final).min()),
        "final_speed_max": float(np.abs(final[:, [d for d in range(final.shape[1]) if d not in goal.dims]]).max()),
    }
