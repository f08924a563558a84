"""MCAP message records a batch at a time: the ``mcap`` library's writer, without its per-message Python.

:class:`mcap.writer.Writer` costs about 4 us of Python per message (a record object, a dozen
small writes, the indexes and statistics), two messages a row: more than a step of the
compiled loop. :func:`add_records` takes the message records of a whole batch as one
``bytes`` (built with numpy, :func:`message_header` and :mod:`.wire`) and does to the writer
what its ``add_message`` does for each of them, in order: the
statistics, the chunk's times and message indexes, and a chunk ends after the first message
that takes it past ``chunk_size``, as there. The file is the same, byte for byte, as the one
``add_message`` writes for the same messages (``tests/test_mcap_writer.py``). It uses the
writer's own chunk builder and statistics (name-mangled attributes of mcap 1.x); where they
are not there (another version of the library), each record goes through ``add_message``.

    Message record: opcode 0x05 | length u64 | channel u16 | sequence u32 | log_time u64 | publish_time u64 | data
"""

from __future__ import annotations

import numpy as np
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import Writer

from .wire import Columns

__all__ = ["add_records", "message_header", "HEADER_BYTES"]

#: a message record's bytes before its data
HEADER_BYTES = 1 + 8 + 2 + 4 + 8 + 8
_MESSAGE = 0x05


def message_header(channel: int, log_time: np.ndarray, data_lengths: np.ndarray) -> Columns:
    """The record headers of a batch of messages on ``channel`` (publish time = log time,
    sequence 0, as the recorder writes them)."""
    k = log_time.shape[0]
    cols = Columns(k)
    cols.const(bytes([_MESSAGE]))
    cols.fixed(HEADER_BYTES - 9 + np.asarray(data_lengths, dtype=np.uint64), "<u8")
    cols.const(np.array([channel], dtype="<u2").tobytes() + bytes(4))  # the channel, sequence 0
    cols.fixed(log_time, "<u8")
    cols.fixed(log_time, "<u8")  # publish time
    return cols


class _BatchIndex(MessageIndex):
    """A chunk's message index of one channel whose entries (log time, offset) come as
    (n, 2) arrays (and single tuples from ``add_message``), written in one piece: the bytes
    of :meth:`MessageIndex.write`."""

    def write(self, stream) -> None:
        parts = [r if isinstance(r, np.ndarray) else np.array([r], dtype=np.uint64) for r in self.records]
        entries = np.concatenate(parts).astype("<u8") if parts else np.zeros((0, 2), dtype="<u8")
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(entries.shape[0] * 16)
        stream.write(entries.tobytes())
        stream.finish_record()


def _internals(writer: Writer):
    """The writer's chunk builder, statistics, chunk size and chunk-ending step (name-mangled
    attributes of mcap 1.x's Writer), or None."""
    try:
        return (writer._Writer__chunk_builder, writer._Writer__statistics, writer._Writer__chunk_size,
                writer._Writer__maybe_finalize_chunk)
    except AttributeError:
        return None


def add_records(writer: Writer, records: bytes, starts: np.ndarray, channels: np.ndarray, log_times: np.ndarray) -> None:
    """Add the message records ``records`` (concatenated; record j begins at ``starts[j]``, on
    ``channels[j]`` at ``log_times[j]``) to ``writer``, as its ``add_message`` would add them one
    by one."""
    n = len(starts)
    if n == 0:
        return
    starts = np.asarray(starts, dtype=np.int64)
    ends = np.append(starts[1:], len(records))
    inner = _internals(writer)
    if inner is None or inner[0] is None:  # another mcap, or no chunks: its own add_message
        _one_by_one(writer, records, starts, ends, channels, log_times)
        return
    builder, stats, chunk_size, maybe_finalize = inner
    view = memoryview(records)
    times = np.asarray(log_times, dtype=np.int64)
    chans = np.asarray(channels, dtype=np.int64)
    first = 0
    while first < n:
        base = builder.count - int(starts[first])  # the chunk's offset of the batch's byte 0
        # add_message ends the chunk after the first message that takes it past chunk_size
        over = np.nonzero(base + ends[first:] > chunk_size)[0]
        last = first + int(over[0]) if over.size else n - 1
        _segment(builder, stats, view, starts, ends, chans, times, first, last + 1, base)
        maybe_finalize()
        first = last + 1


def _segment(builder, stats, view, starts, ends, chans, times, a: int, b: int, base: int) -> None:
    """Messages a..b-1 into the chunk being built: what add_message does for each of them."""
    seg_times, seg_chans = times[a:b], chans[a:b]
    lo, hi = int(seg_times.min()), int(seg_times.max())
    if stats.message_count == 0:
        stats.message_start_time = int(seg_times[0])
    stats.message_start_time = min(lo, stats.message_start_time)
    stats.message_end_time = max(hi, stats.message_end_time)
    if builder.num_messages == 0:
        builder.message_start_time = int(seg_times[0])
    builder.message_start_time = min(lo, builder.message_start_time)
    builder.message_end_time = max(hi, builder.message_end_time)
    ids, first_at = np.unique(seg_chans, return_index=True)
    entries = np.column_stack([seg_times, starts[a:b] + base]).astype(np.uint64)
    indices = builder.message_indices
    for channel in ids[np.argsort(first_at)].tolist():  # indexes in the order channels first appear
        picked = seg_chans == channel
        stats.channel_message_counts[channel] += int(picked.sum())
        held = indices.get(channel)
        if not isinstance(held, _BatchIndex):  # (the same key: its place in the order stays)
            indices[channel] = _BatchIndex(channel_id=channel, records=list(held.records) if held else [])
        indices[channel].records.append(entries[picked])
    stats.message_count += b - a
    builder.num_messages += b - a
    builder.record_writer.write(view[int(starts[a]) : int(ends[b - 1])])


def _one_by_one(writer: Writer, records: bytes, starts, ends, channels, log_times) -> None:
    for s, e, channel, when in zip(starts.tolist(), ends.tolist(), np.asarray(channels).tolist(),
                                   np.asarray(log_times).tolist()):
        writer.add_message(channel, when, records[s + HEADER_BYTES : e], when)
