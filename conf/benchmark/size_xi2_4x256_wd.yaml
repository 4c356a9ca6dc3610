# Controller-size scaling: xi2_4x256 trained with weight decay 1e-3
# (experiments/scaling/controllers/xi2_4x256_wd.onnx), X0 = case I's ellipsoid, 30 steps.
defaults:
  - size_xi2_2x30
  - _self_
name: size_xi2_4x256_wd
controller: experiments/scaling/controllers/xi2_4x256_wd.onnx
