# Double integrator of Reach-SDP / Reach-LP (data and attribution: experiments/benchmarks/double_integrator/README.md).
name: double_integrator
system:
  _target_: nnltl.problem.plant.make_system
  A: [[1.0, 1.0], [0.0, 1.0]]
  B: [[0.5], [1.0]]
  u_lo: [-1.0]
  u_hi: [1.0]
controller: experiments/benchmarks/double_integrator/controller.onnx   # relative paths: from the repository root
initial_set: {type: box, lo: [2.5, -0.25], hi: [3.0, 0.25]}
steps: 5
dims: [0, 1]              # dimensions of the error metric and the width ratios
reference: experiments/benchmarks/double_integrator/sampled_ranges.json   # true boxes per step (null: the sampled boxes)
