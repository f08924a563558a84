"""An MCAP file written from whole batches of message records.

A logged row is two messages (``/signals`` and ``/tf``), so a 10 s run at 1 kHz is 20 000
messages. The per-message writers (``mcap``'s ``Writer.add_message``, foxglove-sdk's
``Channel.log``) cost 1.5-5 us a message in Python calls alone, more than encoding the
message. Here a batch of rows arrives as one buffer of consecutive Message records built with
numpy (see :mod:`.mcap_rows`), with each record's channel, log time and offset as arrays; the
file compresses the buffer into the open chunk (a streaming zstd frame) and appends the index
entries to the chunk's message indexes, and writes the chunk once it holds ``chunk_size``
bytes.

Every record except Message Index is serialized by the ``mcap`` library's own record classes
(:mod:`mcap.records`); Message Index records, whose library ``write`` loops in Python over
each entry, are the record's fixed header followed by the (log time, offset) pairs as one
little-endian uint64 array. The layout follows ``mcap.writer.Writer``: magic, Header, the
schemas and channels, chunks (each followed by its Message Index records), metadata, Data
End (with the CRC of everything before it), then the summary (schemas, channels, statistics, chunk and metadata indexes, summary
offsets), Footer and magic. The tests read the files with the ``mcap`` reader (indexed and
streamed, CRCs checked), check every Message Index entry against the record it points at,
and run Rerun's ``mcap check``.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from pathlib import Path

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, McapRecord, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)
from mcap.writer import MCAP0_MAGIC

__all__ = ["McapFile", "MESSAGE_HEADER", "CHUNK_SIZE", "message_record"]

#: target uncompressed chunk size (mcap's and foxglove-sdk's default)
CHUNK_SIZE = 1 << 20
#: a Message record up to its data: opcode, record length, channel id, sequence, log time,
#: publish time (little-endian, packed: 31 bytes)
MESSAGE_HEADER = np.dtype({"names": ["opcode", "length", "channel", "sequence", "log_time", "publish_time"],
                           "formats": ["u1", "<u8", "<u2", "<u4", "<u8", "<u8"],
                           "offsets": [0, 1, 9, 11, 15, 23], "itemsize": 31})
_MESSAGE_FIXED = MESSAGE_HEADER.itemsize - 9  # the record length counts from the channel id


def message_record(channel: int, log_time: int, data: bytes) -> bytes:
    """One Message record (sequence 0, publish time = log time)."""
    return struct.pack("<BQHIQQ", Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel, 0, log_time, log_time) + data


class McapFile:
    """Writes one MCAP file: :meth:`add_schema`, :meth:`add_channel`, then :meth:`add_records`
    (batches) or :meth:`add_message` (single messages) and :meth:`add_metadata`, then
    :meth:`close`. Chunks are zstd-compressed at ``level``."""

    def __init__(self, path: Path | str, *, library: str, chunk_size: int = CHUNK_SIZE, level: int = 1):
        self._fh = open(path, "wb")
        self._chunk_size = int(chunk_size)
        self._compressor = zstandard.ZstdCompressor(level=level)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = defaultdict(int)
        self._messages = 0
        self._start_time = self._end_time = None
        self._data_crc = 0  # CRC-32 of every byte written so far: the Data End's data section CRC
        self._new_chunk()
        self._put(MCAP0_MAGIC)
        self._write(Header(profile="", library=library))

    # -- records outside chunks ----------------------------------------------------------------
    def _write(self, record: McapRecord) -> tuple[int, int]:
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        offset = self._fh.tell()
        self._put(data)
        return offset, len(data)

    def _put(self, data) -> None:
        """Write bytes to the file, adding them to the data section CRC (readers check it)."""
        self._fh.write(data)
        self._data_crc = zlib.crc32(data, self._data_crc)

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._write(schema)
        return schema.id

    def add_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata={})
        self._channels.append(channel)
        self._write(channel)
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        offset, length = self._write(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    # -- messages --------------------------------------------------------------------------------
    def add_message(self, channel: int, log_time: int, data: bytes) -> None:
        self.add_records(message_record(channel, log_time, data), np.array([channel]), np.array([log_time]),
                         np.array([0]))

    def add_records(self, records, channels: np.ndarray, log_times: np.ndarray, offsets: np.ndarray) -> None:
        """Append consecutive Message records (a bytes-like buffer) to the open chunk; record i
        is on channel ``channels[i]`` at ``log_times[i]`` and starts ``offsets[i]`` bytes into
        the buffer."""
        if len(channels) == 0:
            return
        data = memoryview(records).cast("B")
        log_times = np.asarray(log_times, dtype=np.uint64)
        at = np.asarray(offsets, dtype=np.uint64) + np.uint64(self._chunk_bytes)
        channels = np.asarray(channels)
        for channel in np.unique(channels).tolist():
            mine = channels == channel
            self._index[channel].append(np.column_stack([log_times[mine], at[mine]]))
            self._counts[channel] += int(np.count_nonzero(mine))
        first, last = int(log_times.min()), int(log_times.max())
        self._messages += len(channels)
        self._start_time = first if self._start_time is None else min(self._start_time, first)
        self._end_time = last if self._end_time is None else max(self._end_time, last)
        self._chunk_start = first if self._chunk_start is None else min(self._chunk_start, first)
        self._chunk_end = last if self._chunk_end is None else max(self._chunk_end, last)
        # compressed as it comes (one zstd frame per chunk), so that finishing a chunk, the
        # last one above all, only flushes the frame
        self._compressed.append(self._stream.compress(data))
        self._crc = zlib.crc32(data, self._crc)
        self._chunk_bytes += data.nbytes
        if self._chunk_bytes >= self._chunk_size:
            self._finish_chunk()

    def _new_chunk(self) -> None:
        self._stream = self._compressor.compressobj()
        self._compressed: list[bytes] = []
        self._crc = 0
        self._chunk_bytes = 0
        self._index: dict[int, list[np.ndarray]] = defaultdict(list)
        self._chunk_start = self._chunk_end = None

    def _finish_chunk(self) -> None:
        if not self._chunk_bytes:
            return
        self._compressed.append(self._stream.flush())
        compressed = b"".join(self._compressed)
        chunk = Chunk(compression="zstd", data=compressed, message_start_time=self._chunk_start,
                      message_end_time=self._chunk_end, uncompressed_crc=self._crc, uncompressed_size=self._chunk_bytes)
        chunk_offset, chunk_length = self._write(chunk)
        index_offsets: dict[int, int] = {}
        index_start = self._fh.tell()
        for channel in sorted(self._index):
            entries = np.ascontiguousarray(np.concatenate(self._index[channel]), dtype="<u8")
            index_offsets[channel] = self._fh.tell()
            self._put(struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + entries.nbytes, channel, entries.nbytes))
            self._put(entries.tobytes())
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end, chunk_start_offset=chunk_offset,
            chunk_length=chunk_length, message_index_offsets=index_offsets,
            message_index_length=self._fh.tell() - index_start, compression="zstd",
            compressed_size=len(compressed), uncompressed_size=self._chunk_bytes))
        self._new_chunk()

    # -- the end -----------------------------------------------------------------------------------
    def close(self) -> None:
        """Write the last chunk, the summary and the footer, and close the file."""
        fh = self._fh
        try:
            self._finish_chunk()
            self._write(DataEnd(data_section_crc=self._data_crc))
            summary_start = fh.tell()
            summary = RecordBuilder()
            groups: list[SummaryOffset] = []
            statistics = Statistics(
                message_count=self._messages, schema_count=len(self._schemas), channel_count=len(self._channels),
                attachment_count=0, metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
                message_start_time=self._start_time or 0, message_end_time=self._end_time or 0,
                channel_message_counts=dict(sorted(self._counts.items())))
            for opcode, records in ((Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels),
                                    (Opcode.STATISTICS, [statistics]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
                                    (Opcode.METADATA_INDEX, self._metadata_indexes)):
                if records:
                    start = summary.count
                    for record in records:
                        record.write(summary)
                    groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                                group_length=summary.count - start))
            offsets_start = summary_start + summary.count
            for group in groups:
                group.write(summary)
            data = summary.end()
            # the footer's CRC covers the summary and the footer up to the CRC itself
            crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, offsets_start),
                             zlib.crc32(data))
            fh.write(data)
            self._write(Footer(summary_start=summary_start, summary_offset_start=offsets_start, summary_crc=crc))
            fh.write(MCAP0_MAGIC)
        finally:
            fh.close()

    def discard(self) -> None:
        """Close the file without finishing it (the caller removes it)."""
        self._fh.close()
