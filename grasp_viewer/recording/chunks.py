"""Rerun chunks as numpy: one entity's rows as a table sorted by frame, a forward cursor over the chunks of
the big entities (images, depth, masks), and the decoding of list and image cells. The reader
(reader.py) builds every query on these."""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr

from grasp_viewer.recording.layout import TIMELINE

CURSOR_CHUNKS_KEPT = 4
"""Chunks of an image entity a reader keeps behind its cursor (a report looks a frame or two back)."""

_CHANNEL_DTYPES = {
    6: np.uint8,
    7: np.int8,
    8: np.uint16,
    9: np.int16,
    10: np.uint32,
    11: np.int32,
    34: np.float32,
}
"""rr.ChannelDatatype codes of image buffers -> numpy dtypes."""


class EntityTable:
    """All rows of one entity for some components, sorted by frame; cells come out as numpy arrays."""

    def __init__(self, batches: Sequence[pa.RecordBatch]) -> None:
        tables = [pa.Table.from_batches([b]) for b in batches if b.num_rows]
        if tables:
            table = pa.concat_tables(tables, promote_options="permissive")
            frames = table.column(TIMELINE).to_numpy()
            order = np.argsort(frames, kind="stable")
            self.table = table.take(pa.array(order))
            self.frames = frames[order]
        else:
            self.table = pa.table({})
            self.frames = np.empty(0, np.int64)

    def row(self, frame: int) -> int | None:
        """The last row logged at this frame, or None."""
        hits = np.flatnonzero(self.frames == frame)
        return int(hits[-1]) if hits.size else None

    def _cell(self, column: str, row: int) -> pa.Array | None:
        if column not in self.table.column_names:
            return None
        cell = self.table.column(column)[row]
        return cell.values if cell.is_valid else None

    def values(self, column: str, row: int, dtype: type) -> np.ndarray:
        """A cell as a 1-D array (empty where the writer logged an empty array, which Rerun drops)."""
        cell = self._cell(column, row)
        if cell is None:
            return np.empty(0, dtype)
        return cell.to_numpy(zero_copy_only=False).astype(dtype, copy=False)

    def strings(self, column: str, row: int) -> list[str]:
        cell = self._cell(column, row)
        return [] if cell is None else cell.to_pylist()

    def scalar(self, column: str, row: int) -> Any:
        cell = self._cell(column, row)
        return None if cell is None or len(cell) == 0 else cell[0].as_py()

    def flat(self, column: str, dtype: type) -> tuple[np.ndarray, np.ndarray]:
        """Every row's cell concatenated, and each row's length (0 where empty)."""
        if column not in self.table.column_names or not self.table.num_rows:
            return np.empty(0, dtype), np.zeros(self.table.num_rows, np.int64)
        lists = self.table.column(column).combine_chunks()
        lengths = pc.fill_null(pc.list_value_length(lists), 0).to_numpy().astype(np.int64)
        flat = pc.list_flatten(lists).to_numpy(zero_copy_only=False).astype(dtype, copy=False)
        return flat, lengths


class ChunkCursor:
    """A forward pass over one entity's chunks that keeps the last CURSOR_CHUNKS_KEPT it read."""

    def __init__(self, chunks: Iterator[rr.chunk.Chunk], components: Sequence[str]) -> None:
        self._chunks = chunks
        self._components = components
        self._recent: deque[pa.RecordBatch] = deque(maxlen=CURSOR_CHUNKS_KEPT)

    def find(self, frame: int) -> dict[str, pa.Scalar] | None:
        """The first row at `frame` among the kept chunks or those ahead (None once they are used up)."""
        for batch in self._recent:
            found = self._row(batch, frame)
            if found is not None:
                return found
        for chunk in self._chunks:
            batch = chunk.to_record_batch()
            self._recent.append(batch)
            found = self._row(batch, frame)
            if found is not None:
                return found
        return None

    def _row(self, batch: pa.RecordBatch, frame: int) -> dict[str, pa.Scalar] | None:
        hits = np.flatnonzero(batch.column(TIMELINE).to_numpy() == frame)
        if not hits.size:
            return None
        names = [c for c in self._components if c in batch.schema.names]
        return {name: batch.column(name)[int(hits[0])] for name in names}


def list_values(cell: pa.Scalar, dtype: type) -> np.ndarray:
    """The flattened numbers of a list<...> cell (lists of fixed-size lists are flattened too)."""
    values = cell.values
    if values is None:
        return np.empty(0, dtype)
    while pa.types.is_list(values.type) or pa.types.is_fixed_size_list(values.type):
        values = values.flatten()
    return values.to_numpy(zero_copy_only=False).astype(dtype, copy=False)


def image_of(buffer: pa.Scalar, image_format: pa.Scalar) -> np.ndarray:
    """An image component (list of u8 bytes + format struct) as an (H, W) array of its channel type."""
    fmt = image_format.values[0].as_py()
    raw = list_values(buffer, np.uint8)
    return raw.view(_CHANNEL_DTYPES[fmt["channel_datatype"]]).reshape(fmt["height"], fmt["width"])
