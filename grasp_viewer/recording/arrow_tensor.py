"""Cue matrices as a Rerun Tensor column built directly in Arrow (rr.Tensor is too slow to batch).

The layout of rerun-sdk 0.41's TensorData is read off a prototype rr.Tensor at import, so a column built
here has the same descriptor and Arrow type as rr.Tensor's (test_recording checks them byte for byte).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pyarrow as pa
import rerun as rr

_TENSOR_PROTOTYPE = rr.Tensor(np.zeros((1, 1))).as_component_batches()[0]
_TENSOR_DESCRIPTOR = _TENSOR_PROTOTYPE.component_descriptor()
_TENSOR_TYPE = _TENSOR_PROTOTYPE.as_arrow_array().type
_TENSOR_UNION = _TENSOR_TYPE.field("buffer").type
_F64 = [_TENSOR_UNION.field(i).name for i in range(_TENSOR_UNION.num_fields)].index("F64")
_DIM_NAMES = ("detection", "track")


def tensor_column(matrices: Sequence[np.ndarray]) -> rr.ComponentColumn:
    """A Tensor:data column of 2-D float64 matrices, one per row, built directly in Arrow.

    rr.Tensor takes ~0.2 ms per matrix in Python and its batches hold one tensor only, so cue
    matrices could not be sent as columns; this builds the TensorData struct {shape, names,
    buffer: dense union (F64 arm)} of rerun-sdk 0.41 for all rows at once (same descriptor and type
    as rr.Tensor, so the viewer's TensorView and the reader see no difference).
    """
    count = len(matrices)
    pairs = pa.array(np.arange(0, 2 * count + 1, 2, dtype=np.int32))
    shapes = np.array([m.shape for m in matrices], np.uint64).reshape(-1)
    shape = pa.ListArray.from_arrays(pairs, pa.array(shapes), type=_TENSOR_TYPE.field("shape").type)
    names = pa.ListArray.from_arrays(
        pairs, pa.array(_DIM_NAMES * count), type=_TENSOR_TYPE.field("names").type
    )
    offsets = np.concatenate([[0], np.cumsum([m.size for m in matrices])]).astype(np.int32)
    values = np.concatenate([np.asarray(m, np.float64).ravel() for m in matrices])
    arms = [pa.array([], type=_TENSOR_UNION.field(i).type) for i in range(_TENSOR_UNION.num_fields)]
    arms[_F64] = pa.ListArray.from_arrays(
        pa.array(offsets), pa.array(values), type=_TENSOR_UNION.field(_F64).type
    )
    type_ids = pa.py_buffer(np.full(count, _TENSOR_UNION.type_codes[_F64], np.int8).tobytes())
    arm_offsets = pa.py_buffer(np.arange(count, dtype=np.int32).tobytes())
    buffer = pa.Array.from_buffers(_TENSOR_UNION, count, [None, type_ids, arm_offsets], children=arms)
    data = pa.StructArray.from_arrays([shape, names, buffer], fields=list(_TENSOR_TYPE))
    return rr.ComponentColumn(
        _TENSOR_DESCRIPTOR, rr.AnyBatchValue(_TENSOR_DESCRIPTOR, data), lengths=[1] * count
    )
