# Controller-size scaling: the UAV quadrotor under xi2's recipe at 4x256 hidden ReLUs
# (experiments/scaling/controllers/xi2_4x256.onnx), X0 = case I's ellipsoid, 30 steps.
defaults:
  - size_xi2_2x30
  - _self_
name: size_xi2_4x256
controller: experiments/scaling/controllers/xi2_4x256.onnx
