<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Primary Fast DDS discovery server of the CSTR plant network (server id 0), for networks without
  multicast. Run it on the operations host (10.20.0.13 in docs/operations.md's plan):

    fastdds discovery -i 0 -x /etc/cstr/discovery/discovery-server-0.xml

  (deploy/systemd/cstr-discovery.service). Clients find it at 10.20.0.13:11811, through
  ROS_DISCOVERY_SERVER="10.20.0.13:11811;10.20.0.11:11812" (position in the list = server id) or
  through deploy/discovery/cstr_qos_client.xml. The second server (id 1, discovery-server-1.xml)
  lists this one as its remote server, so the two share what they know; every client lists both,
  so discovery goes on while either is down. UDPv4 only: the servers never use shared memory.
  Change the address here, in discovery-server-1.xml, in cstr_qos_client.xml and in the hosts'
  environment files (deploy/systemd/env/) together.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>cstr_discovery_udpv4</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="cstr_discovery_server_0" is_default_profile="true">
      <rtps>
        <name>cstr-discovery-0</name>
        <!-- The GUID prefix of server id 0, as clients derive it from ROS_DISCOVERY_SERVER. -->
        <prefix>44.53.00.5f.45.50.52.4f.53.49.4d.41</prefix>
        <userTransports><transport_id>cstr_discovery_udpv4</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <discoveryProtocol>SERVER</discoveryProtocol>
            <!-- As the services' participants: a dead server is noticed by its clients in 3 s. -->
            <leaseDuration><sec>3</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>10.20.0.13</address><port>11811</port></udpv4></locator>
          </metatrafficUnicastLocatorList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
