# Planar velocity-controlled point: x_{t+1} = x_t + dt * clip(u, -u_max, u_max).
_target_: nnltl.problem.plant.single_integrator
n: 2
dt: 1.0
u_max: 1.0
