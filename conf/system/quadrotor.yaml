# The 6-D quadrotor of Reach-SDP: state [px, py, pz, vx, vy, vz], input [tan(theta), tan(phi), tau].
_target_: nnltl.problem.plant.quadrotor
dt: 0.1
g: 9.8
tilt_max: null     # bound on |tan(theta)|, |tan(phi)| (null: tan(pi/9))
thrust_max: null   # upper bound on tau (null: 2 g)
