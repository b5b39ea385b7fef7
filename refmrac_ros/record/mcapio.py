"""Writing and reading run logs in MCAP, the way rosbag2 does.

Profile ``ros2``; one ``ros2msg`` schema per type with the full definition
text; message encoding ``cdr``; channel metadata ``offered_qos_profiles``;
chunked, zstd by default, with a chunk closed and flushed at least every
``flush_period`` seconds so that a killed recorder loses at most that much.
"""

from __future__ import annotations

import io
import json
import os
import struct
import tempfile
import time
import zlib
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError
from mcap.writer import CompressionType, Writer

from refmrac_ros import __version__
from refmrac_ros.errors import ConfigError, OutputError, RefmracError
from refmrac_ros.files import create_file
from refmrac_ros.record.msgdef import full_definition

COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
RUN_METADATA = "refmrac_run"
#: Written when the recorder finishes the file: the time base and each topic's wall-clock span of receipts.
RECORDING_METADATA = "refmrac_recording"


class LogError(RefmracError):
    """A run log that cannot be read as asked."""


class IncompleteLogError(LogError):
    """An MCAP file without its summary (the recorder did not finish it)."""


def recover_hint(path) -> str:
    return f"is incomplete (the recorder was killed before closing it); recover it with: refmrac-recover {path}"


class _HeldInterrupts:
    """SIGINT and SIGTERM held while the writer is half-way through a record (see :func:`hold_interrupts`).

    A KeyboardInterrupt raised inside ``mcap``'s chunk finalisation (the recorder's flush timer, or a
    message being added) left the chunk's data unwritten but its index kept, and the close that followed
    wrote an empty chunk: a log with its messages counted and gone (seen once in the suite).
    """

    depth = 0
    pending: int | None = None

    def __enter__(self) -> None:
        type(self).depth += 1

    def __exit__(self, *exc) -> None:
        cls = type(self)
        cls.depth -= 1
        if cls.depth == 0 and cls.pending is not None and exc[0] is None:
            cls.pending = None
            raise KeyboardInterrupt        # now, with the record complete

    @classmethod
    def handler(cls, signum, frame) -> None:
        if cls.depth:
            cls.pending = signum
            return
        raise KeyboardInterrupt


_HELD = _HeldInterrupts()


def hold_interrupts() -> None:
    """Make SIGINT and SIGTERM wait for the record being written (a recorder process calls this once)."""
    import signal

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, _HeldInterrupts.handler)


