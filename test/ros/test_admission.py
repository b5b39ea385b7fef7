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


def _sender(offset_ns: int, delay_ns: int = 300_000, n: int = 200, start: int = 10**18):
    """``(stamp, receive time)`` of ``n`` samples from a clock ``offset_ns`` ahead, ``delay_ns`` on the way."""
    return [(start + k * H + offset_ns, start + k * H + delay_ns) for k in range(n)]


def test_wall_another_hosts_clock_is_estimated_and_its_stamps_put_on_this_clock():
    for offset in (500_000_000, -500_000_000, 0):
        g = StampGate(H, sim=False, max_offset_ns=2 * 10**9)
        for ts, now in _sender(offset):
            assert g.admit(ts, now) == "", (offset, g.admit(ts, now))
        # The estimate is the offset less the one-way delay (stamps alone cannot tell them apart).
        assert abs(g.offset_ns - (offset - 300_000)) < 1000, g.offset_ns
        ts, now = _sender(offset, n=201)[-1]
        assert abs(g.local_ns(ts) - now) <= 300_000         # on this clock: as old as its delay, not 0.5 s


def test_wall_a_few_wild_stamps_move_no_estimate_and_a_clock_step_is_followed():
    g = StampGate(H, sim=False, max_offset_ns=2 * 10**9)
    samples = _sender(500_000_000, n=300)
    for ts, now in samples[:100]:
        assert g.admit(ts, now) == ""
    before = g.offset_ns
    for j in range(5):                        # five stamps 1 s too far ahead: refused, the estimate holds
        assert "ahead of the sender's estimated clock" in g.admit(samples[100][0] + 10**9 + j, samples[100][1])
    assert g.offset_ns == before
    assert "beyond the 2 s" in g.admit(samples[100][0] + YEARS_5, samples[100][1])    # never estimated
    # The sender's clock steps back 0.2 s (a time sync correcting it): within a window it is followed.
    took = [g.admit(ts - 200_000_000, now) for ts, now in samples[100:300]]
    assert all(t in ("", "stamp not increasing") for t in took) and took[-100:] == [""] * 100
    assert abs(g.offset_ns - (300_000_000 - 300_000)) < 1000


def test_late_samples_after_a_stall_do_not_make_the_next_ones_look_early():
    g = StampGate(H, sim=False, max_offset_ns=2 * 10**9)
    samples = _sender(500_000_000, n=300)
    for ts, now in samples[:100]:
        assert g.admit(ts, now) == ""
    stall_end = samples[130][1]
    for ts, _ in samples[100:130]:            # 0.3 s of samples held up, then delivered in a burst
        assert g.admit(ts, stall_end) == ""
    for ts, now in samples[131:300]:          # on time again: none refused as early
        assert g.admit(ts, now) == ""
    assert abs(g.offset_ns - (500_000_000 - 300_000)) < 1000


def test_without_max_offset_the_rules_are_the_same_clocks_ones():
    g = StampGate(H, sim=False)
    now = 10**18
    assert "ahead of this node's clock" in g.admit(now + 500_000_000, now)
    assert g.offset_ns == 0 and g.local_ns(now) == now
