# Controller-size scaling: the UAV quadrotor under xi2's recipe at 3x64 hidden ReLUs
# (experiments/scaling/controllers/xi2_3x64.onnx), X0 = case I's ellipsoid, 30 steps.
defaults:
  - size_xi2_2x30
  - _self_
name: size_xi2_3x64
controller: experiments/scaling/controllers/xi2_3x64.onnx
