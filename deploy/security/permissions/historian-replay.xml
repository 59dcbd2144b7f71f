<?xml version="1.0" encoding="UTF-8"?>
<!--
  DDS Security permissions of the historian replay
  (cstr-historian replay option name historian-replay option domain D).
  OMG DDS Security 1.1, section 9.4.1.3. A template: scripts/make_certs.sh fills in @SUBJECT@ (the
  RFC 2253 subject of the certificate it issues, so the two match exactly), the validity and the
  domain ranges, and signs the result with the permissions CA into <name>_permissions.smime.
  Replay republishes recorded topics, so it may publish every cstr/* topic, but only on the replay
  domains: the grant names no live domain, so on a live domain no secured participant matches it
  (Fast DDS checks the remote grant's domains), and a replayed command can never reach a live
  plant. It reads measurements to look for a live plant before it starts.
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
          <id_range><min>@REPLAY_MIN@</min><max>@REPLAY_MAX@</max></id_range>
        </domains>
        <publish>
          <topics>
            <topic>cstr/*</topic>
          </topics>
        </publish>
        <subscribe>
          <topics>
            <topic>cstr/measurement</topic>
          </topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
