// Fault injection with real processes.
//  - kill -9 and restart of the controllers, the supervisor and the historian during a live run,
//    many times: the plant never stops (its sample sequence never breaks); per fault the take-over
//    time, the input bump and the samples missing in the historian.
//  - network faults between the plant and the controllers, in two network namespaces the test
//    creates and removes itself (veth pair on a private /30, UDPv4 only): a cut link puts the plant
//    into fail-safe within the deadline and restoring it resumes bumplessly; delay and loss within
//    the QoS are survived. Without CAP_NET_ADMIN these tests skip and say why.
// Short by default (CI); scripts/fault_soak.sh runs the same tests for many cycles
// (CSTR_FAULT_CYCLES) and collects every figure (CSTR_FAULT_REPORT, one CSV line per fault).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <linux/if_tun.h>
#include <net/if.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <future>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <set>
#include <sstream>

#include "harness.hpp"
#include "probe.hpp"

using namespace std::chrono_literals;
using cstr::test::Probe;
using cstr::test::Process;
namespace fs = std::filesystem;

namespace {

int envInt(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v && *v ? std::max(1, std::atoi(v)) : fallback;
}

std::string readFile(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// One line per fault for the soak report (docs/reliability.md is written from these).
void report(const std::string& kind, int cycle, double takeover_ms, double bump, size_t failsafe_samples,
            long probe_missing, long historian_missing) {
  std::printf(
      "fault %-22s #%-3d take-over %8.1f ms  bump %+.6f 1/min  fail-safe samples %zu  missing: probe %ld, "
      "historian %ld\n",
      kind.c_str(), cycle, takeover_ms, bump, failsafe_samples, probe_missing, historian_missing);
  if (const char* path = std::getenv("CSTR_FAULT_REPORT"); path && *path) {
    // The kind is quoted: network kinds carry commas ("best-effort, deadline 3 periods").
    std::string quoted = "\"";
    for (char c : kind) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
    quoted += '"';
    std::ofstream f(path, std::ios::app);
    f << quoted << ',' << cycle << ',' << takeover_ms << ',' << bump << ',' << failsafe_samples << ',' << probe_missing
      << ',' << historian_missing << '\n';
  }
}

bool sequenceUnbroken(const std::vector<cstr::msg::Measurement>& ms, uint64_t& gap_after) {
  for (size_t i = 1; i < ms.size(); ++i)
    if (ms[i].seq() != ms[i - 1].seq() + 1) {
      gap_after = ms[i - 1].seq();
      return false;
    }
  return true;
}

// ---------------------------------------------------------------------------------------------
// kill -9 / restart of every service
// ---------------------------------------------------------------------------------------------

class Faults : public cstr::test::ServiceFixture {};

const std::map<std::string, std::vector<std::string>> kControllers{
    {"pid", {"--id", "pid", "--algorithm", "pid", "--priority", "10"}},
    {"hybrid",
     {"--id", "hybrid", "--algorithm", "hybrid", "--priority", "5", "--set", "switching=sat", "--set", "phi=0.5"}},
};

// Columns of a historian table, through its own export (the CSV header names the columns).
// Fields are plain numbers and names here: no quoting to undo.
std::vector<std::vector<std::string>> historianColumns(const std::string& db, const std::string& table,
                                                       const std::vector<std::string>& names, std::string& error) {
  const auto r = cstr::test::run("cstr-historian", {"export", "--db", db, "--topic", table, "--csv", "-"});
  std::vector<std::vector<std::string>> rows;
  if (r.exit_code != 0) {
    error = "cstr-historian export --topic " + table + " failed (" + std::to_string(r.exit_code) + "): " + r.error;
    return rows;
  }
  std::istringstream in(r.output);
  std::string line;
  if (!std::getline(in, line)) return rows;
  std::vector<int> cols(names.size(), -1);
  {
    std::istringstream h(line);
    std::string name;
    for (int i = 0; std::getline(h, name, ','); ++i)
      for (size_t k = 0; k < names.size(); ++k)
        if (name == names[k]) cols[k] = i;
  }
  for (size_t k = 0; k < names.size(); ++k)
    if (cols[k] < 0) {
      error = "no " + names[k] + " column in: " + line;
      return rows;
    }
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::istringstream l(line);
    for (std::string cell; std::getline(l, cell, ',');) cells.push_back(cell);
    std::vector<std::string> row;
    for (int c : cols) row.push_back(c < static_cast<int>(cells.size()) ? cells[c] : "");
    rows.push_back(std::move(row));
  }
  return rows;
}

// The plant's sample indices the historian stored, and the one offset from a sample index to
// its DDS sequence number (the numbering of the historian's gaps; the plant counts from 0, DDS
// from 1), or -1 if the rows disagree.
std::set<uint64_t> historianSeqs(const std::string& db, int64_t& dds_offset, std::string& error) {
  std::set<uint64_t> seqs;
  std::set<int64_t> offsets;
  for (const auto& row : historianColumns(db, "measurement", {"seq", "dds_seq"}, error)) {
    seqs.insert(std::stoull(row[0]));
    offsets.insert(std::stoll(row[1]) - std::stoll(row[0]));
  }
  dds_offset = offsets.size() == 1 ? *offsets.begin() : -1;
  return seqs;
}

// The measurement gaps the historian recorded itself: DDS sequence numbers [first, last], kind.
struct Gap {
  uint64_t first = 0;
  uint64_t last = 0;
  std::string kind;
};
std::vector<Gap> historianMeasurementGaps(const std::string& db, std::string& error) {
  std::vector<Gap> gaps;
  for (const auto& row : historianColumns(db, "gap", {"topic", "first_missing", "last_missing", "kind"}, error))
    if (row[0] == cstr::dds::topic::kMeasurement) gaps.push_back({std::stoull(row[1]), std::stoull(row[2]), row[3]});
  return gaps;
}

struct Window {
  int64_t from_ns = 0;
  int64_t to_ns = 0;
};

// Where each sample the probe saw, from the historian's first stored one to its last, went
// missing in the historian. Inside an outage the historian recorded itself after a restart
// (from the batch the kill lost to the first sample the restarted one received, its discovery of
// the plant included) is expected; a missing sample in a "loss" gap was lost while it ran, one in
// no gap at all was lost silently.
struct HistorianAccount {
  long in_outage = 0;
  long lost_while_running = 0;
  long silent = 0;
  long around_controller_faults = 0;     // of the last two: within a controller fault's window
  std::vector<uint64_t> silent_samples;  // the first 10
};
HistorianAccount accountForMissingSamples(const std::vector<cstr::msg::Measurement>& seen,
                                          const std::set<uint64_t>& stored, int64_t dds_offset,
                                          const std::vector<Gap>& gaps, const std::vector<Window>& controller_faults) {
  HistorianAccount a;
  if (stored.empty()) return a;
  for (const auto& m : seen) {
    if (m.seq() < *stored.begin() || m.seq() > *stored.rbegin() || stored.count(m.seq())) continue;
    const Gap* recorded = nullptr;
    const uint64_t dds_seq = m.seq() + static_cast<uint64_t>(dds_offset);
    for (const auto& g : gaps)
      if (dds_seq >= g.first && dds_seq <= g.last) recorded = &g;
    const bool outage = recorded != nullptr && recorded->kind == "outage";
    a.in_outage += outage;
    a.lost_while_running += recorded != nullptr && !outage;
    a.silent += recorded == nullptr;
    if (recorded == nullptr && a.silent_samples.size() < 10) a.silent_samples.push_back(m.seq());
    if (!outage)
      for (const auto& w : controller_faults)
        if (m.wall_time_ns() >= w.from_ns && m.wall_time_ns() <= w.to_ns) ++a.around_controller_faults;
  }
  return a;
}

// A controller that hears the plant while the plant cannot hear it: Fast DDS 2.9.1 now and then
// never completes the key exchange of that pair (docs/reliability.md, "A key exchange that never
// completes"), shown here by the test fault that puts the first command writer on a topic no plant
// reads. The controller makes its participant anew after the pairing grace, once, says so in an
// event, and the plant then applies its commands.
TEST_F(Faults, AControllerThePlantCannotHearMakesItsParticipantAnewAndIsApplied) {
  constexpr double kGrace = 4.0;
  Probe probe(domain_);
  Process plant("cstr-plant", args({"--setpoint", "1.15"}));
  Process pid("cstr-controller", args({"--id", "pid", "--algorithm", "pid", "--priority", "10", "--fault-unpaired",
                                       "commands", "--pairing-grace", "4"}));
  Process supervisor("cstr-supervisor", args({"--initial-controller", "pid"}));
  ASSERT_TRUE(cstr::test::waitFor([&] { return !probe.measurements().empty(); }, 30s)) << plant.log();
  const auto heard = std::chrono::steady_clock::now();
  auto underPid = [&] {
    const auto ms = probe.measurements();
    if (ms.size() < 50) return false;
    for (size_t i = ms.size() - 50; i < ms.size(); ++i)
      if (ms[i].applied_controller() != "pid" || ms[i].mode() != cstr::msg::PLANT_NORMAL) return false;
    return true;
  };
  ASSERT_TRUE(cstr::test::waitFor(underPid, 45s)) << pid.log() << plant.log();
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - heard).count();
  auto rejoins = [&] {
    std::vector<cstr::msg::Event> out;
    for (const auto& e : probe.events())
      if (e.code() == "controller.rejoined" && e.source() == "pid") out.push_back(e);
    return out;
  };
  ASSERT_TRUE(cstr::test::waitFor([&] { return !rejoins().empty(); }, 10s)) << pid.log();
  const auto first = rejoins().front();
  EXPECT_EQ(first.severity(), cstr::msg::SEVERITY_WARNING);
  EXPECT_NE(first.text().find("command reader has not matched our command writer"), std::string::npos) << first.text();
  // Not before the grace, and well before the 20 s after which an operator (or a test's
  // harness) would start it anew by hand.
  EXPECT_GE(took, kGrace);
  EXPECT_LT(took, 20.0) << pid.log();
  // Paired now: no second rejoin over twice the doubled grace.
  EXPECT_FALSE(cstr::test::waitFor([&] { return rejoins().size() > 1; }, std::chrono::seconds(16))) << pid.log();
  EXPECT_TRUE(underPid());
  std::printf("the plant applied pid %.2f s after pid first heard it (pairing grace %.0f s); 1 rejoin: %s\n", took,
              kGrace, first.text().c_str());
}

