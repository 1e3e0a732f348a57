<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile that keeps every robot_dynamics process on this machine:
  shared memory plus UDPv4 bound to 127.0.0.1 only, builtin transports off,
  discovery through unicast initial peers on loopback (no multicast on any NIC).
  No defaultUnicastLocatorList: with one, Fast DDS sends user data only to
  those (UDP) locators; without it, processes on this machine exchange data
  over shared memory (~0.1 ms less per round trip here) and the UDP locator
  it adds is the whitelisted 127.0.0.1 one.
  Used by `robot-dynamics launch`, the demo, the tests and the benchmarks via
  FASTDDS_DEFAULT_PROFILES_FILE / FASTRTPS_DEFAULT_PROFILES_FILE.
  For a multi-machine setup, do not use this file (see README, "Networking").
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>robot_dynamics_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>robot_dynamics_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="robot_dynamics_localhost" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports>
        <transport_id>robot_dynamics_shm</transport_id>
        <transport_id>robot_dynamics_udp_loopback</transport_id>
      </userTransports>
      <builtin>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
        <metatrafficUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </metatrafficUnicastLocatorList>
      </builtin>
    </rtps>
  </participant>
</profiles>
