#!/usr/bin/env python3
"""Called by scripts/check_deploy.sh: the static checks of deploy/ (see the header of check_deploy.sh for what and why)."""
import configparser, ipaddress, os, re, shutil, subprocess, sys, tempfile
import xml.etree.ElementTree as ET

root, bin_dir, sync = sys.argv[1], os.path.abspath(sys.argv[2]), sys.argv[3] == "1"
deploy = os.path.join(root, "deploy")
results = []  # (section, ok, text)


def check(section, ok, text, detail=""):
    results.append((section, bool(ok), text))
    print(f"{'ok   ' if ok else 'FAIL '} {section:8s} {text}")
    if not ok and detail:
        for line in str(detail).rstrip().splitlines()[:20]:
            print(f"               | {line}")
    return ok


def read(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


def repo_path(p):
    """A deployed path (/opt/cstr/..., /etc/cstr/...) -> the repository file it comes from."""
    if p.startswith("/opt/cstr/"):
        return os.path.join(root, p[len("/opt/cstr/"):])
    if p.startswith("/etc/cstr/discovery/"):
        return os.path.join(deploy, "discovery", p[len("/etc/cstr/discovery/"):])
    if p.startswith("/etc/cstr/"):
        return os.path.join(deploy, "config", p[len("/etc/cstr/"):])
    return p


EXES = ["cstr-plant", "cstr-controller", "cstr-supervisor", "cstrctl", "cstr-historian"]
CONTROLLER_INSTANCES = ["pid", "hybrid"]
NS = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}

# ------------------------------------------------------------------------------------------------
# XML: well-formedness, discovery servers, client profile
# ------------------------------------------------------------------------------------------------
def endpoint_part(text):
    i = text.find("</participant>")
    return text[i + len("</participant>"):] if i >= 0 else None


client_xml = os.path.join(deploy, "discovery", "cstr_qos_client.xml")
base_xml = os.path.join(deploy, "qos", "cstr_qos.xml")
if sync:
    c, b = read(client_xml), read(base_xml)
    new = c[: c.index("</participant>") + len("</participant>")] + endpoint_part(b)
    if new != c:
        with open(client_xml, "w", encoding="utf-8") as f:
            f.write(new)
        print(f"sync: copied the endpoint profiles of {os.path.relpath(base_xml, root)} into "
              f"{os.path.relpath(client_xml, root)}")
    else:
        print("sync: cstr_qos_client.xml is already in sync")

xml_files = sorted(os.path.join(d, f) for d, _, fs in os.walk(deploy) for f in fs if f.endswith(".xml"))
parsed = {}
for path in xml_files:
    try:
        parsed[path] = ET.parse(path)
        check("xml", True, f"{os.path.relpath(path, root)} is well-formed")
    except ET.ParseError as e:
        check("xml", False, f"{os.path.relpath(path, root)} is not well-formed: {e}")


def ds_prefix(i):
    return f"44.53.{i:02x}.5f.45.50.52.4f.53.49.4d.41"


def locators(elem):
    out = []
    for loc in elem.iterfind(".//d:metatrafficUnicastLocatorList/d:locator/d:udpv4", NS):
        out.append((loc.findtext("d:address", "", NS).strip(), int(loc.findtext("d:port", "0", NS))))
    return out


servers = {}  # id -> (prefix, [(addr, port)])
for path in xml_files:
    m = re.search(r"discovery-server-(\d+)\.xml$", path)
    if not m or path not in parsed:
        continue
    sid = int(m.group(1))
    rel = os.path.relpath(path, root)
    part = parsed[path].getroot().find(".//d:participant", NS)
    if not check("xml", part is not None, f"{rel}: has a participant profile"):
        continue
    proto = part.findtext(".//d:discoveryProtocol", "", NS).strip()
    check("xml", proto in ("SERVER", "BACKUP"), f"{rel}: discoveryProtocol {proto} is SERVER or BACKUP")
    prefix = part.findtext("d:rtps/d:prefix", "", NS).strip()
    check("xml", prefix == ds_prefix(sid), f"{rel}: GUID prefix {prefix} is that of server id {sid}")
    builtin = part.find("d:rtps/d:builtin", NS)
    remote = [x for r in part.iterfind(".//d:RemoteServer", NS) for x in locators(r)]
    own = [l for l in (locators(builtin) if builtin is not None else []) if l not in remote]
    check("xml", len(own) >= 1, f"{rel}: listens on {own}")
    udp_only = part.findtext("d:rtps/d:useBuiltinTransports", "", NS).strip() == "false"
    check("xml", udp_only, f"{rel}: UDPv4 only (useBuiltinTransports false)")
    servers[sid] = (prefix, own)
