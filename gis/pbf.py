"""The few Protocol Buffers wire-format pieces that vector tiles and map glyphs are made of.

Encoding only, by the wire format (https://protobuf.dev/programming-guides/encoding/):
varints, zigzag for signed integers, length-delimited fields (``wire type 2``) and packed
repeated ``uint32``. No schema compiler and no dependency: a Mapbox Vector Tile
(:mod:`gis.tiles`) and a glyph range (``scripts/build_glyphs.py``) use nothing else.
"""

from __future__ import annotations

import numpy as np

__all__ = ["field_bytes", "field_varint", "packed_uint32", "varint", "varints", "zigzag"]


def varint(value: int) -> bytes:
    """Return the base-128 varint of a non-negative integer (least significant group first)."""
    if value < 0:
        raise ValueError(f"varint of a negative number {value}: zigzag it first")
    out = bytearray()
    while True:
        low = value & 0x7F
        value >>= 7
        if value:
            out.append(low | 0x80)
        else:
            out.append(low)
            return bytes(out)


def zigzag(values: np.ndarray) -> np.ndarray:
    """Zigzag-encode signed integers: 0, -1, 1, -2, ... -> 0, 1, 2, 3, ... (as uint64)."""
    v = np.asarray(values, dtype=np.int64)
    return ((v << 1) ^ (v >> 63)).astype(np.uint64)


def varints(values: np.ndarray) -> bytes:
    """Return the varints of an array of non-negative integers, concatenated (vectorised)."""
    v = np.asarray(values, dtype=np.uint64)
    if v.size == 0:
        return b""
    if v.size < 48:  # NumPy's per-call cost outweighs the loop
        return b"".join(varint(int(x)) for x in v.tolist())
    n_bytes = np.ones(v.size, dtype=np.int64)
    for k in range(1, 10):
        n_bytes += v >= np.uint64(1 << (7 * k))
    starts = np.concatenate([[0], np.cumsum(n_bytes)[:-1]])
    owner = np.repeat(np.arange(v.size), n_bytes)
    pos = np.arange(int(n_bytes.sum())) - starts[owner]
    groups = (v[owner] >> (pos * 7).astype(np.uint64)) & np.uint64(0x7F)
    more = pos < n_bytes[owner] - 1
    return (groups | (more.astype(np.uint64) << np.uint64(7))).astype(np.uint8).tobytes()


def field_varint(number: int, value: int) -> bytes:
    """Return a varint field (wire type 0)."""
    return varint(number << 3) + varint(value)


def field_bytes(number: int, payload: bytes) -> bytes:
    """Return a length-delimited field (wire type 2): a string, bytes or an embedded message."""
    return varint((number << 3) | 2) + varint(len(payload)) + payload


def packed_uint32(number: int, values: np.ndarray) -> bytes:
    """Return a packed repeated ``uint32`` field."""
    return field_bytes(number, varints(values))
