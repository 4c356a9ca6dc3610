# Controllers of the mission-length scaling: xiN drives the quadrotor to rest at the
# centre of region lN of conf/spec/scaling_geometry.yaml (6-30-30-3 ReLU, 8,000 MPC points each,
# experiments/scaling/controllers/seqN.json).
xi1: experiments/scaling/controllers/seq1.onnx
xi2: experiments/scaling/controllers/seq2.onnx
xi3: experiments/scaling/controllers/seq3.onnx
xi4: experiments/scaling/controllers/seq4.onnx
xi5: experiments/scaling/controllers/seq5.onnx
xi6: experiments/scaling/controllers/seq6.onnx
xi7: experiments/scaling/controllers/seq7.onnx
xi8: experiments/scaling/controllers/seq8.onnx
