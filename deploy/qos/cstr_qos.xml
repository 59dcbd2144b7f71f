<?xml version="1.0" encoding="UTF-8" ?>
<!--
  QoS profiles of every reader and writer of the CSTR control services (Fast DDS 2.9).
  Why each choice: docs/architecture.md, section "QoS". Timing values are those of the default
  sample period of 10 ms wall (0.01 min at 1 min/s); services with another period scale the
  deadline and the liveliness lease to the same number of periods (3) at start-up.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>cstr_udpv4</transport_id>
        <type>UDPv4</type>
        <!-- 4 MiB per socket, not the kernel default 208 KiB, which a receiver descheduled for
             0.2 s on a busy host overflows (UdpRcvbufErrors; docs/reliability.md, "A complete
             record"). Linux caps it at net.core.rmem_max / wmem_max. -->
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="cstr_participant" is_default_profile="true">
      <rtps>
        <!-- UDPv4 only, also between processes of one host: Fast DDS 2.9.1's shared-memory
             transport loses a process restarted after kill -9 (cstr_qos_shm.xml says how). -->
        <userTransports><transport_id>cstr_udpv4</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <!-- A dead process is forgotten after 3 s, not the default 20 s. -->
            <leaseDuration><sec>3</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>

    <!-- measurement: plant -> everyone, every sample. -->
    <data_writer profile_name="measurement_writer">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>32</depth></historyQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind>
          <max_blocking_time><sec>0</sec><nanosec>1000000</nanosec></max_blocking_time></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <deadline><period><sec>0</sec><nanosec>30000000</nanosec></period></deadline>
        <publishMode><kind>SYNCHRONOUS</kind></publishMode>
      </qos>
    </data_writer>
    <data_reader profile_name="measurement_reader">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>32</depth></historyQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <deadline><period><sec>0</sec><nanosec>30000000</nanosec></period></deadline>
      </qos>
    </data_reader>

    <!-- command: controllers -> plant. Exclusive ownership picks the strongest live writer.
         Lease (2 periods) shorter than the deadline (3 periods): ownership moves to a standby
         before the plant's fail-safe deadline runs out. Depth 32 (0.32 s), as the measurement's:
         a sample a reader missed (the historian, descheduled on a busy host) is repaired from the
         writer's history; with depth 1 it was gone (7 to 19 commands lost per demo under
         stress-ng, docs/reliability.md). The plant is not slowed: reliable delivery is in order
         either way, and depth 1 only turned the repair into a GAP. -->
    <data_writer profile_name="command_writer">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>32</depth></historyQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind>
          <max_blocking_time><sec>0</sec><nanosec>1000000</nanosec></max_blocking_time></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <deadline><period><sec>0</sec><nanosec>30000000</nanosec></period></deadline>
        <liveliness>
          <kind>MANUAL_BY_TOPIC</kind>
          <lease_duration><sec>0</sec><nanosec>20000000</nanosec></lease_duration>
        </liveliness>
        <ownership><kind>EXCLUSIVE</kind></ownership>
        <ownershipStrength><value>1</value></ownershipStrength>
        <publishMode><kind>SYNCHRONOUS</kind></publishMode>
      </qos>
    </data_writer>
    <data_reader profile_name="command_reader">
      <topic>
        <!-- KEEP_LAST(1) loses owner samples while a weaker writer also publishes (seen on 2.9.1). -->
        <historyQos><kind>KEEP_LAST</kind><depth>10</depth></historyQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <deadline><period><sec>0</sec><nanosec>30000000</nanosec></period></deadline>
        <liveliness>
          <kind>MANUAL_BY_TOPIC</kind>
          <lease_duration><sec>0</sec><nanosec>20000000</nanosec></lease_duration>
        </liveliness>
        <ownership><kind>EXCLUSIVE</kind></ownership>
      </qos>
    </data_reader>

    <!-- setpoint, active_controller, disturbance: state, so late joiners get the last value. -->
    <data_writer profile_name="state_writer">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_writer>
    <data_reader profile_name="state_reader">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_reader>

    <!-- controller_status: heartbeat every 100 ms; liveliness shows a dead controller in 300 ms.
         Depth 1 on purpose: a supervisor restarted late must get each controller's newest status
         only, never its older ones (durable history); a missed heartbeat is replaced 100 ms later. -->
    <data_writer profile_name="status_writer">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
        <liveliness>
          <kind>MANUAL_BY_TOPIC</kind>
          <lease_duration><sec>0</sec><nanosec>300000000</nanosec></lease_duration>
        </liveliness>
      </qos>
    </data_writer>
    <data_reader profile_name="status_reader">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
        <liveliness>
          <kind>MANUAL_BY_TOPIC</kind>
          <lease_duration><sec>0</sec><nanosec>300000000</nanosec></lease_duration>
        </liveliness>
      </qos>
    </data_reader>

    <!-- event: audit trail. Late joiners get the last 1000 per loop; readers keep all. -->
    <data_writer profile_name="event_writer">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>1000</depth></historyQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_writer>
    <data_reader profile_name="event_reader">
      <topic>
        <historyQos><kind>KEEP_ALL</kind></historyQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_reader>

    <!-- request / reply / tuning: commands to services; never replayed to late joiners. -->
    <data_writer profile_name="request_writer">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>100</depth></historyQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
      </qos>
    </data_writer>
    <!-- The supervisor's replies: a depth of 32, not 100. Fast DDS grows each slot of the history to
         the biggest sample it ever carried and keeps it (the HMI's 300-event lists, ~60 kB): with
         100 slots the supervisor's RSS climbed 117 MiB/h in a CI endurance run until every slot
         had held one. A reply answers one pending request; 32 cover every client of a loop. -->
    <data_writer profile_name="reply_writer">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>32</depth></historyQos>
        <resourceLimitsQos><allocated_samples>32</allocated_samples></resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
      </qos>
    </data_writer>
    <data_reader profile_name="request_reader">
      <topic>
        <historyQos><kind>KEEP_ALL</kind></historyQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
      </qos>
    </data_reader>

    <!--
      historian (cstr-historian record; docs/historian.md, "QoS"). Its readers must never be the
      reason a sample is lost, so they keep ALL samples where the live services keep the last few:
      a commit or a checkpoint may stall the recorder's thread for a moment, and the samples wait
      in the reader meanwhile. The bound is 1000 samples per loop instance (10 s of a loop at
      100 Hz; also the event writers' durability depth) for up to 2000 loops, 2,000,000 samples in
      all (Fast DDS wants max_samples >= max_instances x max_samples_per_instance). Past it the
      reader stops acknowledging, the writer's KEEP_LAST history moves on and the historian
      records the gap it sees in the sequence numbers: memory stays bounded, every loss reported.
      No deadline on these readers: the historian does not judge timing, and no deadline is
      compatible with every writer's. Durability follows each writer's offer: TRANSIENT_LOCAL
      where it is offered, so a restarted historian takes back what the writers still hold.
    -->
    <!-- measurement, tuning, request, reply (volatile writers). -->
    <data_reader profile_name="historian_volatile_reader">
      <topic>
        <historyQos><kind>KEEP_ALL</kind></historyQos>
        <resourceLimitsQos>
          <max_samples>2000000</max_samples>
          <max_instances>2000</max_instances>
          <max_samples_per_instance>1000</max_samples_per_instance>
          <allocated_samples>1000</allocated_samples>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
      </qos>
    </data_reader>
    <!-- setpoint, active_controller, disturbance, controller_status, event (transient-local writers). -->
    <data_reader profile_name="historian_state_reader">
      <topic>
        <historyQos><kind>KEEP_ALL</kind></historyQos>
        <resourceLimitsQos>
          <max_samples>2000000</max_samples>
          <max_instances>2000</max_instances>
          <max_samples_per_instance>1000</max_samples_per_instance>
          <allocated_samples>100</allocated_samples>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_reader>
    <!--
      command: the writers are EXCLUSIVE, and DDS matches an EXCLUSIVE writer only with an
      EXCLUSIVE reader, so the historian records what the plant's reader accepts: the commands of
      the owner of each loop, not those of the standbys. Deadline and liveliness lease are the
      plant's (scaled the same way at start-up: cstr-historian record ++period/++time-scale/
      ++deadline-periods), so ownership moves at the same instant for both readers.
    -->
    <data_reader profile_name="historian_command_reader">
      <topic>
        <historyQos><kind>KEEP_ALL</kind></historyQos>
        <resourceLimitsQos>
          <max_samples>2000000</max_samples>
          <max_instances>2000</max_instances>
          <max_samples_per_instance>1000</max_samples_per_instance>
          <allocated_samples>1000</allocated_samples>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <deadline><period><sec>0</sec><nanosec>30000000</nanosec></period></deadline>
        <liveliness>
          <kind>MANUAL_BY_TOPIC</kind>
          <lease_duration><sec>0</sec><nanosec>20000000</nanosec></lease_duration>
        </liveliness>
        <ownership><kind>EXCLUSIVE</kind></ownership>
      </qos>
    </data_reader>
  </profiles>
</dds>
