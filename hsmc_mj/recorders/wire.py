"""Protobuf's wire format for a whole batch of messages at once, with numpy.

A recording's rows are thousands of messages of the same shape (``/signals``, ``/tf``), and
building each with the protobuf library costs microseconds of Python per message, more than
a step of the compiled loop. Here a batch of k messages is a list of byte columns, each a
(k, w) block of bytes with a mask of the rows that hold it; the encoding of row r is its
columns' masked bytes in order, so the whole batch is one boolean selection of the stacked
blocks. The bytes are those protobuf's own ``SerializeToString`` gives (proto3, fields in
number order): a scalar field equal to its default (an int 0, a double whose bits are all
zero: +0.0, not -0.0) is left out, a submessage that was set is written even when empty
(``tests/test_mcap_writer.py`` compares them message for message with the protobuf library).

    tag(n, wire) = varint(n << 3 | wire)          wire: 0 varint, 1 fixed64, 2 length, 5 fixed32
    varint(v)    = 7 bits a byte, low first, the high bit set on every byte but the last
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = ["Columns", "varint", "tag", "VARINT", "FIXED64", "LENGTH", "FIXED32"]

VARINT, FIXED64, LENGTH, FIXED32 = 0, 1, 2, 5
#: an integer of ``size`` bytes whose every byte is 1 (a row of True in a mask of bytes)
_ONES = {4: 0x01010101, 8: 0x0101010101010101}


def varint(value: int) -> bytes:
    """The varint of a non-negative ``value`` (a constant: a tag, a fixed string's length)."""
    if value < 0:
        raise ValueError("a varint here is non-negative")
    out = bytearray()
    while True:
        low, value = value & 0x7F, value >> 7
        out.append(low | (0x80 if value else 0))
        if not value:
            return bytes(out)


def tag(number: int, wire: int) -> bytes:
    return varint(number << 3 | wire)


@lru_cache(maxsize=256)
def _scalar_layout(numbers: tuple[int, ...], kind: str):
    """The fixed parts of :meth:`Columns.scalars`'s encoding of fields ``numbers``: (value
    dtype, its bits' dtype, the tags (fields, width: each padded to the widest), which of
    those bytes are the tag's, the (tag, value) slot dtype, a whole row's mask when every
    field is there, each field's encoded size)."""
    dtype, wire, bits = {"double": ("<f8", FIXED64, np.uint64), "fixed32": ("<u4", FIXED32, np.uint32)}[kind]
    size = np.dtype(dtype).itemsize
    tags = [tag(n, wire) for n in numbers]
    width = max(len(t) for t in tags)
    # each field: its tag (padded to the widest, the padding masked out), then its value
    head = np.zeros((len(numbers), width), dtype=np.uint8)
    used = np.zeros((len(numbers), width), dtype=bool)
    for j, t in enumerate(tags):
        head[j, : len(t)] = np.frombuffer(t, dtype=np.uint8)
        used[j, : len(t)] = True
    slot = np.dtype([("tag", np.uint8, (width,)), ("value", dtype)])
    whole = np.concatenate([used, np.ones((len(numbers), size), dtype=bool)], axis=1).ravel()
    sizes = np.array([len(t) + size for t in tags])
    for a in (head, used, whole, sizes):
        a.setflags(write=False)
    return np.dtype(dtype), bits, head, used, slot, whole, sizes


class Columns:
    """The byte columns of a batch of ``k`` messages of one type (or of one submessage field)."""

    def __init__(self, k: int):
        self.k = k
        self._bytes: list[np.ndarray] = []  # (k, w) uint8
        self._masks: list[np.ndarray] = []  # (k, w) bool
        self._lengths = np.zeros(k, dtype=np.int64)  # each row's bytes so far

    def _add(self, data: np.ndarray, mask: np.ndarray, lengths: np.ndarray | None = None) -> None:
        self._bytes.append(data)
        self._masks.append(mask)
        self._lengths += mask.sum(axis=1) if lengths is None else lengths

    def const(self, data: bytes, present: np.ndarray | None = None) -> None:
        """The same bytes in every row (or in the rows where ``present``)."""
        row = np.frombuffer(data, dtype=np.uint8)
        if present is None:
            mask, lengths = np.broadcast_to(np.True_, (self.k, row.size)), row.size
        else:
            mask, lengths = np.broadcast_to(present[:, None], (self.k, row.size)), row.size * present
        self._add(np.broadcast_to(row, (self.k, row.size)), mask, lengths)

    def raw(self, data: np.ndarray) -> None:
        """(k, w) bytes in every row (a record header that is not protobuf)."""
        self._add(data, np.ones(data.shape, dtype=bool), data.shape[1])

    def extend(self, other: "Columns") -> None:
        """``other``'s columns after these (a message that follows in the same rows)."""
        self._bytes += other._bytes
        self._masks += other._masks
        self._lengths += other._lengths

    def varint_column(self, values: np.ndarray, present: np.ndarray | None = None) -> None:
        """A varint per row of ``values`` (non-negative integers below 2**63)."""
        v = np.asarray(values, dtype=np.uint64)
        top = int(v.max()) if v.size else 0
        if top < 0x80:  # one byte each (a short submessage's length, the first seconds)
            mask = np.ones((self.k, 1), dtype=bool) if present is None else present[:, None]
            self._add(v.astype(np.uint8)[:, None], mask, 1 if present is None else present)
            return
        width = max(1, -(-top.bit_length() // 7))
        shifts = np.arange(width, dtype=np.uint64) * np.uint64(7)
        groups = (v[:, None] >> shifts) & np.uint64(0x7F)
        # bytes a value takes: 1 + how many of 2**7, 2**14, ... it reaches
        used = 1 + (v[:, None] >= (np.uint64(1) << shifts[1:])).sum(axis=1) if width > 1 else np.ones(self.k, int)
        index = np.arange(width)
        more = index[None, :] < (used[:, None] - 1)
        data = (groups | np.where(more, np.uint64(0x80), np.uint64(0))).astype(np.uint8)
        mask = index[None, :] < used[:, None]
        if present is not None:
            mask &= present[:, None]
        self._add(data, mask)

    def scalars(self, numbers: list[int], values: np.ndarray, kind: str) -> None:
        """Fields ``numbers`` (ascending) of every row, ``values`` (k, len(numbers)): ``kind``
        "double" (float64) or "fixed32" (uint32); a field is left out where its bits are all
        zero (proto3's default)."""
        dtype, bits, head, used, slot, whole, sizes = _scalar_layout(tuple(numbers), kind)
        fields = len(numbers)
        v = np.ascontiguousarray(np.asarray(values).reshape(self.k, fields), dtype=dtype)
        present = v.view(bits) != 0
        always = present.all(axis=0)
        if not always.all() and not (present[:, ~always].any()):
            # the fields left out are left out in every row (a zero coordinate of a planar
            # model): the others', whose every row is the same shape
            if always.any():
                self.scalars([n for n, keep in zip(numbers, always.tolist()) if keep], v[:, always], kind)
            return
        # one element per field: the copies move whole values, not bytes (a mask byte is 0 or 1)
        data = np.empty((self.k, fields), dtype=slot)
        data["tag"] = head
        data["value"] = v
        data = data.view(np.uint8).reshape(self.k, -1)
        if always.all():  # no field left out (the usual rows): every row's mask is the same
            self._add(data, np.broadcast_to(whole, data.shape), int(sizes.sum()))
            return
        mask = np.empty((self.k, fields), dtype=np.dtype([("tag", np.bool_, (head.shape[1],)), ("value", bits)]))
        np.logical_and(used, present[:, :, None], out=mask["tag"])
        mask["value"] = present * bits(_ONES[v.itemsize])
        self._add(data, mask.view(np.bool_).reshape(self.k, -1), present @ sizes)

    def uint(self, number: int, values: np.ndarray) -> None:
        """Varint field ``number`` (non-negative integers), left out where 0."""
        v = np.asarray(values, dtype=np.uint64)
        present = v != 0
        self.const(tag(number, VARINT), present)
        self.varint_column(v, present)

    def message(self, number: int, sub: "Columns") -> None:
        """Submessage field ``number``, set in every row (written even when empty)."""
        self.const(tag(number, LENGTH))
        self.varint_column(sub.lengths())
        self.extend(sub)

    def lengths(self) -> np.ndarray:
        """Each row's encoded size [bytes]."""
        return self._lengths.copy()

    def blocks(self) -> tuple[np.ndarray, np.ndarray]:
        """The stacked (k, W) bytes and mask: row r's encoding is ``data[r][mask[r]]``."""
        if not self._bytes:  # every field left out in every row
            return np.zeros((self.k, 0), dtype=np.uint8), np.zeros((self.k, 0), dtype=bool)
        return np.hstack(self._bytes), np.hstack(self._masks)

    def encode(self) -> list[bytes]:
        """Each row's encoding."""
        data, mask = self.blocks()
        flat = data[mask].tobytes()
        ends = np.cumsum(self._lengths).tolist()
        return [flat[a:b] for a, b in zip([0, *ends[:-1]], ends)]
