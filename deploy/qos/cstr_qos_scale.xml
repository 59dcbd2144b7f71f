<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Scale profiles (scripts/bench_scale.sh, docs/performance.md "Scale"): the profiles of
  cstr_qos.xml with three kinds of changes and no other (the script checks that).
  1. Resource limits on every endpoint that has none: room for 1024 instances (loops), each
     bounded by its KEEP_LAST depth (KEEP_ALL: 400, Fast DDS's default). Fast DDS's defaults are
     max_instances 10 and max_samples 5000 per writer and reader, so with cstr_qos.xml a plant or
     a controller with more than 10 loops serves only 10 of them (seen: of 20 loops, only R1 and
     R10..R18 were ever controlled). Where depth x instances is at most 32768 (all but the
     event writer), allocated_samples = max_samples: Fast DDS 2.9 then sizes its per-reader and
     per-writer change lists once; with fewer allocated than max it grows them one element at a
     time, a copy per sample, and 1000 loops spent 75 % of the plant's time in that copy.
  2. A shared-memory transport whose port queue holds 8192 messages (default 512) in an 8 MB
     segment (default 512 kB): the plant publishes one measurement per loop in a burst each tick,
     and a burst longer than the queue is discarded by the transport (push_discard) and repaired
     only by the next heartbeat. UDPv4 as well, as the builtin transports.
  3. For hundreds of loops per process (measured with scripts/bench_scale.sh, docs/performance.md):
     - measurement depth 4, not 32. Fast DDS 2.9 erases each replaced change from a vector that
       holds every unacknowledged change of the writer (loops x depth): at 1000 loops and depth
       32, 40 % of the plant's time was that memmove. The services send a heartbeat every sample
       period (dds::controlHeartbeatSeconds), so 4 periods still cover a repair.
     - ASYNCHRONOUS publishing on the measurement and command writers: the samples written in
       one tick leave in few datagrams instead of one system call each.
     - no piggyback heartbeats on the measurement writer: with them, the controller's receive
       thread spent half its time answering heartbeats; the periodic one is enough.
     - 4 MB UDP socket buffers (the kernel caps them at net.core.rmem_max / wmem_max): a tick of
       1000 measurements is 0.3 MB, and the default 208 kB buffer dropped whole datagrams.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>cstr_shm_scale</transport_id>
        <type>SHM</type>
        <segment_size>8388608</segment_size>
        <port_queue_capacity>8192</port_queue_capacity>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>cstr_udpv4</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="cstr_participant" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>cstr_shm_scale</transport_id><transport_id>cstr_udpv4</transport_id></userTransports>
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
        <historyQos><kind>KEEP_LAST</kind><depth>4</depth></historyQos>
        <resourceLimitsQos><max_samples>4096</max_samples><max_instances>1024</max_instances><max_samples_per_instance>4</max_samples_per_instance><allocated_samples>4096</allocated_samples></resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind>
          <max_blocking_time><sec>0</sec><nanosec>1000000</nanosec></max_blocking_time></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <deadline><period><sec>0</sec><nanosec>30000000</nanosec></period></deadline>
        <publishMode><kind>ASYNCHRONOUS</kind></publishMode>
        <disable_heartbeat_piggyback>true</disable_heartbeat_piggyback>
      </qos>
    </data_writer>
    <data_reader profile_name="measurement_reader">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>4</depth></historyQos>
        <resourceLimitsQos><max_samples>4096</max_samples><max_instances>1024</max_instances><max_samples_per_instance>4</max_samples_per_instance><allocated_samples>4096</allocated_samples></resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <deadline><period><sec>0</sec><nanosec>30000000</nanosec></period></deadline>
      </qos>
    </data_reader>

    <!-- command: controllers -> plant. Exclusive ownership picks the strongest live writer.
         Lease (2 periods) shorter than the deadline (3 periods): ownership moves to a standby
         before the plant's fail-safe deadline runs out. -->
    <data_writer profile_name="command_writer">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>4</depth></historyQos>
        <resourceLimitsQos><max_samples>1024</max_samples><max_instances>1024</max_instances><max_samples_per_instance>1</max_samples_per_instance><allocated_samples>1024</allocated_samples></resourceLimitsQos>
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
        <publishMode><kind>ASYNCHRONOUS</kind></publishMode>
      </qos>
    </data_writer>
    <data_reader profile_name="command_reader">
      <topic>
        <!-- KEEP_LAST(1) loses owner samples while a weaker writer also publishes (seen on 2.9.1). -->
        <historyQos><kind>KEEP_LAST</kind><depth>10</depth></historyQos>
        <resourceLimitsQos><max_samples>10240</max_samples><max_instances>1024</max_instances><max_samples_per_instance>10</max_samples_per_instance><allocated_samples>10240</allocated_samples></resourceLimitsQos>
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
        <resourceLimitsQos><max_samples>1024</max_samples><max_instances>1024</max_instances><max_samples_per_instance>1</max_samples_per_instance><allocated_samples>1024</allocated_samples></resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_writer>
    <data_reader profile_name="state_reader">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos>
        <resourceLimitsQos><max_samples>1024</max_samples><max_instances>1024</max_instances><max_samples_per_instance>1</max_samples_per_instance><allocated_samples>1024</allocated_samples></resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_reader>

    <!-- controller_status: heartbeat every 100 ms; liveliness shows a dead controller in 300 ms. -->
    <data_writer profile_name="status_writer">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos>
        <resourceLimitsQos><max_samples>1024</max_samples><max_instances>1024</max_instances><max_samples_per_instance>1</max_samples_per_instance><allocated_samples>1024</allocated_samples></resourceLimitsQos>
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
        <resourceLimitsQos><max_samples>1024</max_samples><max_instances>1024</max_instances><max_samples_per_instance>1</max_samples_per_instance><allocated_samples>1024</allocated_samples></resourceLimitsQos>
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
        <resourceLimitsQos><max_samples>1024000</max_samples><max_instances>1024</max_instances><max_samples_per_instance>1000</max_samples_per_instance></resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_writer>
    <data_reader profile_name="event_reader">
      <topic>
        <historyQos><kind>KEEP_ALL</kind></historyQos>
        <resourceLimitsQos><max_samples>409600</max_samples><max_instances>1024</max_instances><max_samples_per_instance>400</max_samples_per_instance></resourceLimitsQos>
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
        <resourceLimitsQos><max_samples>102400</max_samples><max_instances>1024</max_instances><max_samples_per_instance>100</max_samples_per_instance></resourceLimitsQos>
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
        <resourceLimitsQos><max_samples>32768</max_samples><max_instances>1024</max_instances><max_samples_per_instance>32</max_samples_per_instance><allocated_samples>32</allocated_samples></resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
      </qos>
    </data_writer>
    <data_reader profile_name="request_reader">
      <topic>
        <historyQos><kind>KEEP_ALL</kind></historyQos>
        <resourceLimitsQos><max_samples>409600</max_samples><max_instances>1024</max_instances><max_samples_per_instance>400</max_samples_per_instance></resourceLimitsQos>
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
          <max_instances>1024</max_instances>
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
          <max_instances>1024</max_instances>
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
          <max_instances>1024</max_instances>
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
