"""The fast JointState codec produces exactly rclpy's CDR bytes."""

from array import array

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from refmrac_ros.ros.cdr import CdrError, JointStateCodec, decode_joint_state

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)


def _data_bytes(names: list[str], n_pos: int, frame_id: str = "") -> tuple[list[int], int]:
    """Offsets of the non-padding bytes of a serialised JointState (XCDR1, little endian), and its length.

    Alignment is relative to the end of the 4-byte encapsulation header; the header itself is data.
    """
    out = list(range(4))
    pos = 0

    def put(size: int, align: int) -> None:
        nonlocal pos
        pos += -pos % align           # padding: not data
        out.extend(range(4 + pos, 4 + pos + size))
        pos += size

    def string(text: str) -> None:
        put(4, 4)
        put(len(text.encode()) + 1, 1)

    put(4, 4)                         # header.stamp.sec
    put(4, 4)                         # header.stamp.nanosec
    string(frame_id)
    put(4, 4)                         # name: count
    for nm in names:
        string(nm)
    put(4, 4)                         # position: count
    for _ in range(n_pos):
        put(8, 8)
    put(4, 4)                         # velocity: count (0)
    put(4, 4)                         # effort: count (0)
    return out, 4 + pos


@pytest.mark.parametrize("names", [["u"], ["y_m", "u_m", "x_m.0", "x_m.1", "x_m.2", "x_m.3"], ["y", "x.0", "xyz"], []])
@pytest.mark.parametrize("t_ns", [0, 10_000_000, 1_734_000_123_456_789])
def test_encode_matches_rclpy(names, t_ns):
    vals = [0.1 * (i + 1) - 3.7 for i in range(len(names))]
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    msg.name = names
    msg.position = array("d", vals)
    codec = JointStateCodec(names)
    ours, theirs = codec.encode(t_ns, vals), serialize_message(msg)
    # Padding bytes are unspecified in CDR (rclpy leaves whatever was in memory), so compare every
    # byte that is not padding, padding located here from the message layout, not from the codec.
    data, size = _data_bytes(names, len(vals))
    assert len(ours) == size <= len(theirs)
    assert [ours[i] for i in data] == [theirs[i] for i in data]
    assert codec.decode(theirs) == (t_ns, tuple(vals))
    assert decode_joint_state(ours) == (t_ns, names, vals)
    back = deserialize_message(codec.encode(t_ns, vals), JointState)
    assert list(back.name) == names and list(back.position) == vals


def test_decode_other_layouts_and_reject_mismatch():
    msg = JointState()
    msg.header.frame_id = "base"
    msg.name = ["y"]
    msg.position = array("d", [2.5])
    msg.velocity = array("d", [1.0])
    data = serialize_message(msg)
    assert JointStateCodec(["y"], "base").decode(data) == (0, (2.5,))   # frame_id carries the run id
    assert decode_joint_state(data) == (0, ["y"], [2.5])
    with pytest.raises(CdrError, match="another run"):
        JointStateCodec(["y"]).decode(data)
    with pytest.raises(CdrError):
        JointStateCodec(["y_m"], "base").decode(data)
    with pytest.raises(CdrError):
        JointStateCodec(["y"], "base").decode(data[:20])
    msg.position = array("d", [1.0, 2.0])
    with pytest.raises(CdrError):
        JointStateCodec(["y"], "base").decode(serialize_message(msg))


def test_extra_trailing_channels_only_in_a_declared_layout():
    codec = JointStateCodec(["y", "x.0", "x.1"])
    assert JointStateCodec(["y"], also=[["y", "x.0", "x.1"]]).decode(codec.encode(5, [1.0, 2.0, 3.0])) == (5, (1.0,))
    with pytest.raises(CdrError, match="expected channels"):
        JointStateCodec(["y"]).decode(codec.encode(5, [1.0, 2.0, 3.0]))


def test_the_old_testing_module_is_a_warning_alias():
    import importlib
    import sys
    import warnings

    from refmrac_ros.ros import testing

    sys.modules.pop("refmrac_ros.testing", None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        old = importlib.import_module("refmrac_ros.testing")
    assert old.Probe is testing.Probe and old.LossyRelay is testing.LossyRelay
    assert any(issubclass(w.category, DeprecationWarning) and "refmrac_ros.ros.testing" in str(w.message)
               for w in caught)


def test_the_run_id_rides_in_frame_id_and_other_runs_samples_are_foreign():
    from refmrac_ros.ros.cdr import CdrError, ForeignSampleError, JointStateCodec, decode_joint_state_full

    ours = JointStateCodec(["y"], "run-a", also=[["y", "x.0", "x.1"]])
    data = ours.encode(5, (1.5,))
    assert decode_joint_state_full(data)[:3] == (5, "run-a", ["y"])
    assert ours.decode(data) == (5, (1.5,))
    with_state = JointStateCodec(["y", "x.0", "x.1"], "run-a").encode(6, (1.0, 2.0, 3.0))
    assert ours.decode(with_state) == (6, (1.0,))                      # a declared longer layout
    with pytest.raises(ForeignSampleError, match="another run"):
        ours.decode(JointStateCodec(["y"], "run-b").encode(5, (1.5,)))
    with pytest.raises(CdrError, match="expected channels"):           # only the first name matches
        ours.decode(JointStateCodec(["y", "junk"], "run-a").encode(5, (1.5, 2.0)))
    with pytest.raises(CdrError, match="expected channels"):
        ours.decode(JointStateCodec(["y", "x.0"], "run-a").encode(5, (1.5, 2.0)))
