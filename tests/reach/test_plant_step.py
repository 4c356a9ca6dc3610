"""The plant's one-step map per set representation holds every sampled successor (with an additive box too)."""

import numpy as np

from nnltl.reach.plant_step import PlantStep
from nnltl.sets import Box
from tests.helpers import random_system


def test_box_and_affine_images_hold_sampled_successors():
    rng = np.random.default_rng(0)
    system = random_system(rng, 3, 2)
    plant = PlantStep.at(system, 0)
    x_mid, x_rad, u_mid, u_rad = rng.normal(size=3), rng.uniform(0, 1, 3), rng.normal(size=2), rng.uniform(0, 1, 2)
    w_mid, w_rad = rng.normal(size=3), rng.uniform(0, 0.5, 3)
    x = x_mid + x_rad * rng.uniform(-1, 1, (4000, 3))
    u = u_mid + u_rad * rng.uniform(-1, 1, (4000, 2))
    w = w_mid + w_rad * rng.uniform(-1, 1, (4000, 3))
    nxt = x @ plant.A.T + u @ plant.B.T + plant.c + w
    mid, rad = plant.box(x_mid, x_rad, u_mid, u_rad, extra=(w_mid, w_rad))
    assert np.all(np.abs(nxt - mid) <= rad + 1e-12)
    # u as an affine form of x's noise xi (u = k + K xi) plus the box [u_mid +- u_rad] folded into the extra term
    G, K, k = np.diag(x_rad)[None], rng.normal(size=(1, 2, 3)), rng.normal(size=(1, 2))
    c_new, G_new, _, pad = plant.affine((x_mid[None], G, np.zeros((1, 3, 0))), (k, K, None), extra=(w_mid, w_rad))
    xi = rng.uniform(-1, 1, (4000, 3))
    exact = (x_mid + xi @ G[0].T) @ plant.A.T + (k[0] + xi @ K[0].T) @ plant.B.T + plant.c + w
    assert np.all(np.abs(exact - c_new[0] - xi @ G_new[0].T) <= pad[0] + 1e-12)
    lo, hi = plant.support_box(Box(x_mid - x_rad, x_mid + x_rad), u_mid, u_rad)
    assert np.all(nxt - w >= lo - 1e-12) and np.all(nxt - w <= hi + 1e-12)
