"""Protobuf's wire format for a whole batch of messages at once, with numpy.

A recording's rows are thousands of messages of the same shape (``/signals``, ``/tf``), and
building each with the protobuf library costs microseconds of Python per message, more than
a step of the compiled loop. Here a batch of k messages is a list of *leaves* in wire order
(constant bytes, a group of scalar fields, a varint, a submessage's length, a record header's
fixed-width integer), each knowing the bytes it takes in every row (0 where it is left out).
Consecutive rows in which every leaf takes the same bytes (a *run*: the rows between two
changes of a varint's width or of the fields left out; a /tf's timestamp makes four a second)
share one layout: a template row holds the constant bytes (tags, frame names, submessage
lengths) and the values are written into the whole run a field, or a group of fields with a
stride, at a time. (Numpy's copies of narrow per-row blocks cost ~15 ns a row each, so the
batch is never built as a column of bytes per field and compacted.)

The bytes are those protobuf's own ``SerializeToString`` gives (proto3, fields in number
order): a scalar field equal to its default (an int 0, a double whose bits are all zero:
+0.0, not -0.0) is left out, a submessage that was set is written even when empty
(``tests/test_mcap_batch.py`` compares them message for message with the protobuf library).

    tag(n, wire) = varint(n << 3 | wire)          wire: 0 varint, 1 fixed64, 2 length, 5 fixed32
    varint(v)    = 7 bits a byte, low first, the high bit set on every byte but the last
"""

from __future__ import annotations

import numpy as np

__all__ = ["Columns", "varint", "tag", "varint_widths", "VARINT", "FIXED64", "LENGTH", "FIXED32"]

VARINT, FIXED64, LENGTH, FIXED32 = 0, 1, 2, 5
#: fields of one scalar group at most: which of them a row has is one int64
_GROUP_FIELDS = 62
#: rows a shape's runs must have on average to be written in place (a run costs ~30 us of
#: fills; a row of the buffered way ~1 us)
RUN_ROWS = 32
_KINDS = {"double": ("<f8", FIXED64, np.uint64), "fixed32": ("<u4", FIXED32, np.uint32)}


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


def varint_widths(values: np.ndarray) -> np.ndarray:
    """The bytes each varint of ``values`` (uint64) takes: 1 + how many of 2**7, 2**14, ... it
    reaches."""
    widths = np.ones(values.shape, dtype=np.int64)
    top = int(values.max()) if values.size else 0
    for shift in range(7, top.bit_length(), 7):
        widths += values >= np.uint64(1 << shift)
    return widths


def _field(buf: np.ndarray, rows: int, length: int, offset: int, dtype, count: int = 1, stride: int = 0) -> np.ndarray:
    """A view of ``buf`` (``rows`` rows of ``length`` bytes) as values of ``dtype`` at
    ``offset`` in each row: (rows,), or (rows, count) ``stride`` bytes apart."""
    if not stride:
        return np.ndarray((rows,), dtype=dtype, buffer=buf, offset=offset, strides=(length,))
    return np.ndarray((rows, count), dtype=dtype, buffer=buf, offset=offset, strides=(length, stride))


class _Const:
    """The same bytes in every row (or in the rows where ``present``)."""

    def __init__(self, data: bytes, present: np.ndarray | None):
        self.data = data
        self.code = present  # the row's shape here: whether the bytes are there
        self.widths = len(data) if present is None else len(data) * present.astype(np.int64)

    def lay(self, row: int, template: bytearray, fills: list) -> None:
        if self.code is None or self.code[row]:
            template += self.data


class _Fixed:
    """A fixed-width little-endian integer in every row (a record header's, not protobuf)."""

    code = None

    def __init__(self, values: np.ndarray, dtype: str):
        self.values, self.dtype = values, np.dtype(dtype)
        self.widths = self.dtype.itemsize

    def lay(self, row: int, template: bytearray, fills: list) -> None:
        fills.append((self._fill, len(template)))
        template += bytes(self.dtype.itemsize)

    def _fill(self, buf, rows, n, length, offset) -> None:
        _field(buf, n, length, offset, self.dtype)[:] = self.values[rows]