for path in xml_files:
    if not re.search(r"discovery-server-\d+\.xml$", path) or path not in parsed:
        continue
    for r in parsed[path].getroot().iterfind(".//d:RemoteServer", NS):
        p = r.get("prefix")
        sid = next((i for i, (pp, _) in servers.items() if pp == p), None)
        check("xml", sid is not None and set(locators(r)) <= set(servers[sid][1]),
              f"{os.path.relpath(path, root)}: remote server {p} {locators(r)} is one of ours")
check("xml", len(servers) >= 2, f"two discovery servers at least (primary + backup): ids {sorted(servers)}")

if os.path.exists(client_xml) and client_xml in parsed:
    rel = os.path.relpath(client_xml, root)
    part = parsed[client_xml].getroot().find(".//d:participant", NS)
    check("xml", part is not None and part.get("profile_name") == "cstr_participant",
          f"{rel}: the participant profile is 'cstr_participant' (the services ask for it)")
    check("xml", part.findtext(".//d:discoveryProtocol", "", NS).strip() == "CLIENT", f"{rel}: discoveryProtocol CLIENT")
    check("xml", part.findtext("d:rtps/d:useBuiltinTransports", "", NS).strip() == "false", f"{rel}: UDPv4 only")
    listed = {r.get("prefix"): set(locators(r)) for r in part.iterfind(".//d:RemoteServer", NS)}
    want = {p: set(l) for p, l in servers.values()}
    check("xml", listed == want, f"{rel}: lists every discovery server with its address", f"client {listed}\nservers {want}")
    same = endpoint_part(read(client_xml)) == endpoint_part(read(base_xml))
    check("xml", same, f"{rel}: endpoint profiles identical to deploy/qos/cstr_qos.xml's",
          "run scripts/check_deploy.sh --sync to copy them")

# ------------------------------------------------------------------------------------------------
# env files
# ------------------------------------------------------------------------------------------------
def parse_env(path):
    env, bad = {}, []
    for n, line in enumerate(read(path).splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#") or s.startswith(";"):
            continue
        m = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*)=(.*)", s)
        if not m:
            bad.append(f"line {n}: {line}")
            continue
        v = m.group(2)
        if len(v) >= 2 and v[0] == v[-1] and v[0] in "\"'":
            v = v[1:-1]
        env[m.group(1)] = v
    return env, bad


env_dir = os.path.join(deploy, "systemd", "env")
envs = {}
for f in sorted(os.listdir(env_dir)) if os.path.isdir(env_dir) else []:
    if not f.endswith(".env"):
        continue
    path = os.path.join(env_dir, f)
    env, bad = parse_env(path)
    envs[f] = env
    rel = os.path.relpath(path, root)
    check("env", not bad, f"{rel}: KEY=VALUE lines", "\n".join(bad))
    d = env.get("CSTR_DOMAIN", "")
    check("env", d.isdigit() and 0 <= int(d) <= 232, f"{rel}: CSTR_DOMAIN = {d!r} in 0..232")
    prof = env.get("FASTRTPS_DEFAULT_PROFILES_FILE", "")
    rp = repo_path(prof)
    ok = os.path.isfile(rp) and "<useBuiltinTransports>false</useBuiltinTransports>" in read(rp)
    check("env", ok, f"{rel}: FASTRTPS_DEFAULT_PROFILES_FILE = {prof} is a UDP-only profiles file of the repository")
    rds = env.get("ROS_DISCOVERY_SERVER")
    if "cstr_qos_client.xml" in prof:
        check("env", rds is None, f"{rel}: no ROS_DISCOVERY_SERVER with the discovery-client profile")
    else:
        entries = (rds or "").split(";")
        problems = []
        for i, e in enumerate(entries):
            if e == "":
                continue
            m = re.fullmatch(r"([0-9.]+):(\d+)", e)
            if not m:
                problems.append(f"entry {i} '{e}' is not IPv4:port")
            elif i not in servers:
                problems.append(f"entry {i} '{e}': no deploy/discovery/discovery-server-{i}.xml")
            elif (m.group(1), int(m.group(2))) not in servers[i][1]:
                problems.append(f"entry {i} '{e}': server {i} listens on {servers[i][1]}")
        check("env", rds and not problems and len([e for e in entries if e]) >= 2,
              f"{rel}: ROS_DISCOVERY_SERVER = {rds!r} names the discovery servers by id", "\n".join(problems))
    if "CSTR_DISCOVERY_ID" in env:
        i = env["CSTR_DISCOVERY_ID"]
        check("env", i.isdigit() and int(i) in servers, f"{rel}: CSTR_DISCOVERY_ID = {i} has its discovery-server-{i}.xml")
