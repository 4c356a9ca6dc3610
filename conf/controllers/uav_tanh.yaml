# xi1 and xi2's recipes with tanh hidden layers and a tanh output scaled to the input bounds (6-30-30-3-3).
xi1: experiments/uav/controllers/xi1_tanh.onnx
xi2: experiments/uav/controllers/xi2_tanh.onnx
