<?xml version="1.0" encoding="UTF-8"?>
<!-- The graph's Fast DDS profile (colpitts_graph.dds_profile): the default DataWriter profile of every process of
     the graph (the ring's, the launcher, the recorder, the live view). Only what rclpy's QoS cannot say; the ROS QoS
     (history, depth, reliability, durability) still comes from the node, so topics, types and QoS are what they are
     without this file. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <!-- No participant profile: a node process's transports are the ones ROS 2 gives it. Under the discovery range
       LOCALHOST (the graph's default) rmw_fastrtps 8.4.3 appends its own SHM and UDPv4 transports to whatever a
       profile names: a profile of ours with transports (once, to give the SHM transport a longer health check) gave
       every node process two of each (two SHM segments mapped), and the test suite's discovery and service calls
       timed out now and then under load (tests/test_graph_dds_profile.py counts a node process's SHM transports). -->
  <data_writer profile_name="colpitts_graph_writer" is_default_profile="true">
    <times>
      <!-- A reliable reader in another process (a recorder) acknowledges only in answer to a heartbeat, and Fast DDS
           frees each acknowledged sample with a linear search of the writer's history, under the writer's mutex:
           at the default 3 s a ring writer at 1 kHz freed ~3,000 samples at once, ~4.5 M comparisons, and the
           ring's publishes and takes waited 10-30 ms for it, every 3 s for each of its writers. At 50 ms an
           acknowledgement frees ~50 samples (500 as fast as possible), and a sample lost on its way to a reader
           is repaired within 50 ms instead of 3 s. -->
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>50000000</nanosec>
      </heartbeatPeriod>
      <!-- After each sample sent to a reliable reader in another process Fast DDS restarts that reader's
           nack-suppression timer, and with the default of 0 s it fires at once: the event thread woke once per
           sample (~7,000 times a second at 1 kHz with a recorder, 14 % of a core), each wake-up a futex call in
           the ring's publish and a preemption of whatever ran on the other CPU. A timer already pending is not
           re-armed, so at 10 ms it wakes at most 100 times a second per reader; a NACK for a sample sent in the
           last 10 ms is answered after the next heartbeat instead. -->
      <nackSupressionDuration>
        <sec>0</sec>
        <nanosec>10000000</nanosec>
      </nackSupressionDuration>
    </times>
  </data_writer>
</profiles>
