<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS 2.14 profile of the DISCO cell (ROS 2 Jazzy, rmw_fastrtps_cpp 8.4).

  Loaded by every node process: disco_ros.runtime.fastdds.apply_profile() points
  FASTRTPS_DEFAULT_PROFILES_FILE (and FASTDDS_DEFAULT_PROFILES_FILE, the Fast DDS 3 name) here
  before rclpy.init(). Opt out with DISCO_FASTDDS_PROFILE=default, or use another file with
  DISCO_FASTDDS_PROFILE=/path.xml; a user's own FASTRTPS_DEFAULT_PROFILES_FILE wins. See
  docs/transport.md for the measurements behind each setting (`disco bench transport`).

  What it may and may not change: rmw_fastrtps takes the *participant* (transports) from the
  default participant profile below; for publishers/subscriptions it starts from the default
  publisher/subscriber profiles and then overwrites every ROS QoS set in code (reliability,
  durability, history kind, depth, deadline, lifespan, liveliness), plus the history memory
  policy and publish mode (rmw defaults: PREALLOCATED_WITH_REALLOC, SYNCHRONOUS), because we do
  NOT set RMW_FASTRTPS_USE_QOS_FROM_XML. So what the code asks for always wins; this file only
  adds transport settings and the reliable-protocol timers that ROS QoS has no words for.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <!--
        Shared memory for every peer on the same host. THE setting that matters: the default
        SHM segment is 512 KiB per participant, smaller than one 1 MiB PointCloud2 (or a
        640x480 rgb8 image, 900 KiB). Fragments that find the segment full are dropped and the
        reliable protocol repairs them (heartbeat -> ACKNACK -> resend), which is where the
        out-of-the-box ~12 ms one-way comes from (measured: it moves 1:1 with the reliable
        response delays, 7 ms at 0 ms delays, 28 ms at 20 ms delays). 8 MiB keeps about three
        capture frames (cloud + depth + colour = 2.5 MiB) in flight per process; 2 MiB was
        already marginal for 1 MiB samples (p90 up), 4-32 MiB measured the same. It is a
        /dev/shm file per process (pages are touched as they are used): with N node processes
        /dev/shm needs about N x 8 MiB (mind Docker's default 64 MiB shm-size).
        maxMessageSize is left alone: with UDPv4 also in the participant Fast DDS fragments at
        the smallest transport limit (64 KB) anyway, and a SHM-only participant with 2 MiB
        messages (no fragmentation) measured no better.
      -->
      <transport_descriptor>
        <transport_id>disco_shm</transport_id>
        <type>SHM</type>
        <segment_size>8388608</segment_size>
      </transport_descriptor>
      <!--
        UDPv4 stays: discovery (multicast / ROS_STATIC_PEERS) and data to other hosts, so the
        cell still works across machines. Socket buffers of 4 MiB (the kernel caps them at
        net.core.rmem_max / wmem_max, 4 MiB here; Linux's default is 208 KiB) so a 1 MiB sample's
        16 fragments to another host are not dropped by the socket before the reader takes them.
      -->
      <transport_descriptor>
        <transport_id>disco_udp</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="disco_participant" is_default_profile="true">
      <rtps>
        <!-- SHM first (same host), UDPv4 for everything else; the builtin transports (default
             512 KiB SHM + UDPv4) are replaced, not added to. With
             ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST rmw_fastrtps appends its own default SHM
             and a UDPv4 (localhost discovery) to these; measured the same as SUBNET. -->
        <userTransports>
          <transport_id>disco_shm</transport_id>
          <transport_id>disco_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <!--
      Reliable-protocol timers for every writer (topics, service replies, client requests).
      Default writer: heartbeat every 3 s, NACK answered after 5 ms. A reliable sample that lost a
      fragment (SHM segment full in a burst, UDP drop across hosts) is repaired only after those
      delays, so we answer NACKs at once and heartbeat every 100 ms, bounding how long a lost
      last sample waits. Nothing here changes reliability, durability or depth (set in code).
      publishMode / historyMemoryPolicy are deliberately absent: rmw_fastrtps ignores them
      without RMW_FASTRTPS_USE_QOS_FROM_XML=1 and its own choice (SYNCHRONOUS,
      PREALLOCATED_WITH_REALLOC) measured best (ASYNCHRONOUS: +3-6 ms one-way for 1 MiB;
      DYNAMIC_REUSABLE: no gain).
    -->
    <publisher profile_name="disco_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
        <nackResponseDelay>
          <sec>0</sec>
          <nanosec>0</nanosec>
        </nackResponseDelay>
      </times>
    </publisher>

    <!-- Readers answer a writer's heartbeat at once (default: after 5 ms), the other half of a
         repair round trip. -->
    <subscriber profile_name="disco_reader" is_default_profile="true">
      <times>
        <heartbeatResponseDelay>
          <sec>0</sec>
          <nanosec>0</nanosec>
        </heartbeatResponseDelay>
      </times>
    </subscriber>
  </profiles>
</dds>
