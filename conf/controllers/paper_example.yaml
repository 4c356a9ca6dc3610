# Controller name -> network file (.onnx, .h5 or .pt; relative paths: from the working dir, else the --config-dir folders, else the project root).
# Listed in the order an edge's candidate controllers are tried.
xi1: experiments/paper_example/xi1.onnx
xi2: experiments/paper_example/xi2.onnx
