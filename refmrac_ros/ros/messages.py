"""JointState samples: one reusable message per topic, stamped per sample."""

from __future__ import annotations

from array import array

from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState

NS_PER_S = 1_000_000_000


def period_ns(rate: float) -> int:
    return int(round(NS_PER_S / rate))


def set_stamp(stamp: Time, ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(int(ns), NS_PER_S)


def stamp_ns(stamp: Time) -> int:
    return stamp.sec * NS_PER_S + stamp.nanosec


class Sample:
    """A reusable ``JointState`` with fixed channel names.

    Parameters
    ----------
    names : list of str
        Channel names, e.g. ``["y_m"]`` or ``["x_m.0", ...]``.
    """

    def __init__(self, names: list[str]) -> None:
        self.msg = JointState()
        self.msg.name = list(names)
        self.size = len(names)

    def fill(self, t_ns: int, values) -> JointState:
        set_stamp(self.msg.header.stamp, t_ns)
        self.msg.position = array("d", values)
        return self.msg
