"""Where does lp's looseness on the larger size controllers come from?

At step 0, over case I's X0 (the ellipsoid's enclosing zonotope, cut into 1, 16, 256 uniform pieces as
lp does), compare per controller output:
  sampled      the clipped output's range over 10,000 samples of the ellipsoid and of the zonotope
  raw          the pre-clip network output's range over those samples, and the fraction saturated
  crown raw    CROWN's bounds on the pre-clip output
  crown clip   CROWN's bounds on the clipped output (the two extra ReLU layers), parallel / adaptive slopes
  sampled-ib   CROWN's final layer with the intermediate bounds replaced by the sampled pre-activation
               ranges (not a sound bound: it shows how much of the gap is due to the intermediate bounds)
  exact-clip   clip(crown raw) (the clip applied to the raw interval: what an exact clip would give)
and the unstable neurons per layer (CROWN's bounds vs the sampled ranges).

    .venv/bin/python experiments/scaling/diagnose_size.py [controller.onnx ...]

Second mode, the later steps: lp's pieces (16, uniform) carried step by step with the given alpha steps and time
splits; per step, the median over pieces of: each piece's zonotope width / the width of the true states from its
X0 cell (per state dim), and per output the true range over those states, the true range over the zonotope,
CROWN's bound (concrete width) and the relaxation gap 2e that enters the next set:

    .venv/bin/python experiments/scaling/diagnose_size.py later CONTROLLER.onnx ALPHA_STEPS TIME_SPLITS [STEPS]
"""

from __future__ import annotations

import sys

import numpy as np

from nnltl.problem.network import NNController
from nnltl.problem.plant import quadrotor
from nnltl.reach import partition as part
from nnltl.sets import Zonotope, make_set
from nnltl_plugins.reach.crown import Crown, clipped_layers, controller_bounds

X0 = {
    "type": "ellipsoid",
    "center": [3.5, 3.5, 2.9, 0.0, 0.0, 0.0],
    "shape": [0.25, 0.25, 0.25, 0.0025, 0.0025, 0.0025],
}
NAMES = ("tan_theta", "tan_phi", "tau")


def forward(layers, x):
    """Pre-activations of every layer (list) for the rows of x."""
    pre, a = [], x
    for W, b, relu in layers:
        z = a @ W.T + b
        pre.append(z)
        a = np.maximum(z, 0.0) if relu else z
    return pre


