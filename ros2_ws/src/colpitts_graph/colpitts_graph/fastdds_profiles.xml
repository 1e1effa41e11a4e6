<?xml version="1.0" encoding="UTF-8"?>
<!-- The graph's Fast DDS profile (colpitts_graph.dds_profile): the default participant profile (its transports) and
     DataWriter profile of every process of the graph (the ring's, the launcher, the recorder, the live view). Only
     what rclpy's QoS cannot say; the ROS QoS (history, depth, reliability, durability) still comes from the node, so
     topics, types and QoS are what they are without this file. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <!-- Fast DDS's own shared-memory transport (what it uses between processes of one host without a profile), but
         for the health check. A process's readers share one SHM port (a queue in /dev/shm) per participant, and
         every process writing to it watches it: a listener that waits on the port must show a new count every
         healthy_check_timeout_ms / 2, and one that does not (its process stopped, or starved of a CPU for that long,
         as the recorder and the launcher were beside other real-time graphs) has its port marked not ok at the
         default of 1000 ms. The writers then unlink the port and the reader, once it runs again, makes a new one;
         whether the writers ever find it is a race: in 1 of ~10 composed 1-kHz runs with the recorder SIGSTOPped
         for 3-6 s no later message reached it, for the rest of the run (its ~/counts service went silent too),
         while the ring ran on; a launcher's port lost so loses the heartbeats and the ~/enable response. At 60 s a reader stopped or starved for up to a minute keeps its port: what was sent while
         it slept and overflowed its queue is repaired by the reliable protocol (the writers' histories of 10,000
         samples), and a reader away longer than those histories last is short of messages, which the launcher
         names ("the recorder is missing messages"). A reader that dies frees its port's lock, and Fast DDS resets
         such a port when it is next opened, whatever this timeout. -->
    <transport_descriptor>
      <transport_id>colpitts_shm</transport_id>
      <type>SHM</type>
      <healthy_check_timeout_ms>60000</healthy_check_timeout_ms>
    </transport_descriptor>
    <!-- UDPv4 as Fast DDS has it by default (discovery, and every process on another host). -->
    <transport_descriptor>
      <transport_id>colpitts_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <!-- Fast DDS's builtin transports are SHM and UDPv4 with their defaults: the same two, with the SHM settings above. -->
  <participant profile_name="colpitts_graph_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>colpitts_shm</transport_id>
        <transport_id>colpitts_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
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
