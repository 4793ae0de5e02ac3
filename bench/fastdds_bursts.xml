<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for bursts (bench/bench_flood.py; README "Bursts, floods and memory").
  Give it to every process of the stack, publishers included:
    FASTRTPS_DEFAULT_PROFILES_FILE=bench/fastdds_bursts.xml gyro_platform_node ...
  * readers: Fast DDS's default resource limits hold at most 5000 samples whatever the
    history depth, so input_depth above 5000 does nothing without max_samples raised here
    (100000 = input_depth's upper limit; allocated as samples arrive);
  * shared memory: a 64 MiB segment (the default is 512 KiB) and a port queue of 65536
    messages (the default is 512), so that a burst at 100 kHz is not dropped between the
    processes before it reaches the reader's history;
  * UDPv4 is kept beside it, as with the built-in transports.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_bursts</transport_id>
      <type>SHM</type>
      <segment_size>67108864</segment_size>
      <port_queue_capacity>65536</port_queue_capacity>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="gyro_platform_bursts" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_bursts</transport_id>
        <transport_id>udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <data_reader profile_name="gyro_platform_bursts_reader" is_default_profile="true">
    <topic>
      <resourceLimitsQos>
        <max_samples>100000</max_samples>
        <max_instances>1</max_instances>
        <max_samples_per_instance>100000</max_samples_per_instance>
        <allocated_samples>100</allocated_samples>
      </resourceLimitsQos>
    </topic>
  </data_reader>
</profiles>
