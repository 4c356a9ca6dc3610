# @package _global_
# Mission-length scaling: controller of region l4 of conf/spec/scaling_geometry.yaml
# (the UAV recipe of conf/train.yaml with 8,000 instead of 16,000 training points).
controller:
  name: seq4
  region: l4
regions_file: conf/spec/scaling_geometry.yaml
out_dir: experiments/scaling/controllers
dataset:
  n_points: 8000