if envs:
    for key in ("CSTR_DOMAIN", "ROS_DISCOVERY_SERVER"):
        vals = {e.get(key) for e in envs.values()}
        check("env", len(vals) == 1, f"every host has the same {key}: {sorted(map(str, vals))}")
    ids = sorted(int(e["CSTR_DISCOVERY_ID"]) for e in envs.values() if "CSTR_DISCOVERY_ID" in e)
    check("env", ids == sorted(servers), f"each discovery server runs on one host: ids {ids}")
else:
    check("env", False, "deploy/systemd/env/*.env: none found")

# ------------------------------------------------------------------------------------------------
# systemd units. `systemd-analyze verify` covers the syntax: sections and keys, every value's
# format (Type, Restart, RestartSec, WatchdogSec...), and ExecStart being an absolute path to an
# executable. What follows it is the project's policy, which no tool knows.
# ------------------------------------------------------------------------------------------------
sd_dir = os.path.join(deploy, "systemd")
units = sorted(f for f in os.listdir(sd_dir) if f.endswith(".service")) if os.path.isdir(sd_dir) else []
expected_units = ["cstr-plant.service", "cstr-controller@.service", "cstr-supervisor.service",
                  "cstr-historian.service", "cstr-discovery.service"]
for u in expected_units:
    check("systemd", u in units, f"deploy/systemd/{u} exists")

have_bins = all(os.access(os.path.join(bin_dir, e), os.X_OK) for e in EXES)
analyze = shutil.which("systemd-analyze")
if check("systemd", analyze, "systemd-analyze is installed (Debian package systemd)"):
    # It resolves every ExecStart: the units are copied to a temporary directory with the deployed
    # path (/opt/cstr/build/bin) pointed at --bin, or at stubs when nothing is built (it only
    # checks that the file is executable, it never runs it). The template is instantiated twice.
    with tempfile.TemporaryDirectory() as tmp:
        stubs = os.path.join(tmp, "bin")
        os.makedirs(stubs)
        target = bin_dir if have_bins else stubs
        if not have_bins:
            for e in EXES:
                p = os.path.join(stubs, e)
                with open(p, "w") as f:
                    f.write("#!/bin/sh\n")
                os.chmod(p, 0o755)
        names = []
        for u in units:
            text = read(os.path.join(sd_dir, u)).replace("/opt/cstr/build/bin/", target + "/")
            if not shutil.which("fastdds"):
                text = text.replace("/usr/bin/fastdds", "/bin/true")
            insts = [u.replace("@.", f"@{i}.") for i in CONTROLLER_INSTANCES] if "@." in u else [u]
            for n in insts:
                with open(os.path.join(tmp, n), "w") as f:
                    f.write(text)
                names.append(os.path.join(tmp, n))
        # Warnings ("Unknown key", "Failed to parse") leave the exit code 0: any output fails.
        r = subprocess.run([analyze, "verify", "--man=no", "--generators=no", *names],
                           capture_output=True, text=True, cwd=tmp)
        outp = (r.stdout + r.stderr).replace(tmp + "/", "")
        how = "against the built executables" if have_bins else "(executables stubbed: none built in " + bin_dir + ")"
        check("systemd", r.returncode == 0 and not outp.strip(),
              f"systemd-analyze verify of {len(names)} units {how}", outp)

