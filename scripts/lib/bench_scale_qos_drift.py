#!/usr/bin/env python3
"""Called by scripts/bench_scale.sh: exit 1 when the scale QoS profiles differ from deploy/qos/cstr_qos.xml beyond the documented additions."""
import sys, xml.etree.ElementTree as ET
NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"
# The documented additions (the file's header says why): resource limits, transports, and for
# hundreds of loops the history depth, publish mode and piggyback heartbeats.
ADDED = {NS + t for t in ("resourceLimitsQos", "userTransports", "useBuiltinTransports", "historyQos",
                          "publishMode", "disable_heartbeat_piggyback")}
def profiles(path):
    return {p.get("profile_name"): p for p in ET.parse(path).getroot().find(NS + "profiles") if p.get("profile_name")}
def canonical(e):
    if e.tag in ADDED: return []
    out = [(e.tag, (e.text or "").strip(), tuple(sorted(e.attrib.items())))]
    for c in e: out += canonical(c)
    return out
base, derived = profiles(sys.argv[1]), profiles(sys.argv[2])
bad = [n for n in base if n not in derived or canonical(base[n]) != canonical(derived[n])] + [n for n in derived if n not in base]
for n in bad: print("profile differs or is extra:", n, file=sys.stderr)
sys.exit(1 if bad else 0)
