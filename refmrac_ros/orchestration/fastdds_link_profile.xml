<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of a run split across hosts (refmrac-run with a discovery
  range other than LOCALHOST): the fast discovery of fastdds_profile.xml, and
  reliable writers that announce what they sent every 20 ms instead of every
  3 s. A packet the link drops is then asked for again and repaired within a
  few periods; with the default, every later sample of the topic waited up
  to 3 s behind it (in-order delivery), and a 5 % loss held the controller
  stale most of the time. Transport: UDPv4 only. Shared memory never carries
  anything between hosts, and two runs on one machine in separate network
  namespaces (the tests' hosts) share /dev/shm: with it they found each
  other's segments and stopped hearing their own peers. The participant
  lease is 120 s, as in fastdds_profile.xml (see there why): a side that
  loses its link is noticed by refmrac-run's own heartbeat, not by the lease.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>refmrac_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="refmrac_link_discovery" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>refmrac_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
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
  <data_writer profile_name="refmrac_link_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>20000000</nanosec></heartbeatPeriod>
      <nackResponseDelay><sec>0</sec><nanosec>1000000</nanosec></nackResponseDelay>
    </times>
  </data_writer>
  <data_reader profile_name="refmrac_link_reader" is_default_profile="true">
    <times>
      <heartbeatResponseDelay><sec>0</sec><nanosec>1000000</nanosec></heartbeatResponseDelay>
    </times>
  </data_reader>
</profiles>
