<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS 2.14 profile that keeps all DDS traffic of this project on the
  machine: discovery and user data go over UDPv4 on 127.0.0.1 only, or over
  shared memory; the builtin transports (which use every interface and
  multicast discovery on 239.255.0.1) are disabled.

  quad_gpebo_control.ros.dds.apply_dds_defaults() points
  FASTRTPS_DEFAULT_PROFILES_FILE here unless QUAD_GPEBO_DDS=network.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>quad_gpebo_udpv4_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>quad_gpebo_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="quad_gpebo_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>quad_gpebo_shm</transport_id>
          <transport_id>quad_gpebo_udpv4_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <!--
      Every writer: heartbeat (repair) period 0.1 s instead of Fast DDS's 3 s. A reliable
      writer with an unacknowledged sample announces it every heartbeat period, and that is
      when a reader that missed it asks again. In lockstep nothing else follows a lost sample,
      so with 3 s the plant's own 1 s re-send (RESEND_AFTER) would always come first. Measured
      (two rclpy processes, UDP on 127.0.0.1, the reader SIGSTOPped for 3 s with a sample
      unacknowledged): 1 heartbeat with the default, 28 with this profile, so rmw_fastrtps
      applies it. The ROS QoS of each publisher is applied on top and stays as set.
    -->
    <data_writer profile_name="quad_gpebo_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