TEST_F(Faults, KillAndRestartEveryServiceDuringALiveRun) {
  const int controller_cycles = envInt("CSTR_FAULT_CYCLES", 4);
  const int supervisor_cycles = std::max(1, controller_cycles / 2);
  const int historian_cycles = std::max(1, controller_cycles / 2);
  const bool with_supervisor = fs::exists(cstr::test::bin("cstr-supervisor"));
  const bool with_historian = fs::exists(cstr::test::bin("cstr-historian"));
  const std::string db = cstr::test::tempDir() + "/faults.db";
  fs::remove(db);

  Probe probe(domain_);
  Process plant("cstr-plant", args({"--setpoint", "1.15"}));
  std::map<std::string, std::optional<Process>> controllers;
  for (const auto& [id, extra] : kControllers) controllers[id].emplace("cstr-controller", args(extra));
  std::optional<Process> supervisor;
  if (with_supervisor) supervisor.emplace("cstr-supervisor", args({}));
  std::optional<Process> historian;
  auto startHistorian = [&] {
    historian.emplace("cstr-historian", std::vector<std::string>{"record", "--db", db, "--domain",
                                                                 std::to_string(domain_), "--log-level", "info"});
  };
  if (with_historian) startHistorian();

  auto last = [&] {
    cstr::msg::Measurement m;
    probe.lastMeasurement(m);
    return m;
  };
  auto samplesAfter = [&](size_t n) {
    const auto at = probe.measurements().size();
    return cstr::test::waitFor([&] { return probe.measurements().size() >= at + n; }, 30s);
  };
  auto lastStatus = [&](const std::string& id, cstr::msg::ControllerStatus& out) {
    const auto ss = probe.statuses();
    for (auto it = ss.rbegin(); it != ss.rend(); ++it)
      if (it->controller_id() == id) {
        out = *it;
        return true;
      }
    return false;
  };
  // The loop is settled when the owner is confirmed active by the supervisor (strength above every
  // standby priority), so a restarted controller cannot take ownership back.
  auto settled = [&](std::string& owner) {
    owner = last().applied_controller();
    if (owner.empty() || last().mode() != cstr::msg::PLANT_NORMAL) return false;
    if (!with_supervisor) return true;
    cstr::msg::ControllerStatus s;
    return lastStatus(owner, s) && s.role() == cstr::msg::ROLE_ACTIVE && s.strength() >= 1000;
  };
  std::string owner;
  ASSERT_TRUE(cstr::test::waitFor([&] { return settled(owner); }, 60s)) << plant.log();
  ASSERT_TRUE(samplesAfter(100));

  std::vector<Window> controller_faults;
  int cycle_c = 0, cycle_s = 0, cycle_h = 0;
  // Interleave: controller, (supervisor), controller, (historian), ...
  for (int step = 0; step < controller_cycles + supervisor_cycles + historian_cycles; ++step) {
    const int phase = step % 4;
    if ((phase == 1 && cycle_s < supervisor_cycles && with_supervisor) ||
        (phase == 3 && cycle_h < historian_cycles && with_historian)) {
      // Supervisor or historian: nobody needs either for control.
      const bool is_sup = phase == 1;
      const std::string kind = is_sup ? "supervisor.kill9" : "historian.kill9";
      const int cycle = is_sup ? ++cycle_s : ++cycle_h;
      const std::string owner_before = last().applied_controller();
      const auto from = probe.measurements().size();
      (is_sup ? supervisor : historian)->kill9();
      ASSERT_TRUE(samplesAfter(100));
      const int64_t t_restart = cstr::dds::wallNowNs();
      const size_t events_before = probe.events().size();
      if (is_sup) supervisor.emplace("cstr-supervisor", args({}));
      else startHistorian();
      const std::string code = is_sup ? "supervisor.recovered" : "historian.started";
      ASSERT_TRUE(cstr::test::waitFor(
          [&] {
            const auto es = probe.events();
            for (size_t i = events_before; i < es.size(); ++i)
              if (es[i].code() == code) return true;
            return false;
          },
          30s))
          << kind << ": no " << code << " after the restart\n"
          << (is_sup ? supervisor->log() : historian->log());
      ASSERT_TRUE(samplesAfter(50));
      const auto ms = probe.measurements();
      size_t failsafe = 0;
      size_t changed = 0;
      for (size_t i = from; i < ms.size(); ++i) {
        const bool held = ms[i].mode() == cstr::msg::PLANT_FAILSAFE;
        failsafe += held;
        changed += !held && ms[i].applied_controller() != owner_before;
      }
      // Neither service may move the loop: it must end with the owner it had. A slow host (seen
      // under ASan while the historian restarts) can let the owner's 20 ms liveliness lease
      // lapse, and exclusive ownership then applies the standby for a sample or two and returns:
      // that is the lease doing its job, bounded here, not a change of hands.
      std::string owner_after;
      for (size_t i = ms.size(); i > from && owner_after.empty(); --i)
        if (ms[i - 1].mode() != cstr::msg::PLANT_FAILSAFE) owner_after = ms[i - 1].applied_controller();
      EXPECT_EQ(owner_after, owner_before) << kind << ": the loop changed hands";
      if (owner_after != owner_before)
        for (size_t i = events_before; i < probe.events().size(); ++i)
          std::printf("  event %s %s: %s\n", probe.events()[i].source().c_str(), probe.events()[i].code().c_str(),
                      probe.events()[i].text().c_str());
      EXPECT_LE(changed, 3u) << kind << ": " << changed << " samples applied from another controller";
      // Brief holds happen on a loaded machine whatever is killed (the deadline is 30 ms of
      // wall time); the supervisor or the historian must not add a long one.
      EXPECT_LT(failsafe, (ms.size() - from) / 5) << kind << " disturbed the loop";
      // kill -9 also loses the batch not yet committed: up to --commit-ms (200 ms) of samples
      // received before the kill; the restarted historian records it all as an "outage" gap
      // (docs/historian.md), which the check at the end reads back.
      const double back_ms = static_cast<double>(cstr::dds::wallNowNs() - t_restart) / 1e6;
      report(kind, cycle, back_ms, 0.0, failsafe, 0, -1);
      continue;
    }
    if (cycle_c >= controller_cycles) continue;
    const int cycle = ++cycle_c;
    // Controller: kill -9 the one in charge; its standby must take over by ownership.
    ASSERT_TRUE(cstr::test::waitFor([&] { return settled(owner); }, 30s)) << "cycle " << cycle << ": not settled";
    const std::string victim = owner;
    const std::string heir = victim == "pid" ? "hybrid" : "pid";
    const auto from = probe.measurements().size();
    const int64_t t_kill = cstr::dds::wallNowNs();
    controllers[victim]->kill9();
    ASSERT_TRUE(cstr::test::waitFor([&] { return last().applied_controller() == heir; }, 10s))
        << "cycle " << cycle << ": " << heir << " did not take over\n"
        << plant.log();
    ASSERT_TRUE(samplesAfter(20));
    auto ms = probe.measurements();
    size_t first = 0;
    size_t failsafe = 0;
    for (size_t i = from; i < ms.size(); ++i) {
      failsafe += ms[i].mode() == cstr::msg::PLANT_FAILSAFE;
      if (ms[i].applied_controller() == heir && ms[i].wall_time_ns() > t_kill) {
        first = i;
        break;
      }
    }
    ASSERT_GT(first, 0u);
    const double takeover_ms = static_cast<double>(ms[first].wall_time_ns() - t_kill) / 1e6;
    const double bump = ms[first].u_applied() - ms[first - 1].u_applied();
    EXPECT_LT(takeover_ms, 500.0) << "cycle " << cycle;
    EXPECT_LT(std::abs(bump), 0.05) << "cycle " << cycle;
    // Restart the victim: it comes back as a standby and does not take the loop back.
    const int64_t t_restart = cstr::dds::wallNowNs();
    controllers[victim].emplace("cstr-controller", args(kControllers.at(victim)));
    ASSERT_TRUE(cstr::test::waitFor(
        [&] {
          cstr::msg::ControllerStatus s;
          return lastStatus(victim, s) && s.wall_time_ns() > t_restart && s.commands_sent() > 10;
        },
        30s))
        << "cycle " << cycle << ": restarted " << victim << " does not answer\n"
        << controllers[victim]->log();
    ASSERT_TRUE(samplesAfter(30));
    if (with_supervisor) {
      EXPECT_EQ(last().applied_controller(), heir) << "restarted " << victim << " took the loop back";
    }
    controller_faults.push_back({t_kill - 1'000'000'000, ms[first].wall_time_ns() + 1'000'000'000});
    report("controller.kill9(" + victim + ")", cycle, takeover_ms, bump, failsafe, 0, -1);
  }

  // The plant never stopped: one unbroken sample sequence over the whole run.
  const auto all = probe.measurements();
  size_t held = 0;
  for (const auto& m : all) held += m.mode() == cstr::msg::PLANT_FAILSAFE;
  std::printf("run: %zu samples, %zu in fail-safe (%.2f %%), %d controller, %d supervisor, %d historian faults\n",
              all.size(), held, 100.0 * static_cast<double>(held) / static_cast<double>(all.size()), cycle_c, cycle_s,
              cycle_h);
  uint64_t gap = 0;
  EXPECT_TRUE(sequenceUnbroken(all, gap)) << "plant sample sequence broke after " << gap;
  EXPECT_TRUE(plant.running());

  if (with_historian) {
    EXPECT_EQ(historian->stop(), 0) << historian->log();
    std::string error;
    int64_t dds_offset = -1;
    const auto seqs = historianSeqs(db, dds_offset, error);
    ASSERT_TRUE(error.empty()) << error;
    ASSERT_GE(dds_offset, 0) << "one plant writer: sample index and DDS sequence number differ by a constant";
    ASSERT_FALSE(seqs.empty());
    const auto gaps = historianMeasurementGaps(db, error);
    ASSERT_TRUE(error.empty()) << error;
    const auto a = accountForMissingSamples(all, seqs, dds_offset, gaps, controller_faults);
    for (const uint64_t seq : a.silent_samples)
      std::printf("  missing with no gap recorded: sample %lu\n", static_cast<unsigned long>(seq));
    if (a.silent > 0)
      for (const auto& g : gaps)
        std::printf("  gap %s, DDS seq %lu..%lu\n", g.kind.c_str(), static_cast<unsigned long>(g.first),
                    static_cast<unsigned long>(g.last));
    size_t outages = 0;
    for (const auto& g : gaps)
      if (g.kind == "outage")
        report("historian.missing", static_cast<int>(++outages), 0.0, 0.0, 0, 0,
               static_cast<long>(g.last - g.first + 1));
    std::printf(
        "historian: %zu samples recorded, %ld missing in its %zu recorded outages (%d kills), %ld lost while "
        "it ran, %ld lost silently, %ld of those around controller faults\n",
        seqs.size(), a.in_outage, outages, cycle_h, a.lost_while_running, a.silent, a.around_controller_faults);
    EXPECT_EQ(a.lost_while_running, 0) << "samples lost in the historian while it was running";
    EXPECT_EQ(a.silent, 0) << "samples missing in the historian with no gap recorded";
    EXPECT_LE(outages, static_cast<size_t>(cycle_h)) << "an outage the kills do not explain";
  }
}

