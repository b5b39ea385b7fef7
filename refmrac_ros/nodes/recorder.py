"""Recorder node: every topic of the run to one MCAP file, as rosbag2 writes it.

Topics are discovered every ``discovery_period`` seconds (or taken from
``topics``) and subscribed raw, with the QoS their publishers offer, so the
bytes are stored exactly as sent.  Log time is the receive time
(``time_base: receive``) or, in a sim-mode run (``time_base: sim``), the
run's sim time at receipt: the slowest of ``clock_topics``, as rosbag2 logs
with the node's clock under ``use_sim_time``.  Publish time is the header
stamp (for types that start with a ``std_msgs/Header``), else the send time
(in sim time: the tick itself for a clock topic, the log time for others).
The metadata record ``refmrac_run`` names the time base; the wall-clock span
of each topic's receipts goes into ``refmrac_recording`` when the file is
finished (a sim-time log's real-time factor comes from it).  The file is finished (summary and index) on SIGINT,
SIGTERM and at the end of the run; a chunk is closed and flushed at least
every ``flush_period`` seconds, so after SIGKILL all but about the last
second can be recovered with ``refmrac-recover``.
"""

from __future__ import annotations

import json
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from refmrac_ros.errors import ConfigError, OutputError
from refmrac_ros.jsontext import json_text
from refmrac_ros.record.mcapio import (
    COMPRESSIONS,
    RECORDING_METADATA,
    RUN_METADATA,
    LogError,
    RunWriter,
    hold_interrupts,
)
from refmrac_ros.record.msgdef import MsgDefError, full_definition
from refmrac_ros.record.qos import offered_qos_yaml
from refmrac_ros.record.settings import recorder_settings
from refmrac_ros.ros.cdr import leading_time_ns
from refmrac_ros.ros.messages import set_stamp
from refmrac_ros.ros.node import declare_params, run_node
from refmrac_ros.ros.topics import DIAGNOSTICS_TOPIC, SAMPLE_DEPTH
from refmrac_ros.validators import run_id_of

#: Topics never recorded unless listed explicitly (graph chatter, and the split run's pings and heartbeats).
DEFAULT_EXCLUDE = ("/parameter_events", "/rosout", "/refmrac/ping")


