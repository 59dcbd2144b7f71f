<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Second ("backup") Fast DDS discovery server of the CSTR plant network (server id 1), on another
  host than the primary: the plant host (10.20.0.11 in docs/operations.md's plan).

    fastdds discovery -i 1 -x /etc/cstr/discovery/discovery-server-1.xml

  (deploy/systemd/cstr-discovery.service with the plant host's environment file). Redundancy:
  every client lists both servers, so discovery goes on with either one down; this server also
  connects to the primary (id 0, 10.20.0.13:11811) as its remote server, so each relays what the
  other learnt. It is a SERVER, not a BACKUP (the type that keeps its database on disk): with
  Fast DDS 2.9.1 a BACKUP server left alone does not take back the clients that return after a
  network partition (scripts/multihost.sh cuts the controllers' host off with the primary down:
  control never resumed with BACKUP, it resumes within seconds with SERVER).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>cstr_discovery_udpv4</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="cstr_discovery_server_1" is_default_profile="true">
      <rtps>
        <name>cstr-discovery-1</name>
        <!-- The GUID prefix of server id 1, as clients derive it from ROS_DISCOVERY_SERVER. -->
        <prefix>44.53.01.5f.45.50.52.4f.53.49.4d.41</prefix>
        <userTransports><transport_id>cstr_discovery_udpv4</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <discoveryProtocol>SERVER</discoveryProtocol>
            <discoveryServersList>
              <RemoteServer prefix="44.53.00.5f.45.50.52.4f.53.49.4d.41">
                <metatrafficUnicastLocatorList>
                  <locator><udpv4><address>10.20.0.13</address><port>11811</port></udpv4></locator>
                </metatrafficUnicastLocatorList>
              </RemoteServer>
            </discoveryServersList>
            <leaseDuration><sec>3</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>10.20.0.11</address><port>11812</port></udpv4></locator>
          </metatrafficUnicastLocatorList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
