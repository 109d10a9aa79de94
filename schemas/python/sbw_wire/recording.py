"""The column batches of an sbw recording, standard library only.

`sbw run` records the loop's topics (sensor, command, reference, telemetry) as protobuf messages
`columnbatch.ColumnBatch`: `rows` samples, each field of the message one column. A column has a
`name` (the field's path: `header.sequence`, `steering_angle`, `theta.3`), a `kind` (F64, UINT,
INT, BOOL, ENUM), `present` (one byte per row, 1 where the value is there; empty: every row),
`data` (the present values, 8 bytes little-endian each, byte-stream split: byte 0 of every
value, then byte 1 of every value, ...; UINT, INT, BOOL and ENUM as the wrapping difference to
the previous value) and `labels` (ENUM: the variant names by index). Other topics (control,
status) are one protobuf message per sample.

    from sbw_wire.recording import rows
    for row in rows(batch):            # batch: a decoded ColumnBatch message
        print(row["header"]["sequence"], row["steering_angle"])
"""

from __future__ import annotations

import struct
from typing import Any, Dict, Iterator, List, Optional, Sequence

BATCH_SCHEMA = "columnbatch.ColumnBatch"
KINDS = ("F64", "UINT", "INT", "BOOL", "ENUM")
MASK = (1 << 64) - 1


def split_values(values: Sequence[int]) -> bytes:
    """8-byte values (as unsigned integers) byte-stream split, as the recorder writes them."""
    n = len(values)
    raw = b"".join(struct.pack("<Q", v & MASK) for v in values)
    out = bytearray(8 * n)
    for j in range(8):
        out[j * n:(j + 1) * n] = raw[j::8]
    return bytes(out)


def unsplit_values(data: bytes) -> List[int]:
    """The 8-byte values (unsigned integers) of a byte-stream split column."""
    if len(data) % 8:
        raise ValueError(f"column data of {len(data)} bytes is not 8-byte values")
    n = len(data) // 8
    raw = bytearray(8 * n)
    for j in range(8):
        raw[j::8] = data[j * n:(j + 1) * n]
    return list(struct.unpack(f"<{n}Q", raw))


def column_values(kind: str, data: bytes) -> List[Any]:
    """A column's present values as Python numbers (ENUM: the variant index)."""
    words = unsplit_values(data)
    if kind == "F64":
        return list(struct.unpack(f"<{len(words)}d", struct.pack(f"<{len(words)}Q", *words)))
    out, prev = [], 0
    for w in words:
        prev = (prev + w) & MASK
        if kind == "INT" and prev >= 1 << 63:
            out.append(prev - (1 << 64))
        elif kind == "BOOL":
            out.append(prev != 0)
        else:
            out.append(prev)
    return out


def _kind_name(column: Any) -> str:
    k = column.kind
    if isinstance(k, str):
        return k.upper()
    try:
        return column.DESCRIPTOR.fields_by_name["kind"].enum_type.values_by_number[k].name.upper()
    except (AttributeError, KeyError):
        return KINDS[k]


def _put(row: Dict[str, Any], path: List[str], value: Any) -> None:
    for p in path[:-1]:
        row = row.setdefault(p, {})
    row[path[-1]] = value


def _lists(node: Any) -> Any:
    """Maps whose keys are all indices 0..n become lists."""
    if not isinstance(node, dict):
        return node
    node = {k: _lists(v) for k, v in node.items()}
    if node and all(k.isdigit() for k in node):
        return [node[str(i)] for i in range(len(node))]
    return node


def rows(batch: Any) -> Iterator[Dict[str, Any]]:
    """The rows of a decoded ColumnBatch as nested dicts (absent values: None)."""
    n = batch.rows
    cols = []
    for c in batch.columns:
        kind = _kind_name(c)
        values = column_values(kind, bytes(c.data))
        present = bytes(c.present)
        if present:
            if sum(1 for p in present if p) != len(values) or len(present) != n:
                raise ValueError(f"column {c.name}: presence does not match its values")
            it = iter(values)
            cells: List[Optional[Any]] = [next(it) if p else None for p in present]
        else:
            if len(values) != n:
                raise ValueError(f"column {c.name}: {len(values)} values for {n} rows")
            cells = list(values)
        if kind == "ENUM":
            labels = list(c.labels)
            cells = [labels[v] if v is not None and v < len(labels) else v for v in cells]
        cols.append((c.name.split("."), cells))
    for i in range(n):
        row: Dict[str, Any] = {}
        for path, cells in cols:
            _put(row, path, cells[i])
        yield _lists(row)