def get_message(datatype: str):
    """The Python class of ``pkg/msg/Type``."""
    import importlib

    parts = datatype.split("/") if isinstance(datatype, str) else []
    if len(parts) != 3 or not all(p.isidentifier() for p in parts):
        raise ValueError(f"{str(datatype)[:80]!r} is not a ROS message type (pkg/msg/Type)")
    pkg, kind, name = parts
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class RecorderNode(Node):
    """Records the run's topics into ``output`` (an ``.mcap`` file)."""

    PARAMS = {
        "output": (str, "path of the MCAP file to write"),
        "topics": ([""], "topics to record; empty: every topic discovered"),
        "exclude_topics": (list(DEFAULT_EXCLUDE), "topics never recorded"),
        "compression": ("zstd", "chunk compression: zstd | lz4 | none"),
        "chunk_size": (1 << 20, "bytes of messages per chunk"),
        "flush_period": (1.0, "seconds after which an open chunk is written anyway (bounds loss on SIGKILL)"),
        "discovery_period": (0.1, "seconds between topic discoveries"),
        "metadata": ("{}", "JSON object stored as the MCAP metadata record 'refmrac_run'"),
        "run_id": ("", "the run's id, in the recorder's status (refmrac-run sets it; it records every run's samples)"),
        "time_base": ("receive", "log time: receive (wall clock at receipt) | sim (the run's sim time at receipt)"),
        "clock_topics": (["/clock"], "time_base sim: the run's clock topics; sim time is the slowest of them"),
    }

    @classmethod
    def parameter_table(cls) -> dict:
        """Every parameter the recorder declares (``--help`` prints it)."""
        return cls.PARAMS

    def __init__(self) -> None:
        super().__init__("recorder")
        p = declare_params(self, self.PARAMS)
        st = recorder_settings(p, COMPRESSIONS)
        self.run_id = run_id_of(p)
        self.failure = ""          # why the recorder stopped writing (a full disk), if it did
        out, comp, chunk, flush, disc, meta = (st.output, st.compression, st.chunk_size, st.flush_period,
                                               st.discovery_period, st.metadata)
        self.only = [t for t in (p["topics"] or []) if t]
        self.exclude = set(p["exclude_topics"] or []) - set(self.only)
        try:
            self.writer = RunWriter(out, comp, chunk, flush)
        except (OSError, LogError) as exc:
            raise ConfigError("output", f"cannot write {out} ({exc})") from None
        hold_interrupts()      # a stop never lands half-way through a chunk
        self.sim = st.time_base == "sim"
        self.clock_topics = set(st.clock_topics) if self.sim else set()
        self.ticks: dict[str, int] = dict.fromkeys(self.clock_topics, 0)    # newest tick per clock topic, ns
        self.sim_now = 0                   # the run's sim time: the slowest clock topic's newest tick
        self._tick_subs: set[str] = set()  # clock topics followed but not recorded
        self.wall_spans: dict[str, list[int]] = {}    # topic -> [first, last] wall receive time, ns
        meta.setdefault("recorder_start_time_ns", str(time.time_ns()))
        meta["time_base"] = st.time_base
        self.writer.add_metadata(RUN_METADATA, {k: v if isinstance(v, str) else json_text(v, indent=None) for k, v in meta.items()})
        self.header_types: dict[str, bool] = {}
        self.skipped: set[str] = set()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.create_timer(disc, self.discover, clock=self._steady)
        self.create_timer(min(flush, 0.5), lambda: self._write(self.writer.maybe_flush), clock=self._steady)
        # Often enough that the orchestrator, waiting at the end for every sample to be logged, waits little.
        self.create_timer(0.25, self.publish_status, clock=self._steady)
        self.discover()

    # -- discovery ------------------------------------------------------------------
    def discover(self) -> None:
        before = len(self.writer.channels)
        self._discover()
        if len(self.writer.channels) != before:
            self.publish_status()  # the orchestrator waits for the recorder's subscriptions

    def _discover(self) -> None:
        if self.failure:
            return         # nothing more is written, so no new topic is followed
        for topic, types in self.get_topic_names_and_types():
            if topic in self.writer.channels or topic in self.skipped:
                continue
            if topic in self.exclude or (self.only and topic not in self.only):
                if topic in self.clock_topics and topic not in self._tick_subs:
                    # Not recorded, but the log's sim time still comes from it.
                    self._tick_subs.add(topic)
                    self.create_subscription(get_message(types[0]), topic,
                                             lambda data, t=topic: self.on_tick(t, data), 100, raw=True)
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: wait for a publisher to learn its QoS
            datatype = types[0]
            try:
                full_definition(datatype)
                msg_type = get_message(datatype)
            except (MsgDefError, AttributeError, ModuleNotFoundError, ValueError) as exc:
                self.skipped.add(topic)
                self.get_logger().warn(f"not recording {topic}: no definition of {datatype} ({exc})")
                continue
            offered = [i.qos_profile for i in infos]
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=max([SAMPLE_DEPTH] + [q.depth for q in offered]),
                reliability=(ReliabilityPolicy.RELIABLE if all(q.reliability == ReliabilityPolicy.RELIABLE
                                                               for q in offered) else ReliabilityPolicy.BEST_EFFORT),
                durability=(DurabilityPolicy.TRANSIENT_LOCAL if all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                                                    for q in offered) else DurabilityPolicy.VOLATILE),
            )
            if not self._write(self.writer.add_channel, topic, datatype, offered_qos_yaml(offered)):
                return
            self.header_types[topic] = self._starts_with_header(datatype)
            self.create_subscription(msg_type, topic, lambda data, info, t=topic: self.on_message(t, data, info),
                                     qos, raw=True,
                                     event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))

    @staticmethod
    def _starts_with_header(datatype: str) -> bool:
        for line in full_definition(datatype).splitlines():
            line = line.split("#", 1)[0].strip()
            if line:
                return line.split()[0] in ("std_msgs/Header", "Header")
        return False

    # -- recording ----------------------------------------------------------------------
    def on_message(self, topic: str, data: bytes, info) -> None:
        wall = time.time_ns()
        span = self.wall_spans.get(topic)
        if span is None:
            self.wall_spans[topic] = [wall, wall]
        else:
            span[1] = wall
        stamp = leading_time_ns(data)       # a Header's stamp, or a rosgraph_msgs/Clock's time
        stamped = self.header_types[topic] and stamp is not None
        if self.sim:
            if topic in self.clock_topics and stamp is not None:
                self._tick(topic, stamp)
            log_time = self.sim_now
            publish_time = stamp if stamp is not None and (stamped or topic in self.clock_topics) else log_time
        else:
            log_time = wall
            publish_time = stamp if stamped else (
                int(info.get("source_timestamp", wall)) if isinstance(info, dict) else wall)
        self._write(self.writer.add, topic, log_time, data, max(publish_time, 0))

    def _write(self, write, *args) -> bool:
        """``write(*args)`` to the log, unless writing has stopped; False when it has or does now.

        Every write goes through here (a message, a new channel, the flush timer's chunk): a full disk stops
        the writing and is said in the status (the run's console shows it, since this node's own log may be on
        the same disk), and the file stays as it is, recoverable.  Raised from a timer instead, it would end
        the node with a traceback nobody sees.
        """
        if self.failure:
            return False
        try:
            write(*args)
        except OutputError as exc:
            self.failure = str(exc)
            self.publish_status()
            return False
        return True

    def on_tick(self, topic: str, data: bytes) -> None:
        """A tick of a clock topic that is followed but not recorded."""
        tick = leading_time_ns(data)
        if tick is not None:
            self._tick(topic, tick)

    def _tick(self, topic: str, tick: int) -> None:
        """A clock topic's tick moves sim time: the slowest clock topic's newest tick."""
        if tick > self.ticks[topic]:
            self.ticks[topic] = tick
            self.sim_now = min(self.ticks.values())

    def publish_status(self) -> None:
        st = DiagnosticStatus()
        st.name = "refmrac/recorder"
        st.hardware_id = self.get_fully_qualified_name()
        st.level = DiagnosticStatus.ERROR if self.failure else DiagnosticStatus.OK
        st.message = self.failure or f"recording {len(self.writer.channels)} topics to {self.writer.path}"
        st.values = [KeyValue(key="run_id", value=self.run_id), KeyValue(key="ready", value="True"),
                     KeyValue(key="output", value=str(self.writer.path)),
                     KeyValue(key="counts", value=json_text(self.writer.counts, indent=None)),
                     KeyValue(key="failure", value=self.failure)]
        arr = DiagnosticArray()
        if self.sim:      # every stamp of a sim-mode log is sim time, so that it replays by its stamps
            set_stamp(arr.header.stamp, self.sim_now)
        else:
            arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [st]
        self._diag.publish(arr)

    def close_outputs(self) -> None:
        """Write the log's metadata and close it (once; :func:`refmrac_ros.ros.node.teardown` calls it first)."""
        try:
            if not self.writer.closed and not self.failure:
                self.writer.add_metadata(RECORDING_METADATA, {
                    "time_base": "sim" if self.sim else "receive",
                    "wall_spans_ns": json.dumps(self.wall_spans, separators=(",", ":"))})
            self.writer.close()
        except OutputError:
            pass               # already reported; the file stays recoverable

    def destroy_node(self) -> None:
        self.close_outputs()
        super().destroy_node()


def main(args=None) -> int:
    return run_node("refmrac-recorder", RecorderNode, args)


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()
