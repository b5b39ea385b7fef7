<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS default participant profile of refmrac-run's nodes (set through
  FASTRTPS_DEFAULT_PROFILES_FILE unless the caller sets one of their own).

  It shortens discovery: a participant announces itself 30 times, 0.1 s
  apart, instead of 5 times. Processes that start together on a loaded
  machine then find each other within the burst instead of waiting for the
  next periodic announcement (seconds later). Transports, and so the
  discovery range (ROS_AUTOMATIC_DISCOVERY_RANGE), stay as rmw_fastrtps sets them.

  And it lengthens the participant lease from 20 s to 120 s, so that a node
  stopped for longer than 20 s (a recorder stalled on its disk, a node held
  in a debugger, SIGSTOP) is not dropped by its peers. A dropped node that
  comes back can stay unmatched for good: its own lease of the others has
  not expired, so neither side sends its endpoints again (Fast DDS issues
  #155 and #457, "endpoint re-discovery can fail with unequal lease times").
  Measured with Figure 2's sim run and its recorder stopped: with a 20 s
  lease, 2 of 7 runs with a 25 s stop never logged another sample; with a
  4 s lease, 1 of 4 with a 12 s stop; with 120 s, none of 4 with 25 s. 120 s
  is more than the writers' history holds at 100 Hz (10,000 samples, 100 s)
  and than refmrac-run waits for a stalled run (30 s). A node that is killed
  is noticed by refmrac-run, which stops the run, not by the lease.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="refmrac_fast_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>30</count>
            <period><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
          <leaseDuration><sec>120</sec></leaseDuration>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
