# Controller-size scaling: the UAV quadrotor under xi2's recipe at 4x128 hidden ReLUs
# (experiments/scaling/controllers/xi2_4x128.onnx), X0 = case I's ellipsoid, 30 steps.
defaults:
  - size_xi2_2x30
  - _self_
name: size_xi2_4x128
controller: experiments/scaling/controllers/xi2_4x128.onnx
