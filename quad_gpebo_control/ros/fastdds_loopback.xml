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
  </profiles>
</dds>
