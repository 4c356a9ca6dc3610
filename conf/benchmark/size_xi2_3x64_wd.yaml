# Controller-size scaling: xi2_3x64 trained with weight decay 1e-3
# (experiments/scaling/controllers/xi2_3x64_wd.onnx), X0 = case I's ellipsoid, 30 steps.
defaults:
  - size_xi2_2x30
  - _self_
name: size_xi2_3x64_wd
controller: experiments/scaling/controllers/xi2_3x64_wd.onnx
