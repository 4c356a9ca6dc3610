"""CROWN through the last W steps of the closed loop, back to the state W steps earlier (lp's `unroll_steps`).

One step of the closed loop, x' = A x + B clip(net(x)) + c, is itself a ReLU network once the state is carried
alongside the controller's layers: a block of layers whose extra rows hold p = x - l, with l a lower bound of x,
so that those ReLUs are stably active and exact. W such blocks in a row, on the zonotope Z_{t+1-W}, form one
network whose output is x_{t+1}; CROWN bounds it as an affine function of Z_{t+1-W}'s generator coefficients,
choosing every earlier step's relaxation for this bound (back-substitution), where the one-step zonotope of
`symbolic.step` fixes each step's relaxation once and carries its gap forward as noise. The hidden bounds of
blocks other than the newest are those found when each was the newest (bounds on every true trajectory from X0,
so the relaxations built from them hold along every true trajectory, which is all a sound bound needs); only the
newest block's are back-substituted, and only for the neurons that CROWN over Z_t alone (the newest block by
itself) leaves unstable, so a step costs about W blocks of back-substitution for those neurons.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from nnltl.errors import ConfigError
from nnltl.problem.layers import Dense, interval_network
from nnltl.problem.plant import LinearSystem
from nnltl.reach.plant_step import PlantStep
from nnltl.sets import ConvexSet
from nnltl_plugins.reach.crown import Alpha, Crown, Layer, _relaxation, clipped_layers, finite_clip, require_finite
from nnltl_plugins.reach.symbolic import InputBox, ZonotopeBatch

# Margin below the state's lower bound for the carried rows p = x - l (relative to the bound's magnitude), so
# that p stays positive through the float round-off of the interval bounds and those ReLUs stay stably active
_SHIFT_MARGIN = 1e-6


@dataclass
class _Block:
    """One step's layers (the last is the linear map to the next state) and their pre-activation bounds."""

    layers: list[Layer]
    bounds: list[tuple[np.ndarray, np.ndarray]]


def step_layers(layers: list[Layer], system: LinearSystem, t: int, lo: np.ndarray, hi: np.ndarray) -> list[Layer]:
    """The closed loop's step t as layers on x, for states in the boxes [lo, hi] (P, n): the clipped controller with
    the rows p = x - l (l below every lo) carried through it, then x' = A (p + l) + B u + c as a linear layer."""
    plant = PlantStep.at(system, t)
    n = plant.A.shape[0]
    u_lo, u_hi = system.u_lo, system.u_hi
    if not (
        np.all(np.isfinite(u_lo)) and np.all(np.isfinite(u_hi))
    ):  # beyond the raw outputs' bounds, clipping is the identity
        raw_lo, raw_hi = interval_network(layers, lo.min(axis=0), hi.max(axis=0))
        u_lo, u_hi = finite_clip(u_lo, u_hi, raw_lo, raw_hi)
    net = clipped_layers(layers, u_lo, u_hi)
    floor = lo.min(axis=0)
    shift = floor - _SHIFT_MARGIN * (1.0 + np.abs(floor) + np.abs(hi).max(axis=0))
    out: list[Layer] = []
    for j, layer in enumerate(net[:-1]):  # the carried rows (>= 0) are exact with or without the ReLU
        W, b, f = layer.W, layer.b, layer.activation
        if not layer.linear and f.name != "relu":
            raise ConfigError(f"reach.unroll_steps carries the state through ReLU layers only, not {f.name}")
        if j == 0:
            out.append(Dense(np.vstack([W, np.eye(n)]), np.r_[b, -shift], f))
        else:
            h, w = W.shape
            out.append(
                Dense(np.block([[W, np.zeros((h, n))], [np.zeros((n, w)), np.eye(n)]]), np.r_[b, np.zeros(n)], f)
            )
    out.append(Dense.of(*plant.layer(net[-1].W, net[-1].b, shift)))  # u = W_u v + b_u
    return out


