"""The parts of an ONNX model a controller needs, read straight from its protobuf encoding.

Importing the `onnx` package costs about 2 s (it loads ml_dtypes and its helpers), more than a
whole small verification run, while a controller file needs only the graph's nodes, constant
tensors and input/output names. This module decodes those fields of onnx.proto (ModelProto 7 =
graph; GraphProto 1 node, 5 initializer, 11 input, 12 output; NodeProto 1 input, 2 output,
3 name, 4 op_type, 5 attribute; AttributeProto 1 name, 2 f, 3 i, 4 s, 5 t, 7 floats, 8 ints;
TensorProto 1 dims, 2 data_type, 4 float_data, 7 int64_data, 8 name, 9 raw_data, 10 double_data,
14 data_location; ValueInfoProto 1 name, 2 type -> TypeProto 1 tensor_type -> 2 shape -> 1 dim ->
1 dim_value) and nothing else. Writing ONNX (training) still uses the onnx package.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

# TensorProto.DataType codes read here, with their little-endian dtypes
_DTYPES = {1: "<f4", 11: "<f8", 10: "<f2", 7: "<i8", 6: "<i4"}
_EXTERNAL = 1  # TensorProto.DataLocation.EXTERNAL


class OnnxDecodeError(ValueError):
    """The bytes are not an ONNX model this reader can take."""


@dataclass
class Node:
    op_type: str
    name: str
    inputs: list[str]
    outputs: list[str]
    attributes: dict[str, Any] = field(default_factory=dict)  # float, int, str, list or an array (a tensor)


@dataclass
class Graph:
    nodes: list[Node]
    initializers: dict[str, npt.NDArray[np.float64]]
    inputs: list[str]
    outputs: list[str]
    input_shapes: dict[str, list[int | None]] = field(default_factory=dict)  # None: a symbolic or unknown dim


def _varint(data: bytes, pos: int) -> tuple[int, int]:
    result = shift = 0
    while True:
        if pos >= len(data):
            raise OnnxDecodeError("truncated varint")
        byte = data[pos]
        pos += 1
        result |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return result, pos
        shift += 7
        if shift > 63:
            raise OnnxDecodeError("varint longer than 10 bytes")


# field number -> [(wire type, value)]: an int for varints, bytes for the rest
Fields = dict[int, list[tuple[int, Any]]]


def _fields(data: bytes) -> Fields:
    """field number -> [(wire type, value)]: an int for varints, bytes for the rest."""
    out: Fields = {}
    pos = 0
    while pos < len(data):
        key, pos = _varint(data, pos)
        number, wire = key >> 3, key & 7
        value: int | bytes
        if wire == 0:
            value, pos = _varint(data, pos)
        elif wire in (1, 5):
            size = 8 if wire == 1 else 4
            value, pos = data[pos : pos + size], pos + size
        elif wire == 2:
            size, pos = _varint(data, pos)
            value, pos = data[pos : pos + size], pos + size
        else:
            raise OnnxDecodeError(f"unsupported protobuf wire type {wire}")
        if pos > len(data):
            raise OnnxDecodeError("truncated field")
        out.setdefault(number, []).append((wire, value))
    return out


def _signed(value: int) -> int:
    return value - (1 << 64) if value >= 1 << 63 else value


def _strings(fields: Fields, number: int) -> list[str]:
    return [value.decode("utf-8") for _, value in fields.get(number, [])]


def _string(fields: Fields, number: int) -> str:
    values = _strings(fields, number)
    return values[-1] if values else ""


def _ints(fields: Fields, number: int) -> list[int]:
    """A repeated int64 field, packed (wire type 2) or not."""
    values: list[int] = []
    for wire, value in fields.get(number, []):
        if wire == 0:
            values.append(_signed(value))
        else:
            pos = 0
            while pos < len(value):
                v, pos = _varint(value, pos)
                values.append(_signed(v))
    return values


def _floats(fields: Fields, number: int, dtype: str) -> npt.NDArray[np.floating[Any]]:
    """A repeated float or double field, packed or not."""
    return np.frombuffer(b"".join(value for _, value in fields.get(number, [])), dtype=dtype)


def _tensor(data: bytes) -> tuple[str, npt.NDArray[np.float64]]:
    f = _fields(data)
    name = _string(f, 8)
    dims = _ints(f, 1)
    if _ints(f, 14) == [_EXTERNAL]:
        raise OnnxDecodeError(f"tensor {name!r} keeps its data in an external file, which is not supported")
    code = (_ints(f, 2) or [0])[-1]
    if code not in _DTYPES:
        raise OnnxDecodeError(f"tensor {name!r} has data type {code}, not float, double, float16, int32 or int64")
    if 9 in f:
        array = np.frombuffer(f[9][-1][1], dtype=_DTYPES[code])
    elif code == 1:
        array = _floats(f, 4, "<f4")
    elif code == 11:
        array = _floats(f, 10, "<f8")
    elif code == 7:
        array = np.array(_ints(f, 7), dtype=np.int64)
    else:
        raise OnnxDecodeError(f"tensor {name!r} of data type {code} has no raw_data")
    size = int(np.prod(dims)) if dims else 1
    if array.size != size:
        raise OnnxDecodeError(f"tensor {name!r} has {array.size} values for its shape {dims}")
    return name, array.astype(np.float64).reshape(dims)


def _attribute(data: bytes) -> tuple[str, Any]:
    f = _fields(data)
    name = _string(f, 1)
    if 5 in f:
        return name, _tensor(f[5][-1][1])[1]
    if 2 in f:
        return name, float(np.frombuffer(f[2][-1][1], dtype="<f4")[0])
    if 3 in f:
        return name, _signed(f[3][-1][1])
    if 4 in f:
        return name, f[4][-1][1].decode("utf-8")
    if 7 in f:
        return name, [float(v) for v in _floats(f, 7, "<f4")]
    if 8 in f:
        return name, _ints(f, 8)
    return name, None  # graphs, string and tensor lists: not used by the operators read here


def _node(data: bytes) -> Node:
    f = _fields(data)
    attributes = dict(_attribute(value) for _, value in f.get(5, []))
    return Node(_string(f, 4), _string(f, 3), _strings(f, 1), _strings(f, 2), attributes)


def _value_names(graph: Fields, number: int) -> list[str]:
    """The names of a graph's ValueInfoProto list (its inputs or outputs)."""
    return [_string(_fields(value), 1) for _, value in graph.get(number, [])]


