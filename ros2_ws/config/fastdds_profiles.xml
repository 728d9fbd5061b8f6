<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of every flexarm process (ros2_ws/activate exports
  FASTDDS_DEFAULT_PROFILES_FILE to this file unless it is set already).

  Only the reliable writers' heartbeat period is changed: 100 ms instead of Fast DDS's 3 s.
  A writer learns that a reader has a sample only from the reader's acknowledgement, which
  answers a heartbeat; a node that ends by itself (the plant after its last sample, the loop
  container's telemetry process) waits for those acknowledgements before it destroys its
  writers (flexarm_sim.ros_common.DataPublisher.destroy), so every lockstep run ended up to
  3 s late, waiting for the next heartbeat (measured: 2.5 s per launch; 0.08 s with this file).
  Transports, discovery and QoS are untouched: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST keeps
  DDS on loopback and the nodes set their own QoS.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <data_writer profile_name="flexarm_writer" is_default_profile="true">
      <times>
        <heartbeat_period>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
