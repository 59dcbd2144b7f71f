<?xml version="1.0" encoding="UTF-8"?>
<!--
  DDS Security permissions of a viewer (a read-only dashboard; make_certs.sh viewer:NAME).
  OMG DDS Security 1.1, section 9.4.1.3. A template: scripts/make_certs.sh fills in @SUBJECT@ (the
  RFC 2253 subject of the certificate it issues, so the two match exactly), the validity and the
  domain ranges, and signs the result with the permissions CA into <name>_permissions.smime.
  A viewer reads the loop's state: measurements, the controllers' statuses, the epoch in force,
  setpoints, disturbances, events and the supervisor's replies. It publishes nothing: not even a
  request, so it cannot ask the supervisor for anything (its request writer cannot be created,
  and no secured supervisor would match one).
  Anything not allowed here is denied (default DENY); an endpoint the grant does not name cannot be
  created, and remote participants refuse to match it.
-->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="@NAME@">
      <subject_name>@SUBJECT@</subject_name>
      <validity>
        <not_before>@NOT_BEFORE@</not_before>
        <not_after>@NOT_AFTER@</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id_range><min>@LIVE_MIN@</min><max>@LIVE_MAX@</max></id_range>
        </domains>
        <subscribe>
          <topics>
            <topic>cstr/measurement</topic>
            <topic>cstr/controller_status</topic>
            <topic>cstr/active_controller</topic>
            <topic>cstr/setpoint</topic>
            <topic>cstr/disturbance</topic>
            <topic>cstr/event</topic>
            <topic>cstr/reply</topic>
          </topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