// ---------------------------------------------------------------------------------------------
// Network faults in network namespaces
// ---------------------------------------------------------------------------------------------

int sh(const std::string& command) {
  const int rc = std::system((command + " >/dev/null 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : 128;
}

// scripts/lib/netns.sh, the namespace helper scripts/multihost.sh uses too.
std::string netnsScript(const std::string& args) {
  return "bash " + std::string(CSTR_SOURCE_DIR) + "/scripts/lib/netns.sh " + args;
}

// Why network-namespace tests cannot run here, or "" if they can.
std::string netnsUnavailable() {
  static const std::string why = [] {
    const std::string probe = "cstr-cap-" + std::to_string(getpid());
    const std::string err = "/tmp/" + probe + ".err";
    const int rc = std::system((netnsScript("probe " + probe) + " >" + err + " 2>&1").c_str());
    const std::string out = readFile(err);
    fs::remove(err);
    return rc == 0 ? std::string() : out;
  }();
  return why;
}

// Namespaces of earlier runs (cstr-<pid>-...) whose test process died before its destructors ran.
void removeStaleNamespaces() { sh(netnsScript("clean-stale cstr-")); }

// Two namespaces joined by a veth pair on a private /30: `plant` (10.203.0.1, iface "vp") and
// `ctrl` (10.203.0.2, iface "vc"), multicast routed over the veth (discovery). Removed in the
// destructor, also when the test fails; namespaces are private, so the addresses collide with
// nothing.
class NetnsPair {
 public:
  NetnsPair() {
    static int n = 0;
    const std::string tag = std::to_string(getpid()) + "-" + std::to_string(n++);
    plant = "cstr-" + tag + "-p";
    ctrl = "cstr-" + tag + "-c";
    ok_ = sh(netnsScript("add " + plant)) == 0 && sh(netnsScript("add " + ctrl)) == 0 &&
          sh(netnsScript("veth " + plant + " vp 10.203.0.1/30 " + ctrl + " vc 10.203.0.2/30")) == 0 && up();
  }
  ~NetnsPair() { sh(netnsScript("del " + plant + " " + ctrl)); }
  NetnsPair(const NetnsPair&) = delete;
  NetnsPair& operator=(const NetnsPair&) = delete;

  [[nodiscard]] bool ok() const noexcept { return ok_; }
  static bool ns(const std::string& name, const std::string& command) {
    return sh("ip netns exec " + name + " " + command) == 0;
  }
  /// Cuts the link: the controllers' end goes down (the plant's end loses carrier).
  bool cut() { return ns(ctrl, "ip link set vc down"); }
  /// Restores the link and the routes the kernel dropped with it.
  bool up() {
    return ns(plant, "ip link set vp up") && ns(ctrl, "ip link set vc up") &&
           ns(plant, "ip route replace 224.0.0.0/4 dev vp") && ns(ctrl, "ip route replace 224.0.0.0/4 dev vc") &&
           (routes_ ? routes_() : true);
  }
  void setRouteHook(std::function<bool()> f) { routes_ = std::move(f); }

  std::string plant, ctrl;

 private:
  bool ok_ = false;
  std::function<bool()> routes_;
};

// A child process in a network namespace, owned like harness Process: SIGKILL and reaped in the
// destructor. Output goes to a log file in the test's temp dir.
class NsProcess {
 public:
  NsProcess(const std::string& netns, const std::string& name, const std::vector<std::string>& args) {
    static int n = 0;
    log_ = cstr::test::tempDir() + "/" + name + "-ns-" + std::to_string(n++) + ".log";
    const std::string path = cstr::test::bin(name);
    std::vector<std::string> all{path};
    all.insert(all.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    const int out = open(log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int nsfd = open(("/var/run/netns/" + netns).c_str(), O_RDONLY | O_CLOEXEC);
    pid_ = fork();
    if (pid_ == 0) {
      if (nsfd < 0 || setns(nsfd, CLONE_NEWNET) != 0) _exit(126);
      dup2(out, 1);
      dup2(out, 2);
      setpgid(0, 0);
      execv(path.c_str(), argv.data());
      _exit(127);
    }
    close(out);
    if (nsfd >= 0) close(nsfd);
  }
  ~NsProcess() {
    if (pid_ > 0 && !reaped_) {
      ::kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  NsProcess(const NsProcess&) = delete;
  NsProcess& operator=(const NsProcess&) = delete;
  bool running() {
    if (pid_ <= 0 || reaped_) return false;
    if (waitpid(pid_, nullptr, WNOHANG) == pid_) reaped_ = true;
    return !reaped_;
  }
  [[nodiscard]] std::string log() const { return readFile(log_); }

 private:
  pid_t pid_ = -1;
  bool reaped_ = false;
  std::string log_;
};

// Runs f() on a thread that first joins network namespace `netns`; threads f starts (Fast DDS's
// receive and event threads) inherit it. Returns f's result.
template <class F>
auto inNamespace(const std::string& netns, F f) -> decltype(f()) {
  using R = decltype(f());
  std::packaged_task<R()> task([&]() -> R {
    const int fd = open(("/var/run/netns/" + netns).c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0 || setns(fd, CLONE_NEWNET) != 0) throw std::runtime_error("setns " + netns + " failed");
    close(fd);
    return f();
  });
  auto result = task.get_future();
  std::thread(std::move(task)).join();
  return result.get();
}

// Delay and loss on the link, in user space: this kernel has no sch_netem (tc qdisc ... netem
// is refused), so each namespace routes its unicast traffic to the other through a TUN device
// whose packets this thread holds for `delay` and drops with probability `loss` before writing
// them back; the kernel then forwards them out of the veth (policy route: packets arriving from
// the TUN device go out of the veth). Multicast (SPDP discovery) bypasses it. Where netem exists,
// `tc qdisc add dev vc root netem delay D loss P` is the same experiment.
class LinkImpairment {
 public:
  explicit LinkImpairment(NetnsPair& net) : net_(net) {
    const bool routed = NetnsPair::ns(net.plant, "ip tuntap add dev tq mode tun") &&
                        NetnsPair::ns(net.ctrl, "ip tuntap add dev tq mode tun") &&
                        NetnsPair::ns(net.plant, "ip link set tq up") && NetnsPair::ns(net.ctrl, "ip link set tq up") &&
                        NetnsPair::ns(net.plant,
                                      "sysctl -qw net.ipv4.ip_forward=1 net.ipv4.conf.all.rp_filter=0 "
                                      "net.ipv4.conf.tq.rp_filter=0 net.ipv4.conf.tq.accept_local=1") &&
                        NetnsPair::ns(net.ctrl,
                                      "sysctl -qw net.ipv4.ip_forward=1 net.ipv4.conf.all.rp_filter=0 "
                                      "net.ipv4.conf.tq.rp_filter=0 net.ipv4.conf.tq.accept_local=1") &&
                        NetnsPair::ns(net.plant, "ip rule add iif tq lookup 100") &&
                        NetnsPair::ns(net.ctrl, "ip rule add iif tq lookup 100") && routes();
    if (!routed) {
      error_ = "could not set up the TUN detour (ip tuntap / ip rule / sysctl)";
      return;
    }
    net.setRouteHook([this] { return routes(); });
    fd_[0] = openTun(net.plant);
    fd_[1] = openTun(net.ctrl);
    if (fd_[0] < 0 || fd_[1] < 0) {
      error_ = "could not open /dev/net/tun in the namespaces: " + std::string(std::strerror(errno));
      return;
    }
    thread_ = std::thread([this] { loop(); });
  }
  ~LinkImpairment() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    for (int fd : fd_)
      if (fd >= 0) close(fd);
    net_.setRouteHook({});
  }
  LinkImpairment(const LinkImpairment&) = delete;
  LinkImpairment& operator=(const LinkImpairment&) = delete;

  [[nodiscard]] const std::string& error() const noexcept { return error_; }
  /// Delay each way; loss of the packets plant -> controllers and controllers -> plant.
  void set(std::chrono::microseconds delay, double loss_to_ctrl, double loss_to_plant) {
    delay_us_ = delay.count();
    loss_ppm_[0] = static_cast<long>(loss_to_ctrl * 1e6);
    loss_ppm_[1] = static_cast<long>(loss_to_plant * 1e6);
  }
  struct Counters {
    long packets = 0;
    long dropped = 0;
  };
  Counters counters() const { return {packets_.load(), dropped_.load()}; }

 private:
  bool routes() {
    // Unicast to the other end goes to the TUN device; what comes back from it goes out of vp/vc.
    return NetnsPair::ns(net_.plant, "ip route replace 10.203.0.2/32 dev tq src 10.203.0.1") &&
           NetnsPair::ns(net_.plant, "ip route replace 10.203.0.2/32 dev vp table 100") &&
           NetnsPair::ns(net_.ctrl, "ip route replace 10.203.0.1/32 dev tq src 10.203.0.2") &&
           NetnsPair::ns(net_.ctrl, "ip route replace 10.203.0.1/32 dev vc table 100");
  }
  static int openTun(const std::string& netns) {
    return inNamespace(netns, [] {
      const int fd = open("/dev/net/tun", O_RDWR | O_CLOEXEC | O_NONBLOCK);
      if (fd < 0) return -1;
      ifreq ifr{};
      ifr.ifr_flags = IFF_TUN | IFF_NO_PI;
      std::strncpy(ifr.ifr_name, "tq", IFNAMSIZ - 1);
      if (ioctl(fd, TUNSETIFF, &ifr) != 0) {
        close(fd);
        return -1;
      }
      return fd;
    });
  }
  void loop() {
    using Clock = std::chrono::steady_clock;
    struct Held {
      Clock::time_point due;
      std::vector<char> bytes;
    };
    std::deque<Held> held[2];
    std::mt19937 rng(12345);  // reproducible loss pattern
    std::uniform_int_distribution<long> ppm(0, 999'999);
    std::vector<char> buf(65536);
    while (!stop_) {
      const auto now = Clock::now();
      int timeout_ms = 5;
      for (int side = 0; side < 2; ++side) {
        while (!held[side].empty() && held[side].front().due <= now) {
          [[maybe_unused]] auto w = write(fd_[side], held[side].front().bytes.data(), held[side].front().bytes.size());
          held[side].pop_front();
        }
        if (!held[side].empty()) {
          const auto wait = std::chrono::duration_cast<std::chrono::milliseconds>(held[side].front().due - now).count();
          timeout_ms = std::clamp(static_cast<int>(wait), 0, timeout_ms);
        }
      }
      pollfd p[2] = {{fd_[0], POLLIN, 0}, {fd_[1], POLLIN, 0}};
      if (poll(p, 2, timeout_ms) <= 0) continue;
      for (int side = 0; side < 2; ++side) {
        if (!(p[side].revents & POLLIN)) continue;
        while (true) {
          const ssize_t n = read(fd_[side], buf.data(), buf.size());
          if (n <= 0) break;
          ++packets_;
          if (ppm(rng) < loss_ppm_[side].load()) {
            ++dropped_;
            continue;
          }
          held[side].push_back({Clock::now() + std::chrono::microseconds(delay_us_.load()),
                                std::vector<char>(buf.begin(), buf.begin() + n)});
        }
      }
    }
  }
  NetnsPair& net_;
  std::string error_;
  int fd_[2] = {-1, -1};
  std::atomic<long> delay_us_{0};
  std::atomic<long> loss_ppm_[2] = {0, 0};
  std::atomic<long> packets_{0};
  std::atomic<long> dropped_{0};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

class NetFaults : public Faults {
 protected:
  void SetUp() override {
    if (const auto why = netnsUnavailable(); !why.empty()) GTEST_SKIP() << why;
    removeStaleNamespaces();
    Faults::SetUp();
  }
  std::vector<std::string> udp(std::vector<std::string> extra) const {
    auto a = args(std::move(extra));
    a.insert(a.end(), {"--qos", std::string(CSTR_SOURCE_DIR) + "/deploy/qos/cstr_qos.xml"});
    return a;
  }
};

// The loop runs across the namespaces: plant in one, controller in the other, UDPv4 only; the
// probe records inside the plant's namespace, so it sees every sample whatever the link does.
struct NetLoop {
  NetLoop(NetnsPair& net, const std::vector<std::string>& plant_args, const std::vector<std::string>& pid_args,
          int domain)
      : probe(inNamespace(net.plant, [&] { return std::make_unique<Probe>(domain); })),
        plant(net.plant, "cstr-plant", plant_args),
        pid(net.ctrl, "cstr-controller", pid_args) {}
  cstr::msg::Measurement last() {
    cstr::msg::Measurement m;
    probe->lastMeasurement(m);
    return m;
  }
  bool samplesAfter(size_t n, std::chrono::milliseconds timeout = 30s) {
    const auto at = probe->measurements().size();
    return cstr::test::waitFor([&] { return probe->measurements().size() >= at + n; }, timeout);
  }
  std::unique_ptr<Probe> probe;
  NsProcess plant;
  NsProcess pid;
};

TEST_F(NetFaults, CutLinkFailSafeWithinDeadlineAndBumplessRecovery) {
  NetnsPair net;
  ASSERT_TRUE(net.ok()) << "could not build the namespaces and the veth pair";
  NetLoop loop(net, udp({"--setpoint", "1.15"}), udp(kControllers.at("pid")), domain_);
  ASSERT_TRUE(cstr::test::waitFor([&] { return loop.last().applied_controller() == "pid"; }, 60s))
      << "no loop across the namespaces\n"
      << loop.plant.log() << loop.pid.log();
  ASSERT_TRUE(loop.samplesAfter(100));
  // Shorter than the participant lease (3 s): endpoints stay matched. Longer: they are removed
  // and discovered again after the link returns.
  int cycle = 0;
  for (const auto cut_for : {1500ms, 5000ms}) {
    ++cycle;
    const auto from = loop.probe->measurements().size();
    const int64_t t_cut = cstr::dds::wallNowNs();  // before `ip link set down` runs: an upper bound
    ASSERT_TRUE(net.cut());
    ASSERT_TRUE(cstr::test::waitFor([&] { return loop.last().mode() == cstr::msg::PLANT_FAILSAFE; }, 5s))
        << loop.plant.log();
    const int64_t t_failsafe_seen = cstr::dds::wallNowNs();
    // Hold the cut (waiting on the plant's samples, which keep coming in its namespace).
    ASSERT_TRUE(loop.samplesAfter(static_cast<size_t>(cut_for.count() / 10)));
    const int64_t t_up = cstr::dds::wallNowNs();
    ASSERT_TRUE(net.up());
    ASSERT_TRUE(cstr::test::waitFor([&] { return loop.last().mode() == cstr::msg::PLANT_NORMAL; }, 30s))
        << "no recovery after the link came back\n"
        << loop.plant.log() << loop.pid.log();
    ASSERT_TRUE(loop.samplesAfter(50));
    const auto ms = loop.probe->measurements();
    size_t enter = 0, exit = 0;
    for (size_t i = from; i < ms.size(); ++i) {
      if (!enter && ms[i].mode() == cstr::msg::PLANT_FAILSAFE) enter = i;
      if (enter && !exit && i > enter && ms[i].mode() == cstr::msg::PLANT_NORMAL) exit = i;
    }
    ASSERT_GT(enter, 0u);
    ASSERT_GT(exit, enter);
    const double to_failsafe_ms = static_cast<double>(ms[enter].wall_time_ns() - t_cut) / 1e6;
    // The last command that got through: where applied_command_seq stopped advancing.
    size_t last_cmd = enter - 1;
    while (last_cmd > from && ms[last_cmd - 1].applied_command_seq() == ms[enter - 1].applied_command_seq()) --last_cmd;
    const double after_last_command_ms =
        static_cast<double>(ms[enter].wall_time_ns() - ms[last_cmd].wall_time_ns()) / 1e6;
    const double to_resume_ms = static_cast<double>(ms[exit].wall_time_ns() - t_up) / 1e6;
    const double bump = ms[exit].u_applied() - ms[exit - 1].u_applied();
    // Held input while cut.
    for (size_t i = enter; i < exit; ++i)
      EXPECT_EQ(ms[i].u_applied(), ms[enter].u_applied()) << "sample " << ms[i].seq();
    std::printf(
        "link cut %lld ms: fail-safe %.1f ms after the last command got through (deadline 30 ms), %.1f ms "
        "after `ip link set down` was started; control back %.1f ms after the link, bump %+.6f 1/min, %zu "
        "samples held\n",
        static_cast<long long>(cut_for.count()), after_last_command_ms, to_failsafe_ms, to_resume_ms, bump,
        exit - enter);
    report("net.cut(" + std::to_string(cut_for.count()) + "ms)", cycle, after_last_command_ms, bump, exit - enter, 0,
           -1);
    // Deadline 3 periods (30 ms), noticed on the next tick (10 ms); a loaded 2-core machine adds
    // scheduling delay. The bound from the start of the `ip` command includes starting it.
    EXPECT_LT(after_last_command_ms, 100.0);
    EXPECT_LT(to_failsafe_ms, 1000.0);
    (void)t_failsafe_seen;
    EXPECT_LT(std::abs(bump), 0.05) << "recovery was not bumpless";
  }
  uint64_t gap = 0;
  EXPECT_TRUE(sequenceUnbroken(loop.probe->measurements(), gap)) << "plant sequence broke after " << gap;
  EXPECT_TRUE(loop.plant.running());
}

struct Impairment {
  const char* name;
  std::chrono::microseconds delay;
  double loss_to_ctrl;
  double loss_to_plant;
};

struct ImpairmentOutcome {
  size_t failsafe = 0;
  size_t episodes = 0;
  size_t owner_lost = 0;
  double worst_bump = 0.0;          // the largest |u(k) - u(k-1)| at a resume
  double old_share = 0.0;           // the share of applied answers at least two samples old
  double u_min = 0.0, u_max = 0.0;  // the applied input's range [1/min]
  double u_variation = 0.0;         // sum of |u(k) - u(k-1)| [1/min]: how much the input moved
};

// Runs the loop across the namespaces through the TUN detour with `qos`, applies each impairment
// for 800 samples and reports what the plant did. Checks what holds whatever the QoS: the plant
// never stops, nobody else is applied, each fail-safe hold ends without a bump.
std::vector<ImpairmentOutcome> runImpaired(NetnsPair& net, LinkImpairment& link, const std::vector<std::string>& plant,
                                           const std::vector<std::string>& pid, int domain,
                                           const std::vector<Impairment>& cases, const std::string& label) {
  std::vector<ImpairmentOutcome> out;
  NetLoop loop(net, plant, pid, domain);
  if (!cstr::test::waitFor([&] { return loop.last().applied_controller() == "pid"; }, 60s)) {
    ADD_FAILURE() << "no loop across the namespaces through the TUN detour\n" << loop.plant.log() << loop.pid.log();
    return out;
  }
  EXPECT_TRUE(loop.samplesAfter(100));
  int cycle = 0;
  for (const auto& c : cases) {
    ++cycle;
    const auto from = loop.probe->measurements().size();
    const auto before = link.counters();
    link.set(c.delay, c.loss_to_ctrl, c.loss_to_plant);
    EXPECT_TRUE(loop.samplesAfter(800)) << c.name;
    link.set(0us, 0.0, 0.0);
    EXPECT_TRUE(cstr::test::waitFor([&] { return loop.last().mode() == cstr::msg::PLANT_NORMAL; }, 10s)) << c.name;
    const auto after = link.counters();
    const auto ms = loop.probe->measurements();
    ImpairmentOutcome o;
    std::map<uint64_t, size_t> age;  // seq - applied_command_seq
    if (ms.size() <= from + 50) {
      ADD_FAILURE() << c.name << ": only " << ms.size() - from << " samples";
      continue;
    }
    o.u_min = o.u_max = ms[from + 50].u_applied();
    for (size_t i = from + 50; i < from + 800 && i < ms.size(); ++i) {  // 50 samples to settle
      const bool held = ms[i].mode() == cstr::msg::PLANT_FAILSAFE;
      o.u_min = std::min(o.u_min, ms[i].u_applied());
      o.u_max = std::max(o.u_max, ms[i].u_applied());
      const double step = std::abs(ms[i].u_applied() - ms[i - 1].u_applied());
      o.u_variation += step;
      o.failsafe += held;
      if (held && ms[i - 1].mode() != cstr::msg::PLANT_FAILSAFE) ++o.episodes;
      if (!held && ms[i - 1].mode() == cstr::msg::PLANT_FAILSAFE) o.worst_bump = std::max(o.worst_bump, step);
      o.owner_lost += !held && ms[i].applied_controller() != "pid";
      if (!held) ++age[ms[i].seq() - ms[i].applied_command_seq()];
    }
    size_t applied = 0, old = 0;
    for (const auto& [k, v] : age) {
      applied += v;
      if (k >= 2) old += v;
    }
    o.old_share = applied ? static_cast<double>(old) / static_cast<double>(applied) : 0.0;
    const long packets = after.packets - before.packets;
    const long dropped = after.dropped - before.dropped;
    std::string ages;
    for (const auto& [k, v] : age) ages += " " + std::to_string(k) + ":" + std::to_string(v);
    std::printf(
        "[%s] %s: %ld packets, %ld dropped (%.1f %%); fail-safe %zu of 750 samples in %zu episode(s), worst "
        "resume bump %.6f; D in [%.3f, %.3f] moving %.3f 1/min in all; "
        "age of the applied command in samples (age:count)%s\n",
        label.c_str(), c.name, packets, dropped,
        packets ? 100.0 * static_cast<double>(dropped) / static_cast<double>(packets) : 0.0, o.failsafe, o.episodes,
        o.worst_bump, o.u_min, o.u_max, o.u_variation, ages.c_str());
    report("net." + label + "(" + c.name + ")", cycle, 0.0, o.worst_bump, o.failsafe, 0, -1);
    EXPECT_EQ(o.owner_lost, 0u) << c.name << ": another writer or none was applied outside fail-safe";
    EXPECT_LT(o.worst_bump, 0.05) << c.name << ": resume step";
    out.push_back(o);
  }
  uint64_t gap = 0;
  EXPECT_TRUE(sequenceUnbroken(loop.probe->measurements(), gap)) << label << ": plant sequence broke after " << gap;
  EXPECT_TRUE(loop.plant.running());
  return out;
}

// The UDP profiles with the control path's readers (the plant's command reader, the controllers'
// measurement reader) BEST_EFFORT; the writers stay RELIABLE, so the historian still gets every
// sample reliably.
std::string bestEffortControlQos() {
  std::string x = readFile(std::string(CSTR_SOURCE_DIR) + "/deploy/qos/cstr_qos.xml");
  for (const char* profile :
       {"<data_reader profile_name=\"command_reader\">", "<data_reader profile_name=\"measurement_reader\">"}) {
    const auto at = x.find(profile);
    if (at == std::string::npos) return "";
    const auto rel = x.find("<reliability><kind>RELIABLE</kind></reliability>", at);
    if (rel == std::string::npos || rel > x.find("</data_reader>", at)) return "";
    x.replace(rel, std::string("<reliability><kind>RELIABLE</kind></reliability>").size(),
              "<reliability><kind>BEST_EFFORT</kind></reliability>");
  }
  const std::string path = cstr::test::tempDir() + "/cstr_qos_best_effort_control.xml";
  std::ofstream(path) << x;
  return path;
}

// Delay: the deadline and the lease bound the time between commands, not their age, so a
// constant delay is survived: the plant applies answers a few samples older and never holds
// (beyond the brief holds a loaded machine causes anyway). Loss: see the second test.
TEST_F(NetFaults, DelayAndLossWithTheDeployedQos) {
  NetnsPair net;
  ASSERT_TRUE(net.ok()) << "could not build the namespaces and the veth pair";
  if (!fs::exists("/dev/net/tun")) GTEST_SKIP() << "no /dev/net/tun: no way to delay or drop packets here";
  LinkImpairment link(net);
  ASSERT_TRUE(link.error().empty()) << link.error();
  const std::vector<Impairment> cases = {{"delay 10 ms each way", 10ms, 0.0, 0.0},
                                         {"loss 5 % plant->controller", 0ms, 0.05, 0.0},
                                         {"loss 5 % controller->plant", 0ms, 0.0, 0.05},
                                         {"delay 5 ms + loss 2 % each way", 5ms, 0.02, 0.02}};
  const auto o =
      runImpaired(net, link, udp({"--setpoint", "1.15"}), udp(kControllers.at("pid")), domain_, cases, "reliable");
  ASSERT_EQ(o.size(), cases.size());
  EXPECT_LE(o[0].failsafe, 15u) << "a constant delay must not make the plant hold";
  // Proof that the delay was in force: 20 ms of round trip make the answers two samples old or
  // more. Not every one: a plant tick the loaded machine runs late lets an answer in one sample
  // early (CI saw 1 of 750).
  EXPECT_GE(o[0].old_share, 0.95) << "10 ms each way: the applied answers are two samples old or more";
  // The control path's writers send a heartbeat every period (dds::controlHeartbeatSeconds), so
  // a lost sample is repaired within the deadline. With Fast DDS's 3 s default, 5 % loss
  // plant->controller held the plant 317 of 750 samples; with it, 1 (docs/reliability.md).
  for (size_t i = 1; i < cases.size(); ++i)
    EXPECT_LE(o[i].failsafe, 38u) << cases[i].name << ": more than 5 % of the samples in fail-safe";
  // A controller that re-based on the applied input while the plant applied its own delayed
  // answers made D chatter over its whole range, 0 to 5 1/min (it moved 540 1/min in all under
  // 10 ms each way). Undelayed, the whole setpoint transient moves it about 2 (cstr-sim).
  for (size_t i = 0; i < cases.size(); ++i)
    EXPECT_LT(o[i].u_variation, 5.0) << cases[i].name << ": the input chatters, D in [" << o[i].u_min << ", "
                                     << o[i].u_max << "]";
}

// With RELIABLE readers on the control path, one lost packet stalls the in-order delivery of
// everything after it until the writer's next heartbeat repairs the gap; the plant holds
// meanwhile. BEST_EFFORT control readers take the next sample instead. A lost packet then still
// leaves a gap of two periods between commands, which the command writers' liveliness lease
// (deadline - 1 period = 2 periods by default) does not absorb; with --deadline-periods 4 the
// lease is 3 periods. The experiment behind the QoS recommendation of docs/reliability.md: run by
// scripts/fault_soak.sh (CSTR_NET_QOS_EXPERIMENT=1), not in CI. Only the properties that hold
// whatever the QoS are asserted; the figures are reported.
TEST_F(NetFaults, LossWithBestEffortControlReaders) {
  if (!std::getenv("CSTR_NET_QOS_EXPERIMENT")) GTEST_SKIP() << "QoS experiment: set CSTR_NET_QOS_EXPERIMENT=1";
  NetnsPair net;
  ASSERT_TRUE(net.ok()) << "could not build the namespaces and the veth pair";
  if (!fs::exists("/dev/net/tun")) GTEST_SKIP() << "no /dev/net/tun: no way to delay or drop packets here";
  LinkImpairment link(net);
  ASSERT_TRUE(link.error().empty()) << link.error();
  const std::string qos = bestEffortControlQos();
  ASSERT_FALSE(qos.empty()) << "cstr_qos.xml has no RELIABLE command_reader / measurement_reader to change";
  const std::vector<Impairment> cases = {{"loss 5 % plant->controller", 0ms, 0.05, 0.0},
                                         {"loss 5 % controller->plant", 0ms, 0.0, 0.05},
                                         {"delay 5 ms + loss 2 % each way", 5ms, 0.02, 0.02}};
  for (const char* periods : {"3", "4"}) {
    auto with = [&](std::vector<std::string> a) {
      a = args(std::move(a));
      a.insert(a.end(), {"--qos", qos, "--deadline-periods", periods});
      return a;
    };
    const auto o = runImpaired(net, link, with({"--setpoint", "1.15"}), with(kControllers.at("pid")), domain_, cases,
                               std::string("best-effort, deadline ") + periods + " periods");
    EXPECT_EQ(o.size(), cases.size());
  }
}

// The deployed profiles (cstr_qos.xml) use UDPv4 only; the benchmark variant with shared memory
// (cstr_qos_shm.xml) differs only in its participant profile.
TEST(QosFiles, VariantsHaveTheDefaultEndpointProfiles) {
  const std::string dir = std::string(CSTR_SOURCE_DIR) + "/deploy/qos/";
  auto endpoints = [](const std::string& text) {
    const auto at = text.find("</participant>");
    return at == std::string::npos ? std::string() : text.substr(at);
  };
  const std::string base = endpoints(readFile(dir + "cstr_qos.xml"));
  const std::string shm = endpoints(readFile(dir + "cstr_qos_shm.xml"));
  ASSERT_FALSE(base.empty());
  EXPECT_EQ(shm, base) << "cstr_qos_shm.xml's endpoint profiles differ from cstr_qos.xml's: copy everything after "
                          "</participant> from cstr_qos.xml";
  EXPECT_NE(readFile(dir + "cstr_qos.xml").find("<useBuiltinTransports>false</useBuiltinTransports>"),
            std::string::npos);
  EXPECT_EQ(readFile(dir + "cstr_qos_shm.xml").find("<useBuiltinTransports>false</useBuiltinTransports>"),
            std::string::npos);
}

}  // namespace