class _Varint:
    """A varint per row (left out where not ``present``); ``constant_in_run``: its value is a
    function of the row's shape (a submessage's length), so a run's layout holds its bytes."""

    def __init__(self, values: np.ndarray, present: np.ndarray | None, constant_in_run: bool = False):
        self.values = np.asarray(values, dtype=np.uint64)
        widths = varint_widths(self.values)
        self.constant_in_run = constant_in_run
        self._packed = None if constant_in_run else _packed(self.values, widths)
        if present is not None:
            widths = widths * present
        self.code = self.widths = widths

    def lay(self, row: int, template: bytearray, fills: list) -> None:
        width = int(self.widths[row])
        if not width:
            return
        if self.constant_in_run:
            template += varint(int(self.values[row]))
            return
        for at, size in _pieces(width):
            fills.append((self._piece(at, size), len(template) + at))
        template += bytes(width)

    def _piece(self, at: int, size: int):
        """The varint's bytes ``at .. at + size``, as one little-endian integer."""
        dtype = np.dtype(f"<u{size}")
        packed = self._packed[at // 8]
        shift = np.uint64(8 * (at % 8))

        def fill(buf, rows, n, length, offset) -> None:
            _field(buf, n, length, offset, dtype)[:] = packed[rows] >> shift

        return fill


def _packed(values: np.ndarray, widths: np.ndarray) -> list[np.ndarray]:
    """Each row's varint bytes as little-endian uint64 words (bytes 0-7, then 8-9)."""
    words = []
    for first in range(0, int(widths.max()) if widths.size else 0, 8):
        word = np.zeros(values.shape, dtype=np.uint64)
        for i in range(first, min(first + 8, int(widths.max()))):
            byte = (values >> np.uint64(7 * i)) & np.uint64(0x7F)
            byte |= np.where(i < widths - 1, np.uint64(0x80), np.uint64(0))
            word |= byte << np.uint64(8 * (i - first))
        words.append(word)
    return words


def _pieces(width: int) -> list[tuple[int, int]]:
    """``width`` bytes as (offset, size) pieces of 8, 4, 2 and 1 bytes."""
    out, at = [], 0
    for size in (8, 4, 2, 1):
        while width - at >= size:
            out.append((at, size))
            at += size
    return out


class _Scalars:
    """Fields of one tag width and one kind ("double" or "fixed32"), each left out where its
    value's bits are all zero: ``tags`` (the fields' tag bytes), ``values`` (k, fields)."""

    def __init__(self, tags: list[bytes], values: np.ndarray, present: np.ndarray, kind: str):
        self.tags, self.dtype = tags, np.dtype(_KINDS[kind][0])
        self.values = values
        self.slot = len(tags[0]) + self.dtype.itemsize
        if present.all():  # the usual rows
            self.code, self.widths = None, self.slot * len(tags)
        else:
            self.present = present
            self.code = present @ (np.int64(1) << np.arange(len(tags), dtype=np.int64))  # the fields a row has
            self.widths = self.slot * present.sum(axis=1)

    def lay(self, row: int, template: bytearray, fills: list) -> None:
        here = [True] * len(self.tags) if self.code is None else self.present[row].tolist()
        if all(here):  # every field: one strided copy for all of them
            fills.append((self._all, len(template) + len(self.tags[0])))
            template += b"".join(t + bytes(self.dtype.itemsize) for t in self.tags)
            return
        for j, (t, there) in enumerate(zip(self.tags, here)):
            if there:
                fills.append((self._one(j), len(template) + len(t)))
                template += t + bytes(self.dtype.itemsize)

    def _all(self, buf, rows, n, length, offset) -> None:
        _field(buf, n, length, offset, self.dtype, len(self.tags), self.slot)[:] = self.values[rows]

    def _one(self, j: int):
        def fill(buf, rows, n, length, offset) -> None:
            _field(buf, n, length, offset, self.dtype)[:] = self.values[rows, j]

        return fill


def _write(buf: np.ndarray, rows, n: int, length: int, template: bytes, fills: list) -> None:
    """``n`` rows of one layout into ``buf``: the template into every row (a memcpy a row; a
    broadcast of bytes would copy them one by one), then each fill from the rows ``rows``."""
    buf.view(f"V{length}")[:] = np.void(template)
    for fill, offset in fills:
        fill(buf, rows, n, length, offset)


class Columns:
    """The leaves of a batch of ``k`` messages of one type (or of one submessage field)."""

    def __init__(self, k: int):
        self.k = k
        self._leaves: list = []
        self._lengths = np.zeros(k, dtype=np.int64)  # each row's bytes so far

    def _add(self, leaf) -> None:
        self._leaves.append(leaf)
        self._lengths += leaf.widths

    def const(self, data: bytes, present: np.ndarray | None = None) -> None:
        """The same bytes in every row (or in the rows where ``present``)."""
        if data:
            self._add(_Const(data, None if present is None else np.asarray(present, dtype=bool)))

    def fixed(self, values: np.ndarray, dtype: str) -> None:
        """A fixed-width integer ``dtype`` (e.g. "<u8") in every row (a record header's)."""
        self._add(_Fixed(np.asarray(values).astype(dtype, copy=False), dtype))

    def extend(self, other: "Columns") -> None:
        """``other``'s leaves after these (a message that follows in the same rows)."""
        self._leaves += other._leaves
        self._lengths += other._lengths

    def varint_column(self, values: np.ndarray, present: np.ndarray | None = None) -> None:
        """A varint per row of ``values`` (non-negative integers below 2**63)."""
        self._add(_Varint(values, present))

    def scalars(self, numbers: list[int], values: np.ndarray, kind: str) -> None:
        """Fields ``numbers`` (ascending) of every row, ``values`` (k, len(numbers)): ``kind``
        "double" (float64) or "fixed32" (uint32); a field is left out where its bits are all
        zero (proto3's default). Fields left out in every row are dropped here (a planar
        model's zero coordinates); the rest go in groups of one tag width."""
        dtype, wire, bits = _KINDS[kind]
        # any strides (a body's columns of the poses): the fills copy from them as they are
        v = np.asarray(values, dtype=dtype).reshape(self.k, len(numbers))
        present = v.view(bits) != 0
        if not present.all():  # a field at a time: numpy's reductions along short rows are slow
            keep = [j for j in range(len(numbers)) if present[:, j].any()]
            numbers, v, present = [numbers[j] for j in keep], v[:, keep], present[:, keep]
        tags = [tag(n, wire) for n in numbers]
        start = 0
        for end in range(1, len(tags) + 1):
            if end == len(tags) or len(tags[end]) != len(tags[start]) or end - start == _GROUP_FIELDS:
                self._add(_Scalars(tags[start:end], v[:, start:end], present[:, start:end], kind))
                start = end

    def uint(self, number: int, values: np.ndarray) -> None:
        """Varint field ``number`` (non-negative integers), left out where 0."""
        v = np.asarray(values, dtype=np.uint64)
        present = v != 0
        self.const(tag(number, VARINT), present)
        self.varint_column(v, present)

    def message(self, number: int, sub: "Columns") -> None:
        """Submessage field ``number``, set in every row (written even when empty)."""
        self.const(tag(number, LENGTH))
        self._add(_Varint(sub.lengths(), None, constant_in_run=True))
        self.extend(sub)

    def lengths(self) -> np.ndarray:
        """Each row's encoded size [bytes]."""
        return self._lengths.copy()

    def _shapes(self) -> np.ndarray:
        """(leaves whose shape changes, k): each row's shape in each of them."""
        varying = list({id(leaf.code): leaf.code for leaf in self._leaves if leaf.code is not None}.values())
        return np.stack([np.asarray(c, dtype=np.int64) for c in varying]) if varying else np.zeros((0, self.k), np.int64)

    def runs(self, shapes: np.ndarray | None = None) -> list[tuple[int, int]]:
        """The [a, b) ranges of consecutive rows of one shape (every leaf the same bytes)."""
        shapes = self._shapes() if shapes is None else shapes
        if not self.k:
            return []
        cuts = (np.flatnonzero((shapes[:, 1:] != shapes[:, :-1]).any(axis=0)) + 1).tolist()  # along k: fast
        bounds = [0, *cuts, self.k]
        return list(zip(bounds[:-1], bounds[1:]))

    def joined(self) -> np.ndarray:
        """Every row's encoding, one after the other (uint8). The runs of one shape share a
        layout; runs of :data:`RUN_ROWS` rows or more on average are written in place, shorter
        ones (a value that is zero now and then) all at once into a buffer of their own, which
        is then copied a run at a time."""
        out = np.empty(int(self._lengths.sum()), dtype=np.uint8)
        starts = np.cumsum(self._lengths) - self._lengths
        shapes = self._shapes()
        groups: dict[bytes, list] = {}
        for a, b in self.runs(shapes):
            groups.setdefault(shapes[:, a].tobytes(), []).append((a, b))
        for runs in groups.values():
            first = runs[0][0]
            length = int(self._lengths[first])
            if not length:
                continue
            layout = self._layout(first)
            if sum(b - a for a, b in runs) >= RUN_ROWS * len(runs):  # long runs: each in place
                for a, b in runs:
                    _write(out[int(starts[a]) : int(starts[a]) + (b - a) * length], slice(a, b), b - a, length, *layout)
                continue
            rows = np.concatenate([np.arange(a, b) for a, b in runs])
            buf = np.empty(rows.size * length, dtype=np.uint8)
            _write(buf, rows, rows.size, length, *layout)
            at = 0
            for a, b in runs:
                size = (b - a) * length
                out[int(starts[a]) : int(starts[a]) + size] = buf[at : at + size]
                at += size
        return out

    def _layout(self, row: int) -> tuple[bytes, list]:
        """The template (the constant bytes) and the fills (fill, offset) of row ``row``'s shape."""
        template, fills = bytearray(), []
        for leaf in self._leaves:
            leaf.lay(row, template, fills)
        return bytes(template), fills

    def encode(self) -> list[bytes]:
        """Each row's encoding."""
        flat = self.joined().tobytes()
        ends = np.cumsum(self._lengths).tolist()
        return [flat[a:b] for a, b in zip([0, *ends[:-1]], ends)]
