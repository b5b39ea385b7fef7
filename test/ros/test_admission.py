"""Sample admission (refmrac_ros.ros.admission): no stamp from the future or outside the window is ever adopted.

ROS-free: the rules are plain Python, the nodes call them.
"""

from refmrac_ros.ros.admission import FUTURE_TOLERANCE_NS, StampGate

H = 10_000_000   # 100 Hz
YEARS_5 = 5 * 365 * 86400 * 10**9


def test_wall_a_future_stamp_is_refused_and_never_blocks_the_genuine_ones():
    g = StampGate(H, sim=False)
    now = 1_800_000_000 * 10**9
    assert g.admit(now - H, now) == ""
    assert "ahead of this node's clock" in g.admit(now + YEARS_5, now)
    assert g.admit(now + FUTURE_TOLERANCE_NS + 1, now) != ""
    for k in range(1, 100):                  # every genuine sample after the forged one is taken
        assert g.admit(now + k * H - H, now + k * H) == ""
    assert g.admit(now + 98 * H - H, now + 100 * H) == "stamp not increasing"   # a duplicate still is not


def test_sim_an_index_beyond_the_window_or_already_taken_is_refused():
    g = StampGate(H, sim=True, window=50)
    assert g.admit(0, k=0) == ""
    assert "ahead of this node" in g.admit(YEARS_5, k=0)
    assert g.admit(51 * H, k=0) != "" and g.admit(50 * H, k=0) == ""
    assert g.admit(0, k=0) == "stamp of a sample already taken"
    assert g.admit(3 * H, k=5) == "stamp of a sample already taken"   # stepped past already
    for i in range(1, 50):                    # the genuine samples keep coming in, in any order
        assert g.admit(i * H, k=1) == "", i


def test_a_burst_of_bad_stamps_changes_nothing():
    g = StampGate(H, sim=False)
    now = 10**18
    assert g.admit(now, now) == ""
    for j in range(1000):
        assert g.admit(now + YEARS_5 + j, now) != ""
    assert g.admit(now + H, now + H) == "" and g.last_ns == now + H
