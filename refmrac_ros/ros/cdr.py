"""Fast CDR encoding and decoding of ``sensor_msgs/msg/JointState`` samples.

On the per-sample path the nodes publish and take serialized messages
(``publish(bytes)``, ``raw=True`` subscriptions) and use these routines
instead of rclpy's conversion to and from Python message objects, which
costs several times more.  The bytes are standard little-endian CDR, the
same as rclpy produces (checked by the tests), so any ROS 2 tool reads them.
"""

from __future__ import annotations

import struct

from refmrac_ros.errors import RefmracError

_ENCAP = b"\x00\x01\x00\x00"   # CDR, little endian
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


class CdrError(RefmracError, ValueError):
    """A serialized message that is not a well-formed JointState."""


def _pad(off: int, n: int) -> int:
    return (-off) % n


def _string(s: str, off: int, checks: list) -> tuple[bytes, int]:
    raw = s.encode("utf-8") + b"\x00"
    out = _U32.pack(len(raw)) + raw
    checks.append((off, out))
    off += len(out)
    pad = _pad(off, 4)
    return out + b"\x00" * pad, off + pad


class ForeignSampleError(CdrError):
    """A well-formed sample of another run (its ``header.frame_id`` is not this run's id)."""


class JointStateCodec:
    """Encoder/decoder for JointStates with fixed channel names and the run's id in ``frame_id``.

    Parameters
    ----------
    names : list of str
        The channel names (``name`` field); ``position`` has one value per name,
        ``velocity`` and ``effort`` are empty.
    run_id : str
        Written into ``header.frame_id``; a decoded sample with another id is
        :class:`ForeignSampleError` (another run's sample, never used).
    also : list of list of str
        Other full name lists a decoded message may carry (its first
        ``len(names)`` channels must then be ``names``): e.g. the follower's
        signals with the state ``x.*`` when only ``y`` is needed. Any other
        list is rejected, a longer one with the right first names too.
    """

    def __init__(self, names: list[str], run_id: str = "", also: list[list[str]] | None = None) -> None:
        self.names = list(names)
        self.run_id = run_id
        self.size = len(names)
        self.accepted = [self.names] + [list(a) for a in (also or []) if list(a[:self.size]) == self.names]
        off = 8  # payload offset after the stamp
        mid = b""
        checks: list[tuple[int, bytes]] = []   # meaningful byte runs (padding may hold anything)
        part, off = _string(run_id, off, checks)  # frame_id
        mid += part
        checks.append((off, _U32.pack(len(names))))
        mid += _U32.pack(len(names))
        off += 4
        for nm in names:
            part, off = _string(nm, off, checks)
            mid += part
        checks.append((off, _U32.pack(self.size)))
        mid += _U32.pack(self.size)
        off += 4
        pad = _pad(off, 8) if self.size else 0
        mid += b"\x00" * pad
        off += pad + 8 * self.size
        self._mid = mid
        self._values = struct.Struct(f"<{self.size}d")
        tail_pad = _pad(off, 4)
        self._tail = b"\x00" * tail_pad + _U32.pack(0) + _U32.pack(0)  # velocity[], effort[]
        self._head_len = 4 + 8 + len(mid)
        self._len = self._head_len + 8 * self.size + len(self._tail)
        self._checks = [(4 + o, 4 + o + len(b), b) for o, b in checks]
        self._frame = checks[0][1]         # length-prefixed frame_id, at byte 12

    def encode(self, t_ns: int, values) -> bytes:
        """Serialized JointState stamped ``t_ns`` (ns) with ``position = values``."""
        sec, nsec = divmod(int(t_ns), 1_000_000_000)
        return _ENCAP + _STAMP.pack(sec, nsec) + self._mid + self._values.pack(*values) + self._tail

    def decode(self, data: bytes) -> tuple[int, tuple]:
        """``(stamp_ns, position)`` of a serialized JointState of this run with these channel names.

        Raises :class:`ForeignSampleError` for another run's sample and
        :class:`CdrError` when the bytes are not such a message (another name
        list, other sizes, truncated, not CDR little endian).
        """
        if len(data) == self._len and all(data[a:b] == c for a, b, c in self._checks):
            sec, nsec = _STAMP.unpack_from(data, 4)
            return sec * 1_000_000_000 + nsec, self._values.unpack_from(data, self._head_len)
        if data[12:12 + len(self._frame)] != self._frame:
            # Another run's sample (a replayed log, say): told apart on its frame_id alone, cheaply.
            _, frame_id, _, _ = decode_joint_state_full(data[:12 + 4 + 1024], names=False)
            if frame_id != self.run_id:
                raise ForeignSampleError(f"a sample of another run (frame_id {frame_id[:40]!r})")
        stamp, frame_id, names, pos = decode_joint_state_full(data)
        if names not in self.accepted:
            raise CdrError(f"expected channels {self.names}, got {names[:8]}"[:200])
        if len(pos) != len(names):
            raise CdrError(f"{len(names)} channel names but {len(pos)} values")
        if frame_id != self.run_id:
            raise ForeignSampleError(f"a sample of another run (frame_id {frame_id[:40]!r})")
        return stamp, tuple(pos[:self.size])


def leading_time_ns(data: bytes) -> int | None:
    """The ``builtin_interfaces/Time`` a serialized message starts with (a Header's stamp, a Clock's time),
    in ns; None if the message is too short to hold one.
    """
    if len(data) < 4 + _STAMP.size:
        return None
    sec, nsec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


def decode_joint_state(data: bytes) -> tuple[int, list[str], list[float]]:
    """General decoder: ``(stamp_ns, names, positions)`` of any serialized JointState."""
    stamp, _, names, pos = decode_joint_state_full(data)
    return stamp, names, pos


def decode_joint_state_full(data: bytes, names: bool = True) -> tuple[int, str, list[str], list[float]]:
    """``(stamp_ns, frame_id, names, positions)`` of any serialized JointState (only the header if not ``names``)."""
    try:
        if data[:2] != b"\x00\x01":
            raise CdrError("not little-endian CDR")
        p = data[4:]
        sec, nsec = _STAMP.unpack_from(p, 0)
        off = 8
        (n,) = _U32.unpack_from(p, off)
        if n > 1024:
            raise CdrError("frame_id too long")
        frame_id = p[off + 4:off + 4 + n - 1].decode("utf-8") if n else ""
        if not names:
            return sec * 1_000_000_000 + nsec, frame_id, [], []
        off += 4 + n
        off += _pad(off, 4)
        (count,) = _U32.unpack_from(p, off)
        off += 4
        if count > 10_000:
            raise CdrError("too many names")
        names = []
        for _ in range(count):
            (n,) = _U32.unpack_from(p, off)
            off += 4
            names.append(p[off:off + n - 1].decode("utf-8"))
            off += n
            off += _pad(off, 4)
        (npos,) = _U32.unpack_from(p, off)
        off += 4
        if npos > 10_000:
            raise CdrError("too many values")
        if npos:
            off += _pad(off, 8)
        pos = list(struct.unpack_from(f"<{npos}d", p, off))
        return sec * 1_000_000_000 + nsec, frame_id, names, pos
    except (struct.error, UnicodeDecodeError) as exc:
        raise CdrError(f"malformed JointState ({exc})") from None
