# Reach-SDP (Hu, Fazlyab, Morari, Pappas, CDC 2020): one SDP per output facet and step.
# Settings, types and defaults: plugins/reach/settings.py (SDPSettings; the table in docs/reach_backends.md).
# Conditioning (no setting; plugins/reach/sdp_network.py, LiftedNetwork.reduce): a mostly active ReLU (bounds
# -lo < hi) has the coordinate e = relu(-p) in [0, -lo], y = p + e (the same QCs, written in e). With y as its
# coordinate, `python -m nnltl +experiment=paper_example reach=sdp` was solver_failed: OPTIMAL_INACCURATE at xi2's
# step 2, where a clip ReLU has bounds [-1.2e-8, 0.2] (y = p up to 6e-8), with every retry and with
# scaling: none. Now every SDP of that run ends OPTIMAL at the first try and the example is verified.
defaults:
  - /schema/reach/sdp@_here_
  - _self_