for u in units:
    path = os.path.join(sd_dir, u)
    # Only to read the values the policy below is about; systemd-analyze judged the syntax.
    cp = configparser.ConfigParser(strict=False, interpolation=None, delimiters=("=",), comment_prefixes=("#", ";"),
                                   empty_lines_in_values=False)
    cp.optionxform = str
    try:
        cp.read_string(read(path))
    except configparser.Error as e:
        check("systemd", False, f"{u}: parses", e)
        continue
    g = lambda s, k: cp.get(s, k, fallback="")
    after, wants = g("Unit", "After").split(), g("Unit", "Wants").split()
    check("systemd", "network-online.target" in after and "network-online.target" in wants,
          f"{u}: Wants= and After= network-online.target")
    if u != "cstr-discovery.service":
        check("systemd", "cstr-discovery.service" in after, f"{u}: After=cstr-discovery.service (discovery server first)")
    restart = g("Service", "Restart")
    check("systemd", restart in ("always", "on-failure"), f"{u}: Restart={restart}")
    check("systemd", g("Service", "RestartSec") != "", f"{u}: RestartSec={g('Service', 'RestartSec')} (not the 100 ms default)")
    check("systemd", g("Service", "EnvironmentFile") == "/etc/cstr/cstr.env", f"{u}: EnvironmentFile=/etc/cstr/cstr.env")
    check("systemd", g("Service", "User") not in ("", "root"), f"{u}: runs as User={g('Service', 'User')}, not root")
    check("systemd", "multi-user.target" in g("Install", "WantedBy").split(), f"{u}: WantedBy=multi-user.target")
    exe = g("Service", "ExecStart").split()
    if not exe:
        check("systemd", False, f"{u}: ExecStart")
        continue
    if u == "cstr-discovery.service":
        xml = next((a for a in exe if a.endswith(".xml")), "")
        ok = all(os.path.isfile(repo_path(xml.replace("${CSTR_DISCOVERY_ID}", str(i)))) for i in servers)
        check("systemd", "${CSTR_DISCOVERY_ID}" in " ".join(exe) and ok,
              f"{u}: runs discovery-server-<CSTR_DISCOVERY_ID>.xml, one per server id {sorted(servers)}")
        continue
    # Health (docs/operations.md): the services tell READY=1 and ping the watchdog from their loop.
    check("systemd", g("Service", "Type") == "notify" and g("Service", "NotifyAccess") in ("", "main"),
          f"{u}: Type=notify (READY=1 from the loop thread), NotifyAccess=main")
    wd = re.fullmatch(r"(\d+)(s|min)?", g("Service", "WatchdogSec"))
    check("systemd", wd is not None and 1 <= int(wd.group(1)) * (60 if wd.group(2) == "min" else 1) <= 60,
          f"{u}: WatchdogSec={g('Service', 'WatchdogSec')} (1..60 s: a stuck loop thread is restarted)")
    name = os.path.basename(exe[0])
    check("systemd", name in EXES and exe[0].startswith("/opt/cstr/build/bin/"),
          f"{u}: runs {exe[0]} (a project executable at its built path)")
    check("systemd", "--domain" in exe and exe[exe.index("--domain") + 1] == "${CSTR_DOMAIN}",
          f"{u}: --domain ${{CSTR_DOMAIN}} from the environment file")
    if "--config" in exe:
        cfg = exe[exe.index("--config") + 1]
        cfgs = [cfg.replace("%i", i) for i in CONTROLLER_INSTANCES] if "%i" in cfg else [cfg]
        missing = [c for c in cfgs if not os.path.isfile(repo_path(c))]
        check("systemd", not missing, f"{u}: --config {cfg} has its example in deploy/config/", "missing: " + " ".join(missing))
    else:
        check("systemd", False, f"{u}: --config FILE")