class RunWriter:
    """An MCAP writer with per-type schemas and per-topic channels.

    Parameters
    ----------
    path : str or Path
    compression : {"zstd", "lz4", "none"}
    chunk_size : int
        Bytes of messages per chunk before it is closed.
    flush_period : float
        Seconds after which an open chunk is closed and written anyway.
    """

    def __init__(self, path, compression: str = "zstd", chunk_size: int = 1 << 20, flush_period: float = 1.0,
                 replace: bool = False) -> None:
        if compression not in COMPRESSIONS:
            raise ConfigError("compression", f"must be one of {', '.join(COMPRESSIONS)}, got {compression!r:.40}")
        self.path = Path(path)
        self._fh = os.fdopen(create_file(self.path, replace), "wb")
        self._w = Writer(self._fh, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
        self._w.start(profile="ros2", library=f"refmrac_ros {__version__} recorder")
        self._schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self.flush_period = flush_period
        self._last_flush = time.monotonic()
        self.closed = False

    def add_channel(self, topic: str, datatype: str, offered_qos_profiles: str, schema_data: bytes | None = None) -> int:
        """Channel of ``topic``; the schema is the type's full definition (or ``schema_data``)."""
        if topic in self.channels:
            return self.channels[topic]
        with self._writing():
            if datatype not in self._schemas:
                data = schema_data if schema_data is not None else full_definition(datatype).encode("utf-8")
                self._schemas[datatype] = self._w.register_schema(datatype, "ros2msg", data)
            cid = self._w.register_channel(topic, "cdr", self._schemas[datatype],
                                           {"offered_qos_profiles": offered_qos_profiles})
        self.channels[topic] = cid
        self.counts[topic] = 0
        self._seq[cid] = 0
        return cid

    def add(self, topic: str, log_time: int, data: bytes, publish_time: int) -> None:
        cid = self.channels[topic]
        self._seq[cid] += 1
        with self._writing():
            self._w.add_message(cid, log_time=log_time, data=data, publish_time=publish_time,
                                sequence=self._seq[cid])
        self.counts[topic] += 1
        self.maybe_flush()

    def maybe_flush(self) -> None:
        now = time.monotonic()
        if now - self._last_flush >= self.flush_period:
            self._last_flush = now
            with self._writing():
                self._w.flush()

    @contextmanager
    def _writing(self):
        """A failed write (a full disk, say) as an :class:`OutputError` naming the file."""
        try:
            with _HELD:
                yield
        except OSError as exc:
            raise OutputError(f"cannot write ({exc.strerror or exc}); what reached the disk is recoverable "
                              f"with refmrac-recover", field=str(self.path)) from None

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        with self._writing():
            self._w.add_metadata(name, {k: str(v) for k, v in data.items()})

    def close(self) -> None:
        """Write the summary and index, and close the file."""
        if not self.closed:
            self.closed = True
            try:
                with self._writing():
                    self._w.finish()
            finally:
                try:
                    self._fh.close()
                except OSError:
                    pass


# ---------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------

@dataclass
class RunLog:
    """What a run log holds: topics with types and counts, metadata, messages."""

    path: Path
    topics: dict[str, str] = field(default_factory=dict)          # topic -> datatype
    counts: dict[str, int] = field(default_factory=dict)
    qos: dict[str, str] = field(default_factory=dict)             # topic -> offered_qos_profiles
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = True
    #: topic -> (least log time, greatest log time, least publish time, greatest publish time), ns
    spans: dict[str, tuple[int, int, int, int]] = field(default_factory=dict)

    @property
    def time_base(self) -> str:
        """What the log times are: ``"receive"`` (wall clock at receipt) or ``"sim"`` (the run's sim time).

        Logs written before the recorder said so are receive-time logs.
        """
        return self.metadata.get(RUN_METADATA, {}).get("time_base", "receive")

    def wall_span(self, topic: str) -> float:
        """Seconds of wall clock between the first and last receipt of ``topic`` (nan if not known).

        A receive-time log has it in its log times; a sim-time log in its
        ``refmrac_recording`` record (absent from a recovered log).
        """
        if self.time_base == "receive":
            span = self.spans.get(topic)
            return (span[1] - span[0]) / 1e9 if span else float("nan")
        try:
            first, last = json.loads(self.metadata[RECORDING_METADATA]["wall_spans_ns"])[topic]
        except (KeyError, ValueError, TypeError):
            return float("nan")
        return (last - first) / 1e9

    def messages(self, topics=None):
        """``(topic, log_time, publish_time, data)`` of the intact messages, in file order.

        One pass over the file, a chunk in memory at a time. The recorder
        receives and writes on one thread, so for its logs file order is
        log-time order.
        """
        want = set(topics) if topics is not None else None
        channels: dict[int, str] = {}
        for rec in _walk(self.path, Scan()):
            if isinstance(rec, Message):
                topic = channels.get(rec.channel_id)
                if topic is not None and (want is None or topic in want):
                    yield topic, rec.log_time, rec.publish_time, rec.data
            elif isinstance(rec, Channel):
                channels[rec.id] = rec.topic

    def in_time_order(self, topics, publish: bool = False):
        """``(time, topic, data)`` of ``topics`` ordered by log time (or by publish time with ``publish``).

        One pass over the file. Each topic's own messages keep their file
        order; across topics the earliest buffered head goes next, once
        every topic with messages left (the counts are known) has one
        buffered, ties in file order. Memory is bounded by how far one topic
        runs ahead of another in the file: in a sim-mode run, the leader's
        window. A log recorded in time order comes out in file order.
        """
        want = list(dict.fromkeys(topics))
        left = {t: self.counts.get(t, 0) for t in want}
        queues: dict[str, deque] = {t: deque() for t in want}

        def heads():
            while True:
                if not all(queues[t] or left[t] <= 0 for t in want):
                    return
                best = None
                for t in want:
                    q = queues[t]
                    if q and (best is None or q[0][:2] < queues[best][0][:2]):
                        best = t
                if best is None:
                    return
                stamp, _, data = queues[best].popleft()
                yield stamp, best, data

        seq = 0
        for topic, log_time, publish_time, data in self.messages(want):
            left[topic] -= 1
            queues[topic].append((publish_time if publish else log_time, seq, data))
            seq += 1
            yield from heads()
        for t in want:                 # a damaged file held fewer than its counts: the rest as it is
            left[t] = 0
        yield from heads()

    def read(self, topics) -> dict[str, list[tuple[int, int, bytes]]]:
        """``{topic: [(log_time, publish_time, data), ...]}`` for ``topics``, in one pass over the file."""
        out: dict[str, list[tuple[int, int, bytes]]] = {t: [] for t in topics}
        for topic, log_time, publish_time, data in self.messages(out):
            out[topic].append((log_time, publish_time, data))
        return out


MAGIC = b"\x89MCAP0\r\n"
#: No record of a run log comes near this (a 1 MiB chunk, a schema text); more means a damaged length.
MAX_RECORD = 1 << 30


@dataclass
class Scan:
    """What a record-by-record pass over an MCAP file found.

    ``records`` are the schemas, channels and metadata that passed their
    CRCs, in file order, and the messages too when they are kept; ``counts``
    the intact messages per channel id; ``dropped`` the damaged parts as
    ``(offset, bytes, reason)``; ``end`` the reason the pass stopped
    (``"footer"`` for a finished file).
    """

    records: list = field(default_factory=list)
    counts: dict[int, int] = field(default_factory=dict)
    dropped: list[tuple[int, int, str]] = field(default_factory=list)
    end: str = ""
    summary: bool = False      # the writer reached its summary section (DataEnd)
    #: channel id -> [least log time, greatest log time, least publish time, greatest publish time]
    spans: dict[int, list[int]] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        """Finished by its writer (summary and footer) and intact."""
        return self.end == "footer" and self.summary and not self.dropped


def _parse(opcode: int, body: bytes):
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.SCHEMA:
        return Schema.read(stream)
    if opcode == Opcode.CHANNEL:
        return Channel.read(stream)
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    if opcode == Opcode.METADATA:
        return Metadata.read(stream)
    if opcode == Opcode.CHUNK:
        return Chunk.read(stream)
    return None


_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")     # channel id, sequence, log time, publish time


def _chunk_records(chunk: Chunk) -> list:
    """The records of ``chunk``, its CRC checked: what ``mcap``'s ``breakup_chunk`` gives, about 10x faster.

    Messages are cut straight out of the decompressed bytes with one
    ``struct`` call each instead of a stream read per field.
    """
    if chunk.compression == "zstd":
        import zstandard

        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise ValueError(f"unknown chunk compression {chunk.compression!r:.20}")
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise CRCValidationError(expected=chunk.uncompressed_crc, actual=zlib.crc32(data), record=chunk)
    out: list = []
    pos, n = 0, len(data)
    while pos < n:
        opcode, length = _RECORD_HEAD.unpack_from(data, pos)
        pos += 9
        if pos + length > n:
            raise ValueError("a record runs past the end of its chunk")
        if opcode == Opcode.MESSAGE:
            cid, seq, log_time, pub_time = _MESSAGE_HEAD.unpack_from(data, pos)
            out.append(Message(channel_id=cid, sequence=seq, log_time=log_time, publish_time=pub_time,
                               data=data[pos + 22:pos + length]))
        elif opcode in (Opcode.CHANNEL, Opcode.SCHEMA):
            out.append(_parse(opcode, data[pos:pos + length]))
        pos += length
    return out


def _walk(path, out: Scan):
    """Yield the intact records of ``path`` in file order (chunks broken up), noting in ``out`` what was found.

    Never raises for damage: see :func:`scan`.
    """
    with open(path, "rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            out.end = "no MCAP magic"
            return
        size = os.fstat(f.fileno()).st_size
        while True:
            offset = f.tell()
            head = f.read(9)
            if len(head) < 9:
                out.end = "truncated" if head or offset < size else "end of file without footer"
                return
            opcode, length = head[0], int.from_bytes(head[1:], "little")
            if length > MAX_RECORD or offset + 9 + length > size:
                out.end = "truncated"
                return
            if opcode in (Opcode.MESSAGE_INDEX, Opcode.CHUNK_INDEX, Opcode.STATISTICS, Opcode.SUMMARY_OFFSET,
                          Opcode.METADATA_INDEX, Opcode.ATTACHMENT_INDEX):
                f.seek(length, os.SEEK_CUR)      # indexes: nothing a reader here needs
                continue
            body = f.read(length)
            if opcode == Opcode.FOOTER:
                out.end = "footer"
                return
            if opcode == Opcode.DATA_END:
                out.summary = True
                continue
            try:
                rec = _parse(opcode, body)
                recs = _chunk_records(rec) if isinstance(rec, Chunk) else (rec,) if rec is not None else ()
            except CRCValidationError:
                out.dropped.append((offset, 9 + length, "CRC mismatch"))
                continue
            except Exception as exc:  # noqa: BLE001 - a damaged record raises whatever its parser meets
                out.dropped.append((offset, 9 + length, f"unreadable ({type(exc).__name__})"))
                continue
            for r in recs:
                if isinstance(r, Message):
                    cid = r.channel_id
                    out.counts[cid] = out.counts.get(cid, 0) + 1
                    span = out.spans.get(cid)
                    if span is None:
                        out.spans[cid] = [r.log_time, r.log_time, r.publish_time, r.publish_time]
                    else:
                        if r.log_time < span[0]:
                            span[0] = r.log_time
                        elif r.log_time > span[1]:
                            span[1] = r.log_time
                        if r.publish_time < span[2]:
                            span[2] = r.publish_time
                        elif r.publish_time > span[3]:
                            span[3] = r.publish_time
                yield r


def scan(path, keep_messages: bool = True) -> Scan:
    """Walk ``path`` record by record, checking every chunk's CRC; never raises for damage.

    Without ``keep_messages`` the messages are only counted (reading a long
    log's summary then takes no memory per message).

    A chunk whose CRC does not match (or that does not parse) is dropped and
    the walk goes on with the next record; a record whose length runs past
    the end of the file (a killed writer) ends the walk.
    """
    out = Scan()
    for rec in _walk(path, out):
        if keep_messages or not isinstance(rec, Message):
            out.records.append(rec)
    return out


def _damage(path, sc: Scan) -> str:
    """One line on what is wrong with a damaged log, or "" if nothing is."""
    if sc.end == "no MCAP magic":
        return "not an MCAP file (it does not start with the MCAP magic)"
    if sc.dropped:
        off, n, why = sc.dropped[0]
        more = f" and {len(sc.dropped) - 1} more" if len(sc.dropped) > 1 else ""
        return f"corrupt: {why} in the record at byte {off} ({n} bytes){more}; " \
               f"refmrac-recover {path} salvages every intact chunk"
    return ""


def _from_scan(log: RunLog, sc: Scan) -> None:
    """Topics, types, QoS, counts and metadata of ``log`` from what ``sc`` found."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}      # a channel record is repeated in the summary section
    for rec in sc.records:
        if isinstance(rec, Schema):
            schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            channels[rec.id] = rec
        elif isinstance(rec, Metadata):
            log.metadata[rec.name] = dict(rec.metadata)
    for cid, ch in channels.items():
        log.topics[ch.topic] = schemas[ch.schema_id].name if ch.schema_id in schemas else ""
        log.counts[ch.topic] = log.counts.get(ch.topic, 0) + sc.counts.get(cid, 0)
        log.qos[ch.topic] = ch.metadata.get("offered_qos_profiles", "")
        if cid in sc.spans:
            log.spans[ch.topic] = tuple(sc.spans[cid])  # type: ignore[assignment]
    log.complete = sc.complete


def open_log(path, allow_incomplete: bool = False) -> RunLog:
    """Read a run log's summary, checking every chunk's CRC.

    A file that is not MCAP, or has a corrupt chunk, raises :class:`LogError`
    naming the offset; one without its summary (a killed recorder) raises
    :class:`IncompleteLogError` unless ``allow_incomplete``, in which case the
    intact records are counted and ``complete`` is False.
    """
    path = Path(path)
    if not path.is_file():
        raise LogError("no such file" if not path.exists() else "not a regular file", field=str(path))
    sc = scan(path, keep_messages=False)
    damage = _damage(path, sc)
    if damage and not (allow_incomplete and sc.end != "no MCAP magic"):
        raise LogError(damage, field=str(path))
    if not sc.complete and not allow_incomplete:
        raise IncompleteLogError(recover_hint(path), field=str(path))
    log = RunLog(path)
    _from_scan(log, sc)        # the counts of the scan itself: what the file really holds
    return log


def require_run_log(log: RunLog) -> RunLog:
    """``log`` if refmrac_ros wrote it (its run metadata is there), else :class:`LogError`."""
    if RUN_METADATA not in log.metadata:
        topics = ", ".join(sorted(log.topics)[:4]) or "no topics"
        raise LogError(f"not a refmrac log: no '{RUN_METADATA}' metadata ({topics})", field=str(log.path))
    return log


def recover(src, dst) -> tuple[RunLog, Scan]:
    """Rewrite a truncated or damaged log as a complete one with every intact record.

    ``dst`` is written to a temporary file next to it and renamed into place
    at the end, so that a failure leaves no half-written file; ``dst`` may
    not be ``src`` (by path, hard link or symlink). Returns the source as
    read and what the scan dropped.
    """
    src, dst = Path(src), Path(dst)
    if not src.is_file():
        raise LogError("no such file" if not src.exists() else "not a regular file", field=str(src))
    if dst.exists() or dst.is_symlink():
        same = dst.resolve() == src.resolve() or (dst.exists() and os.path.samefile(src, dst))
        if same:
            raise ConfigError("--output", f"{dst} is the input log; write the recovered log to another file")
        raise ConfigError("--output", f"{dst} exists; give a new file name")
    sc = scan(src)
    if sc.end == "no MCAP magic":
        raise LogError(_damage(src, sc), field=str(src))
    log = RunLog(src)
    _from_scan(log, sc)
    fd, tmp = tempfile.mkstemp(dir=dst.parent, prefix=f".{dst.name}.", suffix=".part")
    os.close(fd)
    try:
        w = RunWriter(tmp, replace=True)
        try:
            chans: dict[int, Channel] = {}
            schemas: dict[int, Schema] = {}
            for rec in sc.records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel) and rec.schema_id in schemas:
                    chans[rec.id] = rec
                    w.add_channel(rec.topic, schemas[rec.schema_id].name,
                                  rec.metadata.get("offered_qos_profiles", ""), schemas[rec.schema_id].data)
                elif isinstance(rec, Message) and rec.channel_id in chans:
                    w.add(chans[rec.channel_id].topic, rec.log_time, rec.data, rec.publish_time)
                elif isinstance(rec, Metadata):
                    w.add_metadata(rec.name, rec.metadata)
        finally:
            w.close()
        os.replace(tmp, dst)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return log, sc
