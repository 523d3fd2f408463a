"""Writes the small ONNX teachers the tests load, and the same weights as safetensors.

Needs only the `onnx` and `numpy` packages (no torch):

    pip install onnx numpy
    python3 tests/in/onnx/make_onnx.py

Outputs (beside this script):
* tiny_cartpole.onnx: obs (batch, 4) -> Gemm(transB=1) -> Relu -> Gemm -> Relu -> Gemm -> q
  (batch, 2), the graph PyTorch's exporter writes for an nn.Sequential of Linear and ReLU
  (as Stable-Baselines3 and CleanRL export their Q-networks); the batch dimension is symbolic.
* tiny_cartpole_matmul.onnx: the same network as MatMul + Add nodes with a fixed batch of 1.
* tiny_cartpole.safetensors: the same weights as `l{i}.weight` (out, in) and `l{i}.bias`, f32.
* tiny_cartpole_expected.csv: observations and the network's scores computed with numpy
  in float64 (a third opinion beside tract and candle).
* bad_input.onnx: takes 3 inputs (CartPole has 4 observations).
* bad_output.onnx: gives 3 scores (CartPole has 2 actions).
* two_inputs.onnx: two graph inputs.
* int64_output.onnx: Gemm then Cast to int64: the scores come out as tensor(int64).
* int64_input.onnx: takes the observation as tensor(int64) (Cast to float, then Gemm).
"""

import json
import os
import struct

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

HERE = os.path.dirname(os.path.abspath(__file__))
OPSET = 13


def weights(dims, seed):
    rng = np.random.default_rng(seed)
    layers = []
    for fan_in, out in zip(dims[:-1], dims[1:]):
        bound = 1.0 / np.sqrt(fan_in)
        w = rng.uniform(-bound, bound, size=(out, fan_in)).astype(np.float32)
        b = rng.uniform(-bound, bound, size=(out,)).astype(np.float32)
        layers.append((w, b))
    return layers


def gemm_model(layers, batch="batch", name="tiny"):
    nodes, inits = [], []
    x = "obs"
    for i, (w, b) in enumerate(layers):
        inits += [numpy_helper.from_array(w, f"l{i}.weight"), numpy_helper.from_array(b, f"l{i}.bias")]
        y = "q" if i == len(layers) - 1 else f"h{i}"
        pre = y if i == len(layers) - 1 else f"z{i}"
        nodes.append(helper.make_node("Gemm", [x, f"l{i}.weight", f"l{i}.bias"], [pre], transB=1))
        if i < len(layers) - 1:
            nodes.append(helper.make_node("Relu", [pre], [y]))
        x = y
    inp = helper.make_tensor_value_info("obs", TensorProto.FLOAT, [batch, layers[0][0].shape[1]])
    out = helper.make_tensor_value_info("q", TensorProto.FLOAT, [batch, layers[-1][0].shape[0]])
    graph = helper.make_graph(nodes, name, [inp], [out], inits)
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="make_onnx.py")


def matmul_model(layers):
    nodes, inits = [], []
    x = "obs"
    for i, (w, b) in enumerate(layers):
        inits += [numpy_helper.from_array(np.ascontiguousarray(w.T), f"w{i}"), numpy_helper.from_array(b, f"b{i}")]
        nodes.append(helper.make_node("MatMul", [x, f"w{i}"], [f"m{i}"]))
        last = i == len(layers) - 1
        y = "q" if last else f"h{i}"
        nodes.append(helper.make_node("Add", [f"m{i}", f"b{i}"], [y if last else f"a{i}"]))
        if not last:
            nodes.append(helper.make_node("Relu", [f"a{i}"], [y]))
        x = y
    inp = helper.make_tensor_value_info("obs", TensorProto.FLOAT, [1, layers[0][0].shape[1]])
    out = helper.make_tensor_value_info("q", TensorProto.FLOAT, [1, layers[-1][0].shape[0]])
    graph = helper.make_graph(nodes, "tiny_matmul", [inp], [out], inits)
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="make_onnx.py")


