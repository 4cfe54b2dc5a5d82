<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (rmw_fastrtps_cpp) profile for the stack: the default transports (shared memory on the
  host, UDPv4 beyond it), with a shared-memory segment large enough for the bridge's LiDAR clouds.

  Fast DDS gives each process one shared-memory segment for everything it sends, 512 KiB by default.
  A full-size cloud (230-460 kB, in 64 kB fragments) fills most of it: once a subscriber stops
  reading (frozen, or killed while it held a buffer), the fragments of every new cloud are dropped
  or reclaimed before the other subscribers read them, and no subscriber gets a cloud any more
  (docs/faults.md). 8 MiB hold more than a second of everything the bridge sends.

  Use: export FASTRTPS_DEFAULT_PROFILES_FILE=<this file> in every terminal of the stack (make demo
  and the fault harness do); it takes the place of FASTDDS_BUILTIN_TRANSPORTS. Not together with
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: rmw_fastrtps then adds its own transports (a 512 KiB
  segment) beside these and a process sends through both (docs/ros.md, "DDS transports").
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>anymal_prior_shm</transport_id>
        <type>SHM</type>
        <segment_size>8388608</segment_size>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>anymal_prior_udpv4</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="anymal_prior_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>anymal_prior_shm</transport_id>
          <transport_id>anymal_prior_udpv4</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
