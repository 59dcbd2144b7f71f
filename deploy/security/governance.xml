<?xml version="1.0" encoding="UTF-8"?>
<!--
  DDS Security governance of the CSTR control system (OMG DDS Security 1.1, section 9.4.1.2), as
  read by the Fast DDS 2.9 builtin Access-Permissions plugin. A template: scripts/make_certs.sh
  fills in the domain ranges (@LIVE_*@ = the control domains, @REPLAY_*@ = the domains on which
  `cstr-historian replay` republishes) and signs it with the permissions CA into governance.smime.
  Fast DDS reads the elements in exactly this order.

  Both rules protect the same way; they are separate so that the permissions documents can grant
  the live and the replay domains to different identities (the replay identity may publish only on
  replay domains: a replayed command can never reach a live plant, whatever a user types).

  - allow_unauthenticated_participants false, enable_join_access_control true: a participant
    without a certificate of the identity CA, or without a permissions document signed by the
    permissions CA that names its certificate's subject, does not join: nobody sends it anything.
  - discovery and liveliness ENCRYPT: who publishes what (SEDP) and the participant liveliness
    messages are readable only by authenticated, permitted participants.
  - rtps_protection SIGN: every RTPS message (heartbeats, acknacks and gaps included) carries a
    GMAC from the sending participant, so an outsider cannot inject or alter any submessage, not
    just the data. ENCRYPT here would encrypt a second time what data_protection already encrypts.
  - cstr/* topic rule: read and write access control on (the permissions decide who may publish and
    subscribe each topic), data ENCRYPT (process values are confidential), metadata SIGN
    (submessages are authenticated per endpoint).
  Any topic outside cstr/* has no rule, and Fast DDS refuses to create an endpoint on it.
-->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <!-- Live control domains. -->
    <domain_rule>
      <domains>
        <id_range><min>@LIVE_MIN@</min><max>@LIVE_MAX@</max></id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>cstr/*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>SIGN</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
    <!-- Replay domains (cstr-historian replay option domain D, D in this range). -->
    <domain_rule>
      <domains>
        <id_range><min>@REPLAY_MIN@</min><max>@REPLAY_MAX@</max></id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>cstr/*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>SIGN</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