class UnrolledLoop:
    """The zonotopes of the closed loop, each bounded through the last `window` steps (see the module docstring)."""

    def __init__(
        self,
        layers: list[Layer],
        system: LinearSystem,
        window: int,
        lower_slope: str,
        intermediate: str,
        round_off: tuple[float, float],
        alpha: Alpha | None = None,
        chunk: int = 64,
    ):
        self.layers, self.system, self.window, self.alpha, self.chunk = layers, system, window, alpha, chunk
        self.lower_slope, self.intermediate, self.round_off = lower_slope, intermediate, round_off
        self.states: deque[ZonotopeBatch] = deque(maxlen=window)  # Z_{t+1-W} .. Z_t
        self.blocks: deque[_Block] = deque(maxlen=window - 1)  # blocks t+1-W .. t-1, each with its next state's box

    def step(self, z: ZonotopeBatch, t: int, known: ConvexSet | None = None) -> ZonotopeBatch:
        """Z_{t+1} from Z_t = z (sound: it holds every state at t + 1 of every true trajectory through z; known: a set of
        every state at t). Each piece also gets its hull box (symbolic.InputBox).

        The block's layers are shared by all pieces; the pieces are bounded `chunk` at a time (the same bounds as one
        batch, with arrays small enough to stay in cache: one batch of thousands of pieces is several times slower)."""
        self.states.append(z)
        lo, hi = z.bounds()
        layers = step_layers(self.layers, self.system, t, lo, hi)
        parts = [
            self._bound(layers, np.arange(first, min(first + self.chunk, len(z.c))), t, known)
            for first in range(0, len(z.c), self.chunk)
        ]
        bounds = [
            tuple(np.concatenate([b[k][side] for _, b in parts]) for side in (0, 1)) for k in range(len(parts[0][1]))
        ]
        self.blocks.append(_Block(layers, bounds))
        return ZonotopeBatch.concat([nxt for nxt, _ in parts])

    def _bound(
        self,
        layers: list[Layer],
        rows: np.ndarray,
        t: int,
        known: ConvexSet | None,
    ) -> tuple[ZonotopeBatch, list[tuple[np.ndarray, np.ndarray]]]:
        """Z_{t+1} of the pieces `rows` (with its hull box, symbolic.InputBox), and the pre-activation bounds of their
        newest block (with the next state's box)."""
        start, z = self.states[0].take(rows), self.states[-1].take(rows)
        net = [layer for b in self.blocks for layer in b.layers] + layers
        optimised = {"output": 1, "clip": 3, "all": len(layers)}[self.alpha.layers] if self.alpha is not None else 1
        crown = Crown(
            net,
            start.c,
            start.full_generators(),
            start.M,
            start.V,
            self.intermediate,
            self.alpha,
            len(net) - optimised,
            skip_stable=True,
        )
        for b in self.blocks:
            crown.bounds += [(l[rows], u[rows]) for l, u in b.bounds]
        crown.relax = [
            _relaxation(l, u, layer, "adaptive") for (l, u), layer in zip(crown.bounds, net, strict=False)
        ]  # the earlier blocks' layers, bounded: a prefix of net
        if self.blocks:  # the newest step bounded over Z_t alone first: only the neurons that leaves unstable go deep
            shallow = Crown(layers, z.c, z.full_generators(), z.M, z.V, self.intermediate, skip_stable=True)
            offset = len(net) - len(layers)
            for j in range(len(layers) - 1):
                crown.prior[offset + j] = shallow.add_layer_bounds()
        bnd = crown.output(self.lower_slope)
        bounds = crown.bounds[len(crown.bounds) - len(layers) + 1 :]
        K, L = (bnd.lower_A + bnd.upper_A) / 2, (bnd.lower_Z + bnd.upper_Z) / 2
        k = (bnd.lower_b + bnd.upper_b) / 2
        gap_z = np.einsum("pon,pvn->pov", bnd.upper_Z - bnd.lower_Z, start.V).max(-1)
        e = (bnd.upper_b - bnd.lower_b + np.abs(bnd.upper_A - bnd.lower_A).sum(-1) + gap_z) / 2
        r_abs, r_rel = self.round_off
        v_abs = np.abs(start.V).max(axis=1)[:, :, None]
        magnitude = np.abs(k) + np.abs(K).sum(-1) + e + (np.abs(L) @ v_abs)[..., 0]
        pad = r_abs + r_rel * magnitude
        G = np.concatenate([K, e[:, :, None] * np.eye(len(e[0]))], axis=2)
        require_finite(f"zonotope bounds at time {t + 1}", k, G, pad, L)
        nxt = ZonotopeBatch(k, G, pad, L, start.V)
        nxt.hull = InputBox(self.layers, self.system, t, z, known, self.round_off).hull(z, nxt)
        z_lo, z_hi = nxt.hull_bounds()
        c_lo, c_hi = bnd.concrete()  # CROWN's own box of x_{t+1} (at most the zonotope's): the next blocks' bounds
        slack = pad + r_rel * (np.abs(c_lo) + np.abs(c_hi))
        bounds.append((np.maximum(z_lo, c_lo - slack), np.minimum(z_hi, c_hi + slack)))
        return nxt, bounds
