# Regions of the mission-length scaling: eight disjoint 0.8 m cubes l1..l8 on a
# ring of side 3 m at height 1.5 in the UAV workspace, consecutive centres 1.5 m apart along one axis
# (gaps of 0.7 m). Task k visits l1..lk in order; lN's controller is xiN (experiments/scaling/controllers/
# seqN.onnx, trained to rest at lN's centre). The tasks' X0 sits 1.4 m above l1, so the first leg
# descends into l1 away from the others (from above the ring's centre, the wide first-leg sets met
# l1 and its neighbour l2 at the same step, which the edge rule cannot tell apart from a visit to l2 after l1).
# Used by the specs conf/spec/scaling_seq*.yaml and by the training configs conf/train_controller/seq*.yaml.
regions:
  l1: {lo: [0.1, 0.1, 1.1], hi: [0.9, 0.9, 1.9], dims: [0, 1, 2]}   # centre (0.5, 0.5, 1.5)
  l2: {lo: [1.6, 0.1, 1.1], hi: [2.4, 0.9, 1.9], dims: [0, 1, 2]}   # centre (2.0, 0.5, 1.5)
  l3: {lo: [3.1, 0.1, 1.1], hi: [3.9, 0.9, 1.9], dims: [0, 1, 2]}   # centre (3.5, 0.5, 1.5)
  l4: {lo: [3.1, 1.6, 1.1], hi: [3.9, 2.4, 1.9], dims: [0, 1, 2]}   # centre (3.5, 2.0, 1.5)
  l5: {lo: [3.1, 3.1, 1.1], hi: [3.9, 3.9, 1.9], dims: [0, 1, 2]}   # centre (3.5, 3.5, 1.5)
  l6: {lo: [1.6, 3.1, 1.1], hi: [2.4, 3.9, 1.9], dims: [0, 1, 2]}   # centre (2.0, 3.5, 1.5)
  l7: {lo: [0.1, 3.1, 1.1], hi: [0.9, 3.9, 1.9], dims: [0, 1, 2]}   # centre (0.5, 3.5, 1.5)
  l8: {lo: [0.1, 1.6, 1.1], hi: [0.9, 2.4, 1.9], dims: [0, 1, 2]}   # centre (0.5, 2.0, 1.5)
workspace: {lo: [-1.0, -1.0, -1.0], hi: [5.0, 5.0, 5.0], dims: [0, 1, 2]}
region_dims: [0, 1, 2]