# ------------------------------------------------------------------------------------------------
# Dockerfile
# ------------------------------------------------------------------------------------------------
dockerfile = os.path.join(deploy, "docker", "Dockerfile")
if os.path.isfile(dockerfile):
    hadolint = shutil.which("hadolint")
    if hadolint:
        r = subprocess.run([hadolint, "--ignore", "DL3008", dockerfile], capture_output=True, text=True)
        check("docker", r.returncode == 0, "hadolint (DL3008 ignored: Debian's versions come from the release)",
              r.stdout + r.stderr)
    else:
        print("note     hadolint not installed (not in Debian 12): the rule checker below applies its rules")
    # Instructions, with continuation lines joined.
    instrs, cur, line_no = [], "", 0
    for n, line in enumerate(read(dockerfile).splitlines(), 1):
        s = line.strip()
        if not cur and (not s or s.startswith("#")):
            continue
        if not cur:
            line_no = n
        if cur and s.startswith("#"):
            continue
        cur += (" " if cur else "") + s.rstrip("\\").strip()
        if not s.endswith("\\"):
            kw, _, arg = cur.partition(" ")
            instrs.append((line_no, kw.upper(), arg.strip()))
            cur = ""
    stages, shell_pipefail, users = [], False, []
    problems = {k: [] for k in ("DL3000", "DL3003", "DL3004", "DL3006", "DL3007", "DL3009", "DL3014", "DL3015",
                                "DL3020", "DL3025", "DL4006")}
    apt_packages, copies = [], []
    for n, kw, arg in instrs:
        if kw == "FROM":
            image = arg.split()[0]
            stages.append({"image": image, "line": n, "runs": []})
            shell_pipefail = False
            if ":" not in image and "@" not in image and image != "scratch":
                problems["DL3006"].append(f"line {n}: {image} has no tag")
            if image.endswith(":latest"):
                problems["DL3007"].append(f"line {n}: {image}")
        elif kw == "SHELL":
            shell_pipefail = "pipefail" in arg
        elif kw == "WORKDIR":
            if not arg.startswith("/") and not arg.startswith("$"):
                problems["DL3000"].append(f"line {n}: WORKDIR {arg}")
        elif kw == "USER":
            users.append((len(stages), arg))
        elif kw == "ADD":
            if not re.match(r"(https?://|\S+\.(tar|tgz|tar\.\w+)\s)", arg):
                problems["DL3020"].append(f"line {n}: ADD {arg} (use COPY)")
        elif kw == "COPY":
            copies.append((n, arg))
        elif kw in ("CMD", "ENTRYPOINT"):
            if not arg.startswith("["):
                problems["DL3025"].append(f"line {n}: {kw} {arg}")
        elif kw == "RUN":
            stages[-1]["runs"].append(arg)
            if re.search(r"(^|[;&|]\s*)cd\s", arg):
                problems["DL3003"].append(f"line {n}: cd in RUN (use WORKDIR)")
            if re.search(r"\bsudo\b", arg):
                problems["DL3004"].append(f"line {n}: sudo")
            if re.search(r"[^|]\|[^|]", arg) and not shell_pipefail:
                problems["DL4006"].append(f"line {n}: a pipe without SHELL [... -o pipefail ...]")
            uses_apt = re.search(r"apt-get (update|install)|scripts/setup\.sh", arg)
            if uses_apt and "rm -rf /var/lib/apt/lists" not in arg:
                problems["DL3009"].append(f"line {n}: the apt lists are not deleted in the same RUN")
            for m in re.finditer(r"apt-get install ([^&;|]*)", arg):
                opts = m.group(1)
                if not re.search(r"(^|\s)(-y|--yes|-qq?y|--assume-yes)\b", opts) and "-y" not in opts.split():
                    problems["DL3014"].append(f"line {n}: apt-get install without -y")
                if "--no-install-recommends" not in opts:
                    problems["DL3015"].append(f"line {n}: apt-get install without --no-install-recommends")
                apt_packages += [w for w in opts.split() if not w.startswith("-") and "=" not in w]
    if users and users[-1][0] == len(stages):
        last_user = users[-1][1]
    else:
        last_user = "root"
    check("docker", last_user not in ("root", "0"), f"DL3002 the last stage runs as USER {last_user}, not root")
    for rule, probs in problems.items():
        check("docker", not probs, f"{rule} {'ok' if not probs else ''}".strip(), "\n".join(probs))
    check("docker", stages and all(re.fullmatch(r"debian:12(-slim)?", s["image"]) for s in stages),
          f"every stage is Debian 12: {[s['image'] for s in stages]}")
    check("docker", stages and any("scripts/setup.sh" in r for r in stages[0]["runs"]),
          "the build stage installs scripts/setup.sh's packages (the developers' and CI's list)")
    check("docker", stages and any("cmake --build" in r for r in stages[0]["runs"]), "the build stage builds the services")
    missing = []
    for n, arg in copies:
        parts = [p for p in arg.split() if not p.startswith("--")]
        if "--from=" in arg:
            continue
        for src in parts[:-1]:
            if not os.path.exists(os.path.join(root, src)):
                missing.append(f"line {n}: {src}")
    check("docker", not missing, "every COPY source exists in the repository", "\n".join(missing))
    ignore = os.path.join(deploy, "docker", "Dockerfile.dockerignore")
    check("docker", os.path.isfile(ignore) and re.search(r"^build", read(ignore), re.M),
          "Dockerfile.dockerignore keeps the build trees out of the context")
    if have_bins:
        libs = set()
        for e in EXES:
            r = subprocess.run(["ldd", os.path.join(bin_dir, e)], capture_output=True, text=True)
            for line in r.stdout.splitlines():
                m = re.search(r"=>\s+(/\S+)", line)
                if m and not m.group(1).startswith(os.path.realpath(os.path.join(bin_dir, ".."))) \
                        and not m.group(1).startswith(root):
                    libs.add(m.group(1))
        pkgs, unknown = set(), []
        for lib in sorted(libs):
            for cand in (lib, os.path.realpath(lib)):
                r = subprocess.run(["dpkg", "-S", cand], capture_output=True, text=True)
                if r.returncode == 0:
                    pkgs.add(r.stdout.split(":")[0])
                    break
            else:
                unknown.append(lib)
        essential = {"libc6", "libgcc-s1", "libstdc++6", "zlib1g"}  # in debian:12-slim already
        essential |= {"libasan8", "libubsan1", "libtsan2"}  # sanitizer builds only, never shipped
        runtime = set(apt_packages)
        lacking = sorted(pkgs - runtime - essential)
        check("docker", not lacking and not unknown,
              f"the runtime stage installs the packages of the {len(libs)} shared libraries the executables load",
              "missing: " + " ".join(lacking + unknown))
    else:
        print(f"note     no executables in {bin_dir}: the runtime library check is skipped")
    check("docker", "fastdds-tools" in apt_packages, "the runtime stage has fastdds-tools (the discovery server)")