def _shape(value: bytes) -> list[int | None] | None:
    """The dims of a ValueInfoProto's tensor type (None for a symbolic dim), None when it has no shape."""
    tensor = _fields(value).get(2)
    tensor = _fields(tensor[-1][1]).get(1) if tensor else None
    shape = _fields(tensor[-1][1]).get(2) if tensor else None
    if not shape:
        return None
    dims = [_fields(dim) for _, dim in _fields(shape[-1][1]).get(1, [])]
    return [_signed(d[1][-1][1]) if 1 in d else None for d in dims]


def read_graph(data: bytes) -> Graph:
    """The graph of a serialized ModelProto (raises OnnxDecodeError on bytes that are not one)."""
    try:
        model = _fields(data)
        if 7 not in model or model[7][-1][0] != 2:
            raise OnnxDecodeError("no graph in the file (not an ONNX model)")
        g = _fields(model[7][-1][1])
        initializers = dict(_tensor(value) for _, value in g.get(5, []))
        shapes = {_string(_fields(value), 1): _shape(value) for _, value in g.get(11, [])}
        return Graph(
            [_node(value) for _, value in g.get(1, [])],
            initializers,
            _value_names(g, 11),
            _value_names(g, 12),
            {name: shape for name, shape in shapes.items() if shape is not None},
        )
    except (AttributeError, TypeError, UnicodeDecodeError, ValueError) as exc:  # a field of the wrong wire type
        if isinstance(exc, OnnxDecodeError):
            raise
        raise OnnxDecodeError(f"malformed ONNX protobuf ({type(exc).__name__}: {exc})") from None
