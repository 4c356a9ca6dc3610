# Reach-SDP (Hu, Fazlyab, Morari, Pappas, CDC 2020): one SDP per output facet and step.
_target_: nnltl_plugins.reach.sdp.SDPReach
# Partitioning of X0 (docs/reach_backends.md, "Partitioning"): the keys and defaults of reach=lp, but X0 whole
partition: none           # none | uniform | adaptive
budget: 16
cells: null
split_dims: null
tolerance: 0.05
refine_dims: null
guide_samples: 500
seed: 0                   # adaptive: seed of the guide samples (reach=lp: the run's seed; here fixed, so that this file loads on its own)
refine_factor: 4
refine_max_budget: 256
solver: LOWRANK           # CLARABEL (interior point) | CVXOPT (interior point on the Schur complement: faster with coupling none or layer) | LOWRANK (nnltl's interior point on the QCs' rank-2 forms: the fastest on facet SDPs) | SCS (first order); any status but OPTIMAL fails the edge (solver_failed)
solver_options:           # passed to the chosen solver (a flat dict, or keyed by solver as here)
  CLARABEL:
    # Clarabel's default is 1e-8. The QC multipliers are linearly dependent (several forms per ReLU
    # span the same linear space: a rank-deficient KKT system); with 1e-8 Clarabel stalled at
    # OPTIMAL_INACCURATE (dual residual ~1e-6) on the quadrotor, with 1e-7 it ends OPTIMAL.
    static_regularization_constant: 1.0e-7
  SCS: {}                 # e.g. {eps_abs: 1.0e-6, max_iters: 20000}
  CVXOPT:                 # conelp's kktsolver (chol: Cholesky of the Schur complement; ldl, qr: slower, for rank-deficient systems) and options (abstol, reltol, feastol, maxiters, refinement)
    kktsolver: chol
  LOWRANK: {}             # feastol, gaptol (relative residuals and gap at OPTIMAL; 1e-7 each), max_iters (100), step_fraction (0.9: of the way to the cone's boundary)
solver_retries:           # when a solve is not OPTIMAL: each entry, merged over solver_options, tried in turn; still not OPTIMAL -> solver_failed
  CLARABEL:               # (quadrotor SDPs that stopped at OPTIMAL_INACCURATE by a hair ended OPTIMAL with one of these)
    - {max_step_fraction: 0.9}
    - {equilibrate_enable: false}
    - {static_regularization_constant: 1.0e-6}
  SCS: []
  CVXOPT:                 # (chol fails on a rank-deficient KKT system; qr is conelp's own default for PSD cones)
    - {kktsolver: ldl}
    - {kktsolver: qr}
  LOWRANK:                # (a stalled solve: shorter steps keep the iterates further from the boundary)
    - {step_fraction: 0.7}
output: parallelotope     # box (+-axes facets, Reach-SDP's default) | polytope (facets `directions`) | parallelotope (facets +-W chosen per step: the set mapped by the linearised closed loop) | ellipsoid (max log det)
directions: octagon       # polytope output: box | octagon (+-e_i, +-(e_i +- e_j)/sqrt 2) | a list of facet normals
with_box: sdp             # parallelotope output: also the box facets +-e_i (the set is the intersection), bounded by SDPs (sdp), by the zonotope of zonotope_bounds (zonotope: no SDP) | none; facets whose successor does not depend on the controller cost no SDP either way
max_condition: 1.0e+6     # parallelotope output: the box facets instead when the mapped template's condition number exceeds this
zonotope_bounds: true     # the lp backend's zonotope carried alongside (it contains every reachable state): pre-activations also bounded over it (fewer unstable ReLUs, smaller LMIs) and every facet offset the smaller of the SDP's and its support
max_generators: 50        # that zonotope's order budget (as reach=lp's max_generators)
bounds: lp                # pre-activation bounds that tighten the ReLU QCs: interval | lp (CROWN; fewer unstable ReLUs, so smaller LMIs)
workers: auto             # processes solving one step's facet SDPs side by side (forked once per reach pass; each checks the certificate of what it solved): auto (one per CPU) | a positive integer (1: in this process)
input_pairs: opposite     # products of input facets used as QCs: opposite (only H_j = -H_i: far fewer multipliers, about 1 % looser after 8 quadrotor steps) | all pairs (Reach-SDP's)
coupling: none            # repeated-ReLU QCs between neurons: all pairs | layer (pairs within a layer) | none
# Conditioning (no setting; plugins/reach/sdp_network.py, LiftedNetwork.reduce): a mostly active ReLU (bounds
# -lo < hi) has the coordinate e = relu(-p) in [0, -lo], y = p + e (the same QCs, written in e). With y as its
# coordinate, `python -m nnltl +experiment=paper_example reach=sdp` was solver_failed: OPTIMAL_INACCURATE at xi2's
# step 2, where a clip ReLU has bounds [-1.2e-8, 0.2] (y = p up to 6e-8), with every retry above and with
# scaling: none. Now every SDP of that run ends OPTIMAL at the first try and the example is verified.
scaling: bounds           # lifted coordinates scaled by their bounds (x to [-1, 1] by the input box, ReLU outputs to [0, 1]): a congruence of the LMI, better conditioned; rebuilt per step | none (problems reused across steps)
round_off_abs: 1.0e-9     # outward padding of every facet bound / ellipsoid, covering float round-off
round_off_rel: 1.0e-9
