"""Writing and reading run logs in MCAP, the way rosbag2 does.

Profile ``ros2``; one ``ros2msg`` schema per type with the full definition
text; message encoding ``cdr``; channel metadata ``offered_qos_profiles``;
chunked, zstd by default, with a chunk closed and flushed at least every
``flush_period`` seconds so that a killed recorder loses at most that much.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from refmrac_ros import __version__
from refmrac_ros.errors import ConfigError, RefmracError
from refmrac_ros.record.msgdef import full_definition

COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
RUN_METADATA = "refmrac_run"


class LogError(RefmracError):
    """A run log that cannot be read as asked."""


class IncompleteLogError(LogError):
    """An MCAP file without its summary (the recorder did not finish it)."""


def recover_hint(path) -> str:
    return f"{path} is incomplete (the recorder was killed before closing it); recover it with: refmrac-recover {path}"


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

    def __init__(self, path, compression: str = "zstd", chunk_size: int = 1 << 20, flush_period: float = 1.0) -> None:
        if compression not in COMPRESSIONS:
            raise ConfigError("compression", f"must be one of {', '.join(COMPRESSIONS)}, got {compression!r:.40}")
        self.path = Path(path)
        self._fh = open(self.path, "wb")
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
        self._w.add_message(cid, log_time=log_time, data=data, publish_time=publish_time, sequence=self._seq[cid])
        self.counts[topic] += 1
        self.maybe_flush()

    def maybe_flush(self) -> None:
        now = time.monotonic()
        if now - self._last_flush >= self.flush_period:
            self._last_flush = now
            self._w.flush()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._w.add_metadata(name, {k: str(v) for k, v in data.items()})

    def close(self) -> None:
        """Write the summary and index, and close the file."""
        if not self.closed:
            self.closed = True
            self._w.finish()
            self._fh.close()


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

    def messages(self, topics=None):
        """``(topic, log_time, publish_time, data)`` in log-time order."""
        want = set(topics) if topics is not None else None
        with open(self.path, "rb") as f:
            if self.complete:
                reader = make_reader(f)
                for _, channel, msg in reader.iter_messages(topics=list(want) if want else None, log_time_order=True):
                    yield channel.topic, msg.log_time, msg.publish_time, msg.data
            else:
                for topic, msg in _stream_messages(f):
                    if want is None or topic in want:
                        yield topic, msg.log_time, msg.publish_time, msg.data


def _stream_records(f):
    """Records of a possibly truncated MCAP file, up to the first damaged one."""
    try:
        yield from StreamReader(f, skip_magic=False, emit_chunks=False).records
    except Exception:  # noqa: BLE001 - the truncated tail raises whatever the parser meets
        return


def _stream_messages(f):
    channels: dict[int, Channel] = {}
    for rec in _stream_records(f):
        if isinstance(rec, Channel):
            channels[rec.id] = rec
        elif isinstance(rec, Message) and rec.channel_id in channels:
            yield channels[rec.channel_id].topic, rec


def open_log(path, allow_incomplete: bool = False) -> RunLog:
    """Read a run log's summary; an incomplete file raises unless ``allow_incomplete``."""
    path = Path(path)
    if not path.is_file():
        raise LogError("no such file", field=str(path))
    log = RunLog(path)
    with open(path, "rb") as f:
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
        except Exception:  # noqa: BLE001 - any damage means no usable summary
            summary = None
        if summary is not None and summary.statistics is not None:
            for cid, ch in summary.channels.items():
                log.topics[ch.topic] = summary.schemas[ch.schema_id].name
                log.counts[ch.topic] = summary.statistics.channel_message_counts.get(cid, 0)
                log.qos[ch.topic] = ch.metadata.get("offered_qos_profiles", "")
            for m in reader.iter_metadata():
                log.metadata[m.name] = dict(m.metadata)
            return log
    if not allow_incomplete:
        raise IncompleteLogError(recover_hint(path))
    log.complete = False
    schemas: dict[int, Schema] = {}
    chans: dict[int, Channel] = {}
    with open(path, "rb") as f:
        for rec in _stream_records(f):
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                chans[rec.id] = rec
                log.topics[rec.topic] = schemas[rec.schema_id].name if rec.schema_id in schemas else ""
                log.counts.setdefault(rec.topic, 0)
                log.qos[rec.topic] = rec.metadata.get("offered_qos_profiles", "")
            elif isinstance(rec, Message) and rec.channel_id in chans:
                log.counts[chans[rec.channel_id].topic] += 1
            elif isinstance(rec, Metadata):
                log.metadata[rec.name] = dict(rec.metadata)
    return log


def recover(src, dst) -> RunLog:
    """Rewrite a truncated log as a complete one with every message that survived."""
    log = open_log(src, allow_incomplete=True)
    w = RunWriter(dst)
    try:
        with open(src, "rb") as f:
            chans: dict[int, Channel] = {}
            schemas: dict[int, Schema] = {}
            for rec in _stream_records(f):
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    chans[rec.id] = rec
                    datatype = schemas[rec.schema_id].name
                    w.add_channel(rec.topic, datatype, rec.metadata.get("offered_qos_profiles", ""),
                                  schemas[rec.schema_id].data)
                elif isinstance(rec, Message) and rec.channel_id in chans:
                    w.add(chans[rec.channel_id].topic, rec.log_time, rec.data, rec.publish_time)
                elif isinstance(rec, Metadata):
                    w.add_metadata(rec.name, rec.metadata)
    finally:
        w.close()
    return log
