<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS default participant profile of refmrac-run's nodes (set through
  FASTRTPS_DEFAULT_PROFILES_FILE unless the caller sets one of their own).

  It only shortens discovery: a participant announces itself 30 times, 0.1 s
  apart, instead of 5 times. Processes that start together on a loaded
  machine then find each other within the burst instead of waiting for the
  next periodic announcement (seconds later). Transports, and so the
  discovery range (ROS_AUTOMATIC_DISCOVERY_RANGE), stay as rmw_fastrtps sets them.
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
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
