# Training of one UAV controller by imitation of a linear MPC expert (needs PyTorch: pip install -e ".[torch]").
#   python -m nnltl.training.train train_controller=xi2          # 16,000 points
#   python -m nnltl.training.train train_controller=xi1_poor     # 100 points
# Writes <out_dir>/<name>.onnx, <name>.pt (the torch weights) and <name>.json (resolved config + fit metrics).
defaults:
  - _self_
  - train_controller: xi1        # name + goal region (+ any per-controller overrides)

seed: 0
progress: true
out_dir: experiments/uav/controllers          # relative to the repository root
overwrite: false      # the default out_dir holds the shipped controllers: existing files are an error unless true
regions_file: conf/spec/uav_geometry.yaml    # relative to the repository root

system:               # nnltl.problem.plant.quadrotor
  dt: 0.1
  g: 9.8

mpc:                  # linear MPC expert (OSQP); target = rest at the goal region's centre
  horizon: 20
  q: [1.0, 1.0, 1.0, 0.5, 0.5, 0.5]   # state weights [p, v]
  r: [1.0, 1.0, 0.1]                  # input weights [tan(theta), tan(phi), tau]
  v_max: 1.0                          # |v_i| <= v_max on every predicted step
  eps_abs: 1.0e-6
  eps_rel: 1.0e-6

dataset:              # rollouts of the expert from states uniform in [sample_lo, sample_hi]
  n_points: 16000
  rollout_steps: 40
  sample_lo: [-0.5, -0.5, -0.5, -0.3, -0.3, -0.3]
  sample_hi: [4.5, 4.5, 4.0, 0.3, 0.3, 0.3]
  n_val_points: 2000  # a separate held-out set, same distribution, for the fit metrics

fit:                  # MLP [6, *hidden, 3], Adam + cosine schedule, MSE on normalised data
  hidden: [30, 30]
  activation: relu    # after each hidden layer: relu, tanh, sigmoid, leaky_relu, hardtanh (default parameters)
  output_scaling: false  # true: u = a tanh(z) + b onto the input bounds [u_lo, u_hi] (a Tanh + a fixed Linear)
  epochs: 300
  batch_size: 256
  lr: 3.0e-3
  weight_decay: 0.0
  threads: 1

hydra:
  run:
    dir: outputs/train/${controller.name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