else:
    check("docker", False, "deploy/docker/Dockerfile exists")

# ------------------------------------------------------------------------------------------------
# compose
# ------------------------------------------------------------------------------------------------
compose = os.path.join(deploy, "docker", "compose.yaml")
try:
    import yaml
except ImportError:
    yaml = None
    check("compose", False, "python3-yaml is installed (apt-get install python3-yaml)")
if yaml and os.path.isfile(compose):
    try:
        doc = yaml.safe_load(read(compose))
        check("compose", isinstance(doc, dict), "deploy/docker/compose.yaml parses")
    except yaml.YAMLError as e:
        doc = None
        check("compose", False, "deploy/docker/compose.yaml parses", e)
    if isinstance(doc, dict):
        svcs = doc.get("services") or {}
        want = {"plant", "controller-pid", "controller-hybrid", "supervisor", "historian"}
        check("compose", want <= set(svcs), f"services {sorted(want)} are there")
        ds, ds_names = {}, set()
        for name, s in svcs.items():
            cmd = s.get("command") or []
            if isinstance(cmd, str):
                cmd = cmd.split()
            if cmd[:2] == ["fastdds", "discovery"] or (cmd and cmd[0] == "fast-discovery-server") or \
                    (cmd[:3] == ["env", "-u", "FASTRTPS_DEFAULT_PROFILES_FILE"]):
                a = cmd
                i = int(a[a.index("-i") + 1]) if "-i" in a else 0
                p = int(a[a.index("-p") + 1]) if "-p" in a else 11811
                ip = a[a.index("-l") + 1] if "-l" in a else None
                addr = None
                for net in (s.get("networks") or {}).values() if isinstance(s.get("networks"), dict) else []:
                    addr = (net or {}).get("ipv4_address", addr)
                check("compose", ip == addr and addr, f"{name}: discovery server id {i} listens on its fixed address {addr}:{p}")
                ds[i] = (addr, p)
                ds_names.add(name)
        check("compose", len(ds) >= 2, f"two discovery servers at least (ids {sorted(ds)})")
        subnets = []
        for n in (doc.get("networks") or {}).values():
            for c in ((n or {}).get("ipam") or {}).get("config") or []:
                subnets.append(ipaddress.ip_network(c["subnet"]))
        for i, (addr, _) in ds.items():
            check("compose", any(ipaddress.ip_address(addr) in sn for sn in subnets),
                  f"discovery server {i} address {addr} lies in the network's subnet {[str(s) for s in subnets]}")
        declared_vols = set((doc.get("volumes") or {}).keys())
        for name, s in svcs.items():
            check("compose", s.get("restart") in ("always", "on-failure", "unless-stopped"),
                  f"{name}: restart: {s.get('restart')}")
            check("compose", s.get("image") or s.get("build"), f"{name}: has an image or a build")
            check("compose", s.get("network_mode") != "host", f"{name}: not network_mode host")
            if "build" in s:
                b = s["build"]
                ctx = os.path.normpath(os.path.join(os.path.dirname(compose), b.get("context", ".")))
                df = os.path.join(ctx, b.get("dockerfile", "Dockerfile"))
                check("compose", os.path.isfile(df), f"{name}: build {os.path.relpath(df, root)} exists")
            for v in s.get("volumes") or []:
                src = v.split(":")[0] if isinstance(v, str) else v.get("source")
                if src and not src.startswith((".", "/")):
                    check("compose", src in declared_vols, f"{name}: volume {src} is declared")
            cmd = s.get("command") or []
            if isinstance(cmd, str):
                cmd = cmd.split()
            if not cmd or cmd[0] not in EXES:
                continue
            env = s.get("environment") or {}
            if isinstance(env, list):
                env = dict(e.split("=", 1) for e in env)
            prof = env.get("FASTRTPS_DEFAULT_PROFILES_FILE", "")
            udp = os.path.isfile(repo_path(prof)) and "<useBuiltinTransports>false</useBuiltinTransports>" in read(repo_path(prof))
            check("compose", udp or s.get("ipc") == "host",
                  f"{name}: UDP-only profiles ({os.path.basename(prof)}) or ipc: host for shared memory")
            entries = str(env.get("ROS_DISCOVERY_SERVER", "")).split(";")
            got = {i: tuple(e.rsplit(":", 1)) for i, e in enumerate(entries) if e}
            got = {i: (a, int(p)) for i, (a, p) in got.items()}
            check("compose", got == ds, f"{name}: ROS_DISCOVERY_SERVER lists the discovery servers by id", f"{got} != {ds}")
            if "--config" in cmd:
                cfg = cmd[cmd.index("--config") + 1]
                check("compose", os.path.isfile(repo_path(cfg)), f"{name}: --config {cfg} exists in deploy/config/")
            # Health (docs/operations.md): the loop thread rewrites --health-file; the check tests its age.
            hf = cmd[cmd.index("--health-file") + 1] if "--health-file" in cmd else ""
            hc = s.get("healthcheck") or {}
            test = hc.get("test") or []
            test = " ".join(test) if isinstance(test, list) else str(test)
            check("compose", hf and hf in test and "stat" in test,
                  f"{name}: --health-file FILE, and a healthcheck that tests that file's age", f"{hf!r} / {test!r}")
            deps = s.get("depends_on") or []
            check("compose", ds_names <= set(deps), f"{name}: depends_on the discovery servers {sorted(ds_names)}")
elif yaml:
    check("compose", False, "deploy/docker/compose.yaml exists")

# ------------------------------------------------------------------------------------------------
# shell scripts
# ------------------------------------------------------------------------------------------------
sc = shutil.which("shellcheck")
scripts = [os.path.join(root, p) for p in ("scripts/multihost.sh", "scripts/lib/netns.sh", "scripts/check_configs.sh", "scripts/check_deploy.sh",
                                           "tests/multihost/run_multihost.sh") if os.path.isfile(os.path.join(root, p))]
if sc:
    r = subprocess.run([sc, "-e", "SC2317", *scripts], capture_output=True, text=True)
    check("shell", r.returncode == 0, f"shellcheck of {len(scripts)} deployment scripts", r.stdout + r.stderr)
else:
    print("note     shellcheck not installed: the scripts are not linted")

failed = [r for r in results if not r[1]]
print(f"check_deploy: {len(results) - len(failed)} of {len(results)} checks passed")
sys.exit(1 if failed else 0)