def two_inputs_model():
    a = helper.make_tensor_value_info("a", TensorProto.FLOAT, ["batch", 4])
    b = helper.make_tensor_value_info("b", TensorProto.FLOAT, ["batch", 4])
    out = helper.make_tensor_value_info("q", TensorProto.FLOAT, ["batch", 4])
    graph = helper.make_graph([helper.make_node("Add", ["a", "b"], ["q"])], "two", [a, b], [out])
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="make_onnx.py")


def cast_model(in_type, out_type, name):
    """obs (batch, 4) -> [Cast to float] -> Gemm -> [Cast to out_type] -> q (batch, 2)."""
    w, b = weights([4, 2], seed=8)[0]
    nodes, inits = [], [numpy_helper.from_array(w, "w"), numpy_helper.from_array(b, "b")]
    x = "obs"
    if in_type != TensorProto.FLOAT:
        nodes.append(helper.make_node("Cast", ["obs"], ["obs_f"], to=TensorProto.FLOAT))
        x = "obs_f"
    y = "q" if out_type == TensorProto.FLOAT else "z"
    nodes.append(helper.make_node("Gemm", [x, "w", "b"], [y], transB=1))
    if out_type != TensorProto.FLOAT:
        nodes.append(helper.make_node("Cast", ["z"], ["q"], to=out_type))
    inp = helper.make_tensor_value_info("obs", in_type, ["batch", 4])
    out = helper.make_tensor_value_info("q", out_type, ["batch", 2])
    graph = helper.make_graph(nodes, name, [inp], [out], inits)
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="make_onnx.py")


def save_type_models():
    save(cast_model(TensorProto.FLOAT, TensorProto.INT64, "int64_output"), "int64_output.onnx")
    save(cast_model(TensorProto.INT64, TensorProto.FLOAT, "int64_input"), "int64_input.onnx")


def safetensors_bytes(layers):
    header, blobs, offset = {}, [], 0
    tensors = []
    for i, (w, b) in enumerate(layers):
        tensors += [(f"l{i}.weight", w), (f"l{i}.bias", b)]
    for name, t in sorted(tensors):
        data = np.ascontiguousarray(t, dtype="<f4").tobytes()
        header[name] = {"dtype": "F32", "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    h = json.dumps(header, separators=(",", ":")).encode()
    h += b" " * (-len(h) % 8)
    return struct.pack("<Q", len(h)) + h + b"".join(blobs)


def save(model, name):
    onnx.checker.check_model(model)
    with open(os.path.join(HERE, name), "wb") as f:
        f.write(model.SerializeToString())


def main():
    layers = weights([4, 16, 16, 2], seed=4)
    save(gemm_model(layers), "tiny_cartpole.onnx")
    save(matmul_model(layers), "tiny_cartpole_matmul.onnx")
    with open(os.path.join(HERE, "tiny_cartpole.safetensors"), "wb") as f:
        f.write(safetensors_bytes(layers))
    rng = np.random.default_rng(7)
    obs = rng.normal(0.0, 1.5, size=(32, 4))
    lines = ["x,x_dot,theta,theta_dot,score_push_left,score_push_right"]
    for o in obs:
        o32 = o.astype(np.float32).astype(np.float64)
        h = o32
        for i, (w, b) in enumerate(layers):
            h = w.astype(np.float64) @ h + b.astype(np.float64)
            if i < len(layers) - 1:
                h = np.maximum(h, 0.0)
        lines.append(",".join(repr(float(v)) for v in list(o32) + list(h)))
    with open(os.path.join(HERE, "tiny_cartpole_expected.csv"), "w") as f:
        f.write("\n".join(lines) + "\n")
    save(gemm_model(weights([3, 8, 2], seed=5)), "bad_input.onnx")
    save(gemm_model(weights([4, 8, 3], seed=6)), "bad_output.onnx")
    save(two_inputs_model(), "two_inputs.onnx")
    save_type_models()


if __name__ == "__main__":
    main()
