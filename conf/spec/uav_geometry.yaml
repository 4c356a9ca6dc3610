# Regions of the UAV case studies: closed axis-aligned boxes over position dims [0, 1, 2].
# The single source of the geometry: the case specs (conf/spec/case*.yaml) compose it, and the
# training command reads it (conf/train.yaml: regions_file).
# Pairwise disjoint, and disjoint from the three initial sets X0 (see README.md, "Geometry").
regions:
  l1: {lo: [0.2, 2.5, 0.5], hi: [1.2, 3.5, 1.5], dims: [0, 1, 2]}   # goal of xi1, centre (0.7, 3.0, 1.0)
  l2: {lo: [1.6, 2.5, 1.0], hi: [2.6, 3.5, 2.0], dims: [0, 1, 2]}   # goal of xi2, centre (2.1, 3.0, 1.5)
  l3: {lo: [1.8, 0.2, 0.0], hi: [2.0, 0.4, 1.8], dims: [0, 1, 2]}   # pillar beside case II's path
  l4: {lo: [1.3, 3.8, 0.0], hi: [1.5, 4.0, 1.8], dims: [0, 1, 2]}   # pillar beside the l2 -> l1 leg
workspace: {lo: [-1.0, -1.0, -1.0], hi: [5.0, 5.0, 5.0], dims: [0, 1, 2]}
region_dims: [0, 1, 2]
