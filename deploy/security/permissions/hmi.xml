<?xml version="1.0" encoding="UTF-8"?>
<!--
  DDS Security permissions of the operator's web page (cstr-hmi; participant name 'cstr-hmi').
  OMG DDS Security 1.1, section 9.4.1.3. A template: scripts/make_certs.sh fills in @SUBJECT@ (the
  RFC 2253 subject of the certificate it issues, so the two match exactly), the validity and the
  domain ranges, and signs the result with the permissions CA into <name>_permissions.smime.
  cstr-hmi reads what its page shows: the plant's measurements (the trend) and the supervisor's
  replies (status, alarms, events), and it writes requests on behalf of the operators it logged
  in; the supervisor checks each one and records who asked. It writes nothing else: no command,
  setpoint, epoch, tuning or disturbance (those are the supervisor's, after its checks), and no
  events either (the supervisor's events name the operator, so the record has one author).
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
        <publish>
          <topics>
            <topic>cstr/request</topic>
          </topics>
        </publish>
        <subscribe>
          <topics>
            <topic>cstr/measurement</topic>
            <topic>cstr/reply</topic>
          </topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
