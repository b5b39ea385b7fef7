"""Stamps: nanoseconds to and from ``builtin_interfaces/Time``."""

from __future__ import annotations

from builtin_interfaces.msg import Time

NS_PER_S = 1_000_000_000


def period_ns(rate: float) -> int:
    return int(round(NS_PER_S / rate))


def set_stamp(stamp: Time, ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(int(ns), NS_PER_S)


def stamp_ns(stamp: Time) -> int:
    return stamp.sec * NS_PER_S + stamp.nanosec