def main(paths):
    system = quadrotor(dt=0.1)
    u_lo, u_hi = system.u_lo, system.u_hi
    x0 = make_set(X0)
    z0 = Zonotope.from_set(x0)
    rng = np.random.default_rng(0)
    xs_ell = x0.sample(10000, rng)
    print(f"U = [{u_lo}, {u_hi}]; X0 zonotope: {z0.generators.shape[1]} generators")
    for path in paths:
        ctrl = NNController.load(path, path)
        layers = ctrl.affine_layers()
        clayers = clipped_layers(layers, u_lo, u_hi)
        print(f"\n=== {path}: hidden {[W.shape[0] for W, _, _ in layers[:-1]]}")
        for budget in (1, 16, 256):
            c0, G0 = z0.center[None], z0.generators[None]
            mask = part.eligible(G0[0], None)
            cells = part.uniform_cells(part.scores(c0, G0, *layers[0][:2], mask).sum(axis=0), budget)
            c, G = part.grid(z0.center, z0.generators, cells)
            P, n, q = G.shape
            inputs = (c, G, np.zeros((P, n, 0)), np.zeros((P, 1, 0)))
            # samples of the zonotope pieces (uniform xi plus vertices): what CROWN bounds
            xi = rng.uniform(-1, 1, size=(max(40, 10000 // P), q))
            xi[: len(xi) // 4] = np.sign(xi[: len(xi) // 4])
            xs_piece = c[:, None, :] + np.einsum("pnq,sq->psn", G, xi)  # (P, S, n)
            pre_piece = [forward(layers, xs_piece[p]) for p in range(P)]
            raw_piece = np.stack([pr[-1] for pr in pre_piece])  # (P, S, m)
            clip_piece = np.clip(raw_piece, u_lo, u_hi)

            crown_raw = Crown(layers, *inputs)
            for _ in layers:
                r_lo, r_hi = crown_raw.add_layer_bounds()
            out = {}
            for slope in ("parallel", "adaptive"):
                out[slope] = controller_bounds(layers, u_lo, u_hi, inputs, slope).concrete()
            # CROWN on the clipped net with sampled intermediate bounds (unsound; diagnosis only)
            cr = Crown(clayers, *inputs)
            for _ in range(len(clayers) - 1):
                cr.add_layer_bounds()
            n_hidden = len(layers) - 1
            cr.bounds = [
                (np.stack([pp[k].min(0) for pp in pre_piece]), np.stack([pp[k].max(0) for pp in pre_piece]))
                for k in range(n_hidden)
            ] + cr.bounds[n_hidden:]
            # (the clip layers' bounds are kept from CROWN so the relaxation is defined; replace them too)
            raw_s_lo, raw_s_hi = raw_piece.min(1), raw_piece.max(1)
            cl1_lo, cl1_hi = raw_s_lo - u_lo, raw_s_hi - u_lo
            cl2_lo = (u_hi - u_lo) - np.maximum(cl1_hi, 0)
            cl2_hi = (u_hi - u_lo) - np.maximum(cl1_lo, 0)
            cr.bounds[n_hidden] = (cl1_lo, cl1_hi)
            cr.bounds[n_hidden + 1] = (cl2_lo, cl2_hi)
            from nnltl_plugins.reach.crown import _relaxation

            relax = [
                _relaxation(lo, hi, layer[2], "parallel") for (lo, hi), layer in zip(cr.bounds, clayers, strict=False)
            ]  # the bounded layers: all but the last
            k = len(clayers) - 1
            si_lo, si_hi = cr.backward(k, np.broadcast_to(np.eye(3), (P, 3, 3)), relax).concrete()
            # the same but with CROWN's hidden bounds and sampled clip-layer bounds
            cr2 = Crown(clayers, *inputs)
            for _ in range(len(clayers) - 1):
                cr2.add_layer_bounds()
            print(f"\n-- {P} piece(s) (cells {cells[cells > 1].tolist()})")
            for k2 in range(n_hidden):
                lo, hi = crown_raw.bounds[k2]
                s_lo = np.stack([pp[k2].min(0) for pp in pre_piece])
                s_hi = np.stack([pp[k2].max(0) for pp in pre_piece])
                unst = ((lo < 0) & (hi > 0)).sum(1).mean()
                s_unst = ((s_lo < 0) & (s_hi > 0)).sum(1).mean()
                ratio = np.median((hi - lo) / np.maximum(s_hi - s_lo, 1e-12))
                print(
                    f"  layer {k2 + 1}: unstable per piece CROWN {unst:.1f}, sampled {s_unst:.1f} of {lo.shape[1]}; median CROWN/sampled width {ratio:.2f}"
                )
            s_ell = np.clip(forward(layers, xs_ell)[-1], u_lo, u_hi)
            raw_ell = forward(layers, xs_ell)[-1]
            for j in range(3):
                sat_lo = np.mean(raw_ell[:, j] < u_lo[j])
                sat_hi = np.mean(raw_ell[:, j] > u_hi[j])

                def union(lo, hi, j=j):
                    return lo[:, j].min(), hi[:, j].max()

                def pw(
                    lo, hi, j=j, clip_piece=clip_piece
                ):  # median per-piece width ratio against that piece's sampled clipped width
                    sw = np.maximum(clip_piece[:, :, j].max(1) - clip_piece[:, :, j].min(1), 1e-9)
                    return np.median((hi[:, j] - lo[:, j]) / sw)

                rl, rh = union(r_lo, r_hi)
                pl, ph = union(*out["parallel"])
                al, ah = union(*out["adaptive"])
                il, ih = union(si_lo, si_hi)
                el, eh = np.clip(rl, u_lo[j], u_hi[j]), np.clip(rh, u_lo[j], u_hi[j])
                per_exact = pw(np.clip(r_lo, u_lo, u_hi), np.clip(r_hi, u_lo, u_hi))
                print(
                    f"  {NAMES[j]:9s} U=[{u_lo[j]:.3g},{u_hi[j]:.3g}] sampled ell [{s_ell[:, j].min():.4f},{s_ell[:, j].max():.4f}] w {np.ptp(s_ell[:, j]):.4f}"
                    f" | zono w {np.ptp(clip_piece[:, :, j]):.4f} | raw ell [{raw_ell[:, j].min():.3f},{raw_ell[:, j].max():.3f}] sat <lo {sat_lo:.2f} >hi {sat_hi:.2f}\n"
                    f"      crown raw [{rl:.3f},{rh:.3f}] | crown clip parallel w {ph - pl:.4f} (per-piece x{pw(*out['parallel']):.1f})"
                    f" adaptive w {ah - al:.4f} (x{pw(*out['adaptive']):.1f}) | exact clip of crown raw w {eh - el:.4f} (x{per_exact:.1f})"
                    f" | sampled-ib w {ih - il:.4f} (x{pw(si_lo, si_hi):.1f})"
                )


def later(path: str, alpha_steps: int, time_splits: int, steps: int = 9) -> None:
    from nnltl_plugins.reach.lp import LPReach
    from nnltl_plugins.reach.symbolic import ZonotopeBatch, width_objective
    from nnltl_plugins.reach.timesplit import split_controller_bounds

    system = quadrotor(dt=0.1)
    z0 = Zonotope.from_set(make_set(X0))
    ctrl = NNController.load(path, path)
    layers = ctrl.affine_layers()
    backend = LPReach(budget=16, alpha_steps=alpha_steps, time_splits=time_splits)
    c0, G0 = z0.center[None], z0.generators[None]
    cells = part.uniform_cells(part.scores(c0, G0, *layers[0][:2], part.eligible(G0[0], None)).sum(0), 16)
    c, G = part.grid(z0.center, z0.generators, cells)
    state = ZonotopeBatch.zonotopes(c, G)
    rng = np.random.default_rng(0)
    xi0 = rng.uniform(-1, 1, size=(2000, G.shape[2]))
    xi0[:500] = np.sign(xi0[:500])
    X = c[:, None, :] + np.einsum("pnq,sq->psn", G, xi0)  # true states per piece
    clip = lambda x: np.clip(ctrl(x), system.u_lo, system.u_hi)  # noqa: E731
    print(f"{path}: 16 pieces, alpha_steps {alpha_steps}, time_splits {time_splits}")
    for k in range(steps):
        Gf = state.full_generators()
        P, _n, q = Gf.shape
        xi = rng.uniform(-1, 1, size=(3000, q))
        xi[:700] = np.sign(xi[:700])
        Z = state.c[:, None, :] + np.einsum("pnq,sq->psn", Gf, xi)
        uz, ut = np.stack([clip(Z[p]) for p in range(P)]), np.stack([clip(X[p]) for p in range(P)])
        A, B, _ = system.matrices(k)
        inputs = (state.c, Gf, state.M, state.V)
        if time_splits:
            objective_for = (lambda G_, V_, A=A, B=B: width_objective(A, B, G_, V_, "width")) if alpha_steps else None
            bnd = split_controller_bounds(
                layers,
                system.u_lo,
                system.u_hi,
                inputs,
                "parallel",
                "adaptive",
                backend.alpha,
                objective_for,
                time_splits,
            )
        else:
            objective = width_objective(A, B, Gf, state.V, "width") if alpha_steps else None
            bnd = controller_bounds(
                layers, system.u_lo, system.u_hi, inputs, "parallel", "adaptive", backend.alpha, objective
            )
        lo, hi = bnd.concrete()
        e = (bnd.upper_b - bnd.lower_b + np.abs(bnd.upper_A - bnd.lower_A).sum(-1)) / 2
        ratio = np.median(2 * np.abs(Gf).sum(-1) / np.ptp(X, axis=1), axis=0)
        print(
            f"step {k}: piece width / true width per dim {np.round(ratio, 2)} (generators {q})\n"
            f"   output range: true {np.round(np.median(np.ptp(ut, 1), 0), 4)}, over the zonotope {np.round(np.median(np.ptp(uz, 1), 0), 4)},"
            f" CROWN {np.round(np.median(hi - lo, 0), 4)}, gap 2e {np.round(np.median(2 * e, 0), 4)}"
        )
        state = backend._advance(state, layers, system, k)
        X = np.stack([system.step(X[p], clip(X[p]), k) for p in range(len(X))])


if __name__ == "__main__":
    if sys.argv[1:2] == ["later"]:
        later(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), *(int(a) for a in sys.argv[5:6]))
        sys.exit()
    main(sys.argv[1:] or ["experiments/uav/controllers/xi2.onnx", "experiments/scaling/controllers/xi2_3x64.onnx"])
