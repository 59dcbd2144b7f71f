// DDS Security with real processes (deploy/security/, scripts/make_certs.sh): a secured plant and
// controller run the loop; three intruders (no certificate, a certificate of a foreign CA that
// carries a genuine permissions document, a genuine identity with permissions it signed itself)
// can neither read nor write any topic and the plant never applies their commands; and what
// security costs in loop latency. The certificates are made by the script, in the test.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <set>
#include <thread>

#include "cstr/dds/endpoint.hpp"
#include "cstr/dds/requests.hpp"
#include "cstr/dds/writer_directory.hpp"
#include "cstr/dds/topics.hpp"
#include "harness.hpp"
#include "probe.hpp"

using namespace std::chrono_literals;
using cstr::test::Process;
namespace fs = std::filesystem;

namespace {

int shell(const std::string& command) {
  const int rc = std::system(command.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : 128;
}

void copyFile(const fs::path& from, const fs::path& to) {
  fs::copy_file(from, to, fs::copy_options::overwrite_existing);
}

void writeFile(const fs::path& p, const std::string& text) {
  std::ofstream f(p);
  f << text;
}

std::string readFile(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// The security directories of the tests. Each is laid out as ParticipantOptions::security_dir
// expects (identity_ca.pem, NAME_cert.pem, NAME_key.pem, permissions_ca.pem, governance.smime,
// NAME_permissions.smime).
struct Pki {
  fs::path genuine;             // plant, pid, hybrid, supervisor, historian (the test's observer), imc-pid (a
                                // controller the supervisor never names: the insider), mallory (identity only)
  fs::path foreign;             // "pid": certificate of a foreign identity CA + pid's genuine permissions
  fs::path self_signed;         // "mallory": genuine identity; permissions and governance signed by mallory,
                                // trusted through permissions_ca.pem = the identity CA (the one-CA setup)
  fs::path self_signed_strict;  // the same, but with the genuine permissions CA
  fs::path viewer_as_cstrctl;   // "cstrctl": the viewer viewer1's certificate and permissions (reads, writes nothing)
  fs::path ops2_as_cstrctl;     // "cstrctl": a second operator console's certificate (CN=ops2, role cstrctl)
  std::string error;
};

Pki makePki() {
  Pki p;
  const fs::path base = fs::temp_directory_path() / ("cstr-security-" + std::to_string(getpid()));
  fs::remove_all(base);
  fs::create_directories(base);
  const std::string script = std::string(CSTR_SOURCE_DIR) + "/scripts/make_certs.sh";
  // Every domain the harness hands out (20..219) is a live domain here.
  const std::string env = "CSTR_LIVE_DOMAINS=0-230 CSTR_REPLAY_DOMAINS=231-232 ";
  p.genuine = base / "genuine";
  if (shell(env + script + " " + p.genuine.string() +
            " plant pid hybrid supervisor historian controller:imc-pid identity:mallory cstrctl cstr-hmi "
            "viewer:viewer1 cstrctl:ops2 > " +
            (base / "make_certs.log").string() + " 2>&1") != 0) {
    p.error = "make_certs.sh failed: " + readFile(base / "make_certs.log");
    return p;
  }
  // Foreign CA: a whole other PKI issues a certificate with the same subject as the genuine pid.
  const fs::path foreign_pki = base / "foreign-pki";
  if (shell(env + script + " " + foreign_pki.string() + " pid > " + (base / "make_certs_foreign.log").string() +
            " 2>&1") != 0) {
    p.error = "make_certs.sh (foreign) failed: " + readFile(base / "make_certs_foreign.log");
    return p;
  }
  p.foreign = base / "foreign";
  fs::create_directories(p.foreign);
  copyFile(foreign_pki / "identity_ca.pem", p.foreign / "identity_ca.pem");
  copyFile(foreign_pki / "pid_cert.pem", p.foreign / "pid_cert.pem");
  copyFile(foreign_pki / "pid_key.pem", p.foreign / "pid_key.pem");
  copyFile(p.genuine / "permissions_ca.pem", p.foreign / "permissions_ca.pem");
  copyFile(p.genuine / "governance.smime", p.foreign / "governance.smime");
  copyFile(p.genuine / "pid_permissions.smime", p.foreign / "pid_permissions.smime");  // public, copied

  // Self-signed permissions: mallory holds a genuine identity and grants itself everything.
  p.self_signed = base / "self-signed";
  fs::create_directories(p.self_signed);
  for (const char* f : {"identity_ca.pem", "mallory_cert.pem", "mallory_key.pem"})
    copyFile(p.genuine / f, p.self_signed / f);
  copyFile(p.genuine / "identity_ca.pem", p.self_signed / "permissions_ca.pem");
  FILE* pipe = popen(
      ("openssl x509 -in " + (p.genuine / "mallory_cert.pem").string() + " -noout -subject -nameopt RFC2253").c_str(),
      "r");
  char line[512] = {};
  if (pipe == nullptr || std::fgets(line, sizeof line, pipe) == nullptr) {
    p.error = "openssl x509 -subject failed";
    if (pipe) pclose(pipe);
    return p;
  }
  pclose(pipe);
  std::string subject = line;
  subject = subject.substr(subject.find('=') + 1);
  subject.erase(subject.find_last_not_of("\r\n") + 1);
  writeFile(p.self_signed / "mallory_permissions.xml",
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<dds><permissions><grant name=\"mallory\"><subject_name>" +
                subject +
                "</subject_name><validity><not_before>2000-01-01T00:00:00</not_before><not_after>2100-01-01T00:00:00"
                "</not_after></validity><allow_rule><domains><id_range><min>0</min><max>232</max></id_range>"
                "</domains><publish><topics><topic>*</topic></topics></publish><subscribe><topics><topic>*</topic>"
                "</topics></subscribe></allow_rule><default>DENY</default></grant></permissions></dds>\n");
  copyFile(p.genuine / "governance.xml", p.self_signed / "governance.xml");
  const std::string sign = "openssl smime -sign -text -md sha256 -signer " + (p.genuine / "mallory_cert.pem").string() +
                           " -inkey " + (p.genuine / "mallory_key.pem").string();
  if (shell(sign + " -in " + (p.self_signed / "mallory_permissions.xml").string() + " -out " +
            (p.self_signed / "mallory_permissions.smime").string()) != 0 ||
      shell(sign + " -in " + (p.self_signed / "governance.xml").string() + " -out " +
            (p.self_signed / "governance.smime").string()) != 0) {
    p.error = "openssl smime -sign (mallory) failed";
    return p;
  }
  p.self_signed_strict = base / "self-signed-strict";
  fs::create_directories(p.self_signed_strict);
  for (const auto& e : fs::directory_iterator(p.self_signed))
    copyFile(e.path(), p.self_signed_strict / e.path().filename());
  copyFile(p.genuine / "permissions_ca.pem", p.self_signed_strict / "permissions_ca.pem");
  // cstrctl looks for DIR/cstrctl_*: another holder's genuine files under that name.
  auto asCstrctl = [&](const std::string& holder, const fs::path& dir) {
    fs::create_directories(dir);
    for (const char* f : {"identity_ca.pem", "permissions_ca.pem", "governance.smime"})
      copyFile(p.genuine / f, dir / f);
    for (const char* f : {"_cert.pem", "_key.pem", "_permissions.smime"})
      copyFile(p.genuine / (holder + f), dir / (std::string("cstrctl") + f));
  };
  p.viewer_as_cstrctl = base / "viewer-as-cstrctl";
  asCstrctl("viewer1", p.viewer_as_cstrctl);
  p.ops2_as_cstrctl = base / "ops2-as-cstrctl";
  asCstrctl("ops2", p.ops2_as_cstrctl);
  return p;
}

const Pki& pki() {
  static const Pki p = makePki();
  return p;
}

using MeasurementReader = cstr::dds::Reader<cstr::msg::Measurement>;
using CommandReader = cstr::dds::Reader<cstr::msg::Command>;
using CommandWriter = cstr::dds::Writer<cstr::msg::Command>;
using SetpointWriter = cstr::dds::Writer<cstr::msg::Setpoint>;

const cstr::dds::EndpointQos kNoDeadline{.deadline_s = cstr::dds::EndpointQos::kForever};
// The plant's command reader without timing: exclusive ownership like the plant's, so it sees
// what the plant applies.
const cstr::dds::EndpointQos kCommandObserver{
    .deadline_s = cstr::dds::EndpointQos::kForever, .lease_s = cstr::dds::EndpointQos::kForever, .keep_last = 1000};

class Security : public cstr::test::ServiceFixture {
 protected:
  void SetUp() override {
    if (!pki().error.empty()) GTEST_FAIL() << pki().error;
    ServiceFixture::SetUp();
  }
  std::vector<std::string> args(std::vector<std::string> extra, bool secured = true) const {
    if (secured) extra.insert(extra.begin(), {"--security", pki().genuine.string()});
    return ServiceFixture::args(std::move(extra));
  }
  cstr::dds::ParticipantOptions observerOptions(bool secured = true) const {
    // The test watches as the historian: an identity that may read every topic and write none.
    return {domain_, "historian", "", secured ? pki().genuine.string() : ""};
  }
};

// A secured observer inside the test process: every measurement, on its own thread.
class Observer {
 public:
  explicit Observer(const cstr::dds::ParticipantOptions& o)
      : participant_(o),
        reader_(participant_, cstr::dds::topic::kMeasurement, "measurement_reader", &wake_, kNoDeadline),
        thread_([this] { loop(); }) {}
  ~Observer() {
    stop_ = true;
    wake_.notify();
    thread_.join();
  }
  std::vector<cstr::msg::Measurement> measurements() {
    std::lock_guard<std::mutex> l(mutex_);
    return m_;
  }
  bool last(cstr::msg::Measurement& out) {
    std::lock_guard<std::mutex> l(mutex_);
    if (m_.empty()) return false;
    out = m_.back();
    return true;
  }
  bool underController(const std::string& id) {
    cstr::msg::Measurement m;
    return last(m) && m.applied_controller() == id;
  }

 private:
  void loop() {
    cstr::msg::Measurement m;
    while (!stop_) {
      wake_.waitFor(std::chrono::milliseconds(20));
      std::lock_guard<std::mutex> l(mutex_);
      while (reader_.take(m)) m_.push_back(m);
    }
  }
  cstr::dds::Wakeup wake_;
  cstr::dds::Participant participant_;
  MeasurementReader reader_;
  std::mutex mutex_;
  std::vector<cstr::msg::Measurement> m_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

struct AttackResult {
  int reader_matched = 0;
  int command_writer_matched = 0;
  int setpoint_writer_matched = 0;
  size_t measurements_read = 0;
  size_t commands_written = 0;
  std::vector<std::string> refused_locally;  // endpoints the intruder's own access control refused
};

// For `window`: read measurements, write commands (strength above every controller, plausible
// values answering the newest sample) and setpoints, as the participant `o`. An endpoint that the
// intruder's own Fast DDS refuses to create (its permissions do not name the topic) is noted.
AttackResult attack(const cstr::dds::ParticipantOptions& o, Observer& observer, const std::string& who,
                    std::chrono::milliseconds window) {
  cstr::dds::Participant p(o);
  cstr::dds::Wakeup wake;
  AttackResult r;
  std::optional<MeasurementReader> reader;
  std::optional<CommandWriter> commands;
  std::optional<SetpointWriter> setpoints;
  try {
    reader.emplace(p, cstr::dds::topic::kMeasurement, "measurement_reader", &wake, kNoDeadline);
  } catch (const cstr::dds::DdsError&) {
    r.refused_locally.push_back("measurement reader");
  }
  try {
    commands.emplace(p, cstr::dds::topic::kCommand, "command_writer", cstr::dds::EndpointQos{.strength = 1'000'000});
  } catch (const cstr::dds::DdsError&) {
    r.refused_locally.push_back("command writer");
  }
  try {
    setpoints.emplace(p, cstr::dds::topic::kSetpoint, "state_writer");
  } catch (const cstr::dds::DdsError&) {
    r.refused_locally.push_back("setpoint writer");
  }
  cstr::msg::Measurement seen;
  cstr::test::waitFor(
      [&] {
        while (reader && reader->take(seen)) ++r.measurements_read;
        cstr::msg::Measurement m;
        cstr::msg::Command c;
        c.loop_id("R1");
        c.controller_id(who);
        c.u(0.9);
        c.answers_seq(observer.last(m) ? m.seq() : 0);
        c.active(true);
        c.epoch(1'000'000);
        if (commands) commands->write(c);
        ++r.commands_written;
        cstr::msg::Setpoint s;
        s.loop_id("R1");
        s.value(0.8);
        s.requested_by(who);
        if (setpoints) setpoints->write(s);
        return false;  // the whole window, whatever happens
      },
      window);
  r.reader_matched = reader ? reader->status().matched.load() : 0;
  r.command_writer_matched = commands ? commands->status().matched.load() : 0;
  r.setpoint_writer_matched = setpoints ? setpoints->status().matched.load() : 0;
  std::string refused;
  for (const auto& e : r.refused_locally) refused += " " + e;
  std::printf(
      "%s: reader matched %d, command writer matched %d, setpoint writer matched %d, %zu measurements read, "
      "%zu commands written; refused by its own access control:%s\n",
      who.c_str(), r.reader_matched, r.command_writer_matched, r.setpoint_writer_matched, r.measurements_read,
      r.commands_written, refused.empty() ? " none" : refused.c_str());
  return r;
}

void expectLockedOut(const AttackResult& r, Observer& observer, const std::string& who, double setpoint) {
  EXPECT_EQ(r.reader_matched, 0) << who << "'s measurement reader matched the plant";
  EXPECT_EQ(r.measurements_read, 0u) << who << " read measurements";
  EXPECT_EQ(r.command_writer_matched, 0) << who << "'s command writer matched the plant";
  EXPECT_EQ(r.setpoint_writer_matched, 0) << who << "'s setpoint writer matched";
  EXPECT_GT(r.commands_written, 100u);
  const auto ms = observer.measurements();
  ASSERT_FALSE(ms.empty());
  for (const auto& m : ms) {
    ASSERT_NE(m.applied_controller(), who) << "sample " << m.seq() << " integrated " << who << "'s command";
    ASSERT_EQ(m.setpoint(), setpoint) << "sample " << m.seq() << ": the setpoint moved";
  }
  EXPECT_EQ(ms.back().applied_controller(), "pid") << "the genuine controller lost the loop";
}

struct Latency {
  std::vector<double> loop_ms;        // measurement stamp -> answering command received here
  std::vector<double> controller_ms;  // measurement stamp -> command written (one hop + the law)
};

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())))];
}

std::string summary(const std::vector<double>& v) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "p50 %.3f  p90 %.3f  p99 %.3f  max %.3f ms (n = %zu)", percentile(v, 0.5),
                percentile(v, 0.9), percentile(v, 0.99), percentile(v, 1.0), v.size());
  return buf;
}

}  // namespace

TEST_F(Security, SecuredLoopRuns) {
  Observer observer(observerOptions());
  Process plant("cstr-plant", args({"--setpoint", "1.15"}));
  Process pid("cstr-controller", args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}));
  ASSERT_TRUE(cstr::test::waitFor([&] { return observer.underController("pid"); }, 60s)) << plant.log() << pid.log();
  const auto n = observer.measurements().size();
  ASSERT_TRUE(cstr::test::waitFor([&] { return observer.measurements().size() > n + 200; }, 30s));
  const auto ms = observer.measurements();
  for (size_t i = 1; i < ms.size(); ++i) ASSERT_EQ(ms[i].seq(), ms[i - 1].seq() + 1) << "secured sample lost";
  EXPECT_EQ(ms.back().mode(), cstr::msg::PLANT_NORMAL);
  // An observer without security on the same domain sees nothing of it.
  Observer outsider(observerOptions(false));
  EXPECT_FALSE(cstr::test::waitFor([&] { return !outsider.measurements().empty(); }, 3s));
}

TEST_F(Security, ParticipantWithoutCertificateCanNeitherReadNorWrite) {
  Observer observer(observerOptions());
  Process plant("cstr-plant", args({"--setpoint", "1.15"}));
  Process pid("cstr-controller", args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}));
  ASSERT_TRUE(cstr::test::waitFor([&] { return observer.underController("pid"); }, 60s)) << plant.log();
  const auto r = attack({domain_, "intruder", "", ""}, observer, "intruder", 5000ms);
  expectLockedOut(r, observer, "intruder", 1.15);
}

TEST_F(Security, ForeignCaCertificateCanNeitherReadNorWrite) {
  Observer observer(observerOptions());
  Process plant("cstr-plant", args({"--setpoint", "1.15"}));
  Process pid("cstr-controller", args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}));
  ASSERT_TRUE(cstr::test::waitFor([&] { return observer.underController("pid"); }, 60s)) << plant.log();
  // Same subject as the genuine pid and pid's genuine (public) permissions document: only the
  // issuer differs. Its own Fast DDS accepts the set; the plant's authentication does not.
  AttackResult r;
  ASSERT_NO_THROW(r = attack({domain_, "pid", "", pki().foreign.string()}, observer, "pid-forged", 5000ms));
  // pid's permissions allow these two locally: what keeps them out is the plant's side.
  EXPECT_EQ(std::count(r.refused_locally.begin(), r.refused_locally.end(), "command writer"), 0);
  EXPECT_EQ(std::count(r.refused_locally.begin(), r.refused_locally.end(), "measurement reader"), 0);
  expectLockedOut(r, observer, "pid-forged", 1.15);
}

TEST_F(Security, SelfSignedPermissionsCanNeitherReadNorWrite) {
  Observer observer(observerOptions());
  Process plant("cstr-plant", args({"--setpoint", "1.15"}));
  Process pid("cstr-controller", args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}));
  ASSERT_TRUE(cstr::test::waitFor([&] { return observer.underController("pid"); }, 60s)) << plant.log();
  // With the genuine permissions CA, mallory's own participant refuses its self-signed documents.
  EXPECT_THROW(cstr::dds::Participant({domain_, "mallory", "", pki().self_signed_strict.string()}),
               cstr::dds::DdsError);
  // Trusting the identity CA for permissions too (the one-CA set-up), its own Fast DDS accepts
  // them; the plant, whose permissions CA is a different one, does not.
  AttackResult r;
  ASSERT_NO_THROW(r = attack({domain_, "mallory", "", pki().self_signed.string()}, observer, "mallory", 5000ms));
  EXPECT_TRUE(r.refused_locally.empty()) << "mallory's own grant allows everything";
  expectLockedOut(r, observer, "mallory", 1.15);
}

// Loop latency with and without security: from the plant's measurement stamp to the arrival of
// the answering command at a reader like the plant's (the round trip plant -> controller ->
// plant on one clock), and to the controller's write (one hop plus the control law).
TEST_F(Security, LatencyCostOfSecurity) {
  size_t samples = 1000;
  if (const char* n = std::getenv("CSTR_SECURITY_LATENCY_SAMPLES")) samples = std::max<size_t>(100, std::stoul(n));
  auto measure = [&](bool secured) {
    Latency lat;
    cstr::dds::Participant p(observerOptions(secured));
    cstr::dds::Wakeup wake;
    CommandReader commands(p, cstr::dds::topic::kCommand, "command_reader", &wake, kCommandObserver);
    Process plant("cstr-plant", args({"--setpoint", "1.15"}, secured));
    Process pid("cstr-controller", args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}, secured));
    cstr::msg::Command c;
    cstr::dds::SampleMeta info;
    size_t warmup = 0;
    const bool done = cstr::test::waitFor(
        [&] {
          while (commands.take(c, &info)) {
            if (++warmup <= 100) continue;  // discovery and the first writes
            int64_t received = info.reception_ns;
            if (received <= 0) received = cstr::dds::wallNowNs();  // not stamped: take it now
            lat.loop_ms.push_back(static_cast<double>(received - c.measurement_wall_ns()) / 1e6);
            lat.controller_ms.push_back(static_cast<double>(c.wall_time_ns() - c.measurement_wall_ns()) / 1e6);
          }
          return lat.loop_ms.size() >= samples;
        },
        std::chrono::milliseconds(60000 + 50 * static_cast<int64_t>(samples)));
    EXPECT_TRUE(done) << (secured ? "secured" : "unsecured") << ": " << lat.loop_ms.size() << " samples\n"
                      << plant.log() << pid.log();
    return lat;
  };
  const Latency plain = measure(false);
  const Latency secured = measure(true);
  std::printf("loop latency unsecured: %s\n", summary(plain.loop_ms).c_str());
  std::printf("loop latency secured:   %s\n", summary(secured.loop_ms).c_str());
  std::printf("controller hop unsecured: %s\n", summary(plain.controller_ms).c_str());
  std::printf("controller hop secured:   %s\n", summary(secured.controller_ms).c_str());
  std::printf("security cost (p50 loop): %.3f ms\n", percentile(secured.loop_ms, 0.5) - percentile(plain.loop_ms, 0.5));
  // Security must leave the loop well inside its deadline (3 periods = 30 ms).
  EXPECT_LT(percentile(secured.loop_ms, 0.5), 10.0);
}

// Insiders (docs/reliability.md, "Insiders"): a participant that may write commands (a genuine
// controller certificate, or any participant on an unsecured domain) joins as imc-pid, which the
// supervisor never named, and writes plausible commands (u = 3.0, answering the newest sample,
// active, the current epoch) at ownership strength 5000: above everyone, so DDS delivers only its
// commands to the plant. The plant must apply none of them and hold D, and alarm naming the writer.
namespace {

struct InsiderRun {
  std::vector<cstr::msg::Measurement> during;  // measurements while the insider wrote
  std::vector<cstr::msg::Event> events;
  size_t written = 0;
  int matched = 0;
  bool recovered = false;  // pid applied again, in normal mode, after the insider left
};

InsiderRun runInsider(const cstr::dds::ParticipantOptions& observer, const cstr::dds::ParticipantOptions& insider,
                      const std::vector<std::string>& plant_args, const std::vector<std::string>& pid_args,
                      const std::vector<std::string>& supervisor_args, const std::string& speaks_as) {
  InsiderRun r;
  cstr::test::Probe probe(observer);
  // One participant after the other, each once the probe has met it: started together, the
  // pairwise handshakes (Fast DDS 2.9 retries none it lost) left the probe without pid's status
  // in one CI run of two.
  Process plant("cstr-plant", plant_args);
  cstr::test::waitFor([&] { return !probe.measurements().empty(); }, 30s);
  Process pid("cstr-controller", pid_args);
  cstr::test::waitFor(
      [&] {
        const auto ss = probe.statuses();
        return std::any_of(ss.begin(), ss.end(), [](const auto& s) { return s.controller_id() == "pid"; });
      },
      30s);
  std::optional<Process> supervisor;
  supervisor.emplace("cstr-supervisor", supervisor_args);
  auto underPid = [&](size_t samples) {
    const auto ms = probe.measurements();
    if (ms.size() < samples) return false;
    for (size_t i = ms.size() - samples; i < ms.size(); ++i)
      if (ms[i].applied_controller() != "pid" || ms[i].mode() != cstr::msg::PLANT_NORMAL) return false;
    return true;
  };
  // pid in charge under the supervisor's epoch: its status reports the named strength.
  auto pidNamed = [&] {
    for (const auto& s : probe.statuses())
      if (s.controller_id() == "pid" && s.epoch() >= 1 && s.role() == cstr::msg::ROLE_ACTIVE) return underPid(100);
    return false;
  };
  bool ready = cstr::test::waitFor(pidNamed, 30s);
  if (!ready) {
    // The key exchange between the supervisor and a peer it authenticated that never completes
    // (docs/reliability.md): a fresh-clone CI run's supervisor listed no controller. Started
    // anew once, as an operator would (docs/operations.md); the log says so.
    std::printf("the supervisor has not named pid in 30 s; starting it anew\n%s\n", supervisor->log().c_str());
    supervisor.reset();
    supervisor.emplace("cstr-supervisor", supervisor_args);
    ready = cstr::test::waitFor(pidNamed, 45s);
  }
  EXPECT_TRUE(ready) << plant.log() << pid.log() << supervisor->log();
  if (!ready) return r;
  size_t before = probe.measurements().size();
  for (int attempt = 0; attempt < 2 && r.written == 0; ++attempt) {
    cstr::dds::Participant p(insider);
    CommandWriter commands(p, cstr::dds::topic::kCommand, "command_writer", cstr::dds::EndpointQos{.strength = 5000});
    cstr::test::waitFor([&] { return commands.status().matched.load() > 0; }, 15s);
    r.matched = commands.status().matched.load();
    // Unmatched: the same lost key exchange, on the insider's side; a new participant, once, as
    // SupervisorClient::connect does.
    if (r.matched == 0 && attempt == 0) continue;
    before = probe.measurements().size();
    cstr::msg::Command c;
    c.loop_id("R1");
    c.controller_id(speaks_as);
    c.u(3.0);
    c.active(true);
    c.epoch(1);
    cstr::test::waitFor(
        [&] {
          cstr::msg::Measurement m;
          if (probe.lastMeasurement(m)) c.answers_seq(m.seq());
          c.wall_time_ns(cstr::dds::wallNowNs());
          commands.write(c);
          ++r.written;
          std::this_thread::sleep_for(5ms);
          return false;  // 3 s, whatever happens
        },
        3s);
  }
  const auto ms = probe.measurements();
  r.during.assign(ms.begin() + static_cast<std::ptrdiff_t>(before), ms.end());
  r.recovered = cstr::test::waitFor([&] { return underPid(100); }, 20s);
  r.events = probe.events();
  EXPECT_TRUE(r.recovered) << plant.log();
  return r;
}

void expectNotSeized(const InsiderRun& r, const std::string& alarm_code, const std::vector<std::string>& alarm_says) {
  EXPECT_GT(r.matched, 0) << "the insider's writer never matched the plant: the test proves nothing";
  EXPECT_GT(r.written, 100u);
  ASSERT_GT(r.during.size(), 100u);
  const double d0 = r.during.front().u_applied();
  size_t applied = 0;
  double bump = 0.0;
  for (const auto& m : r.during) {
    applied += m.applied_controller() == "imc-pid" || m.u_applied() == 3.0;
    bump = std::max(bump, std::abs(m.u_applied() - d0));
  }
  EXPECT_EQ(applied, 0u) << "samples that integrated the insider's command";
  // D is held while only the insider's commands arrive: the held input, or pid's own moves.
  EXPECT_LT(bump, 0.05) << "1/min";
  const cstr::msg::Event* alarm = nullptr;
  for (const auto& e : r.events)
    if (e.code() == alarm_code) alarm = &e;
  ASSERT_NE(alarm, nullptr) << "no " << alarm_code << " event";
  EXPECT_EQ(alarm->severity(), cstr::msg::SEVERITY_ALARM);
  for (const auto& s : alarm_says) EXPECT_NE(alarm->text().find(s), std::string::npos) << alarm->text();
  std::printf("%zu measurements while the insider wrote %zu commands; 0 applied; max |dD| %.4f 1/min; alarm: %s\n",
              r.during.size(), r.written, bump, alarm->text().c_str());
}

}  // namespace

TEST_F(Security, InsiderWithAGenuineControllerCertificateCannotSeizeTheLoop) {
  const auto r =
      runInsider(observerOptions(), {domain_, "imc-pid", "", pki().genuine.string()}, args({"--setpoint", "1.15"}),
                 args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}), args({}), "imc-pid");
  expectNotSeized(r, "command.refused.strength-above-entitlement",
                  {"CN=imc-pid", "as 'imc-pid'", "strength 5000", "epoch 1 (naming 'pid')"});
}

TEST_F(Security, InsiderCannotSeizeAnUnsecuredLoop) {
  const auto r =
      runInsider(observerOptions(false), {domain_, "imc-pid", "", ""}, args({"--setpoint", "1.15"}, false),
                 args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}, false), args({}, false), "imc-pid");
  expectNotSeized(r, "command.refused.strength-above-entitlement", {"as 'imc-pid'", "strength 5000"});
}

TEST_F(Security, InsiderSpeakingAsTheNamedControllerIsRefusedByItsCertificate) {
  // imc-pid's genuine certificate, commands that say they are pid's.
  const auto r =
      runInsider(observerOptions(), {domain_, "imc-pid", "", pki().genuine.string()}, args({"--setpoint", "1.15"}),
                 args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}), args({}), "pid");
  expectNotSeized(r, "command.refused.impersonation", {"CN=imc-pid", "as 'pid'", "does not name that controller"});
}

// Identities (docs/operations.md, "Who did what"): a request names a person and a tool, and under
// security the supervisor holds the tool to the CN of the request writer's certificate. A viewer's
// certificate cannot ask anything at all: DDS refuses its request writer.
namespace {

using nlohmann::json;

struct SecuredLoop {
  SecuredLoop(const std::vector<std::string>& plant_args, const std::vector<std::string>& pid_args,
              const std::vector<std::string>& supervisor_args)
      : plant("cstr-plant", plant_args),
        pid("cstr-controller", pid_args),
        supervisor("cstr-supervisor", supervisor_args) {}
  Process plant, pid, supervisor;
};

}  // namespace

class SecurityIdentity : public Security {
 protected:
  /// cstrctl --json on this test's domain with the security directory `dir`.
  cstr::test::RunResult ctl(const fs::path& dir, std::vector<std::string> a) const {
    a.insert(a.begin(), {"--json", "--security", dir.string(), "--domain", d(), "--timeout", "5"});
    return cstr::test::run("cstrctl", a, 60s);
  }
  json ctlJson(const fs::path& dir, std::vector<std::string> a) const {
    const auto r = ctl(dir, std::move(a));
    json j = json::parse(r.output, nullptr, false);
    return j.is_discarded() ? json() : j;
  }
  bool waitForSupervisor() const {
    return cstr::test::waitFor([&] { return ctlJson(pki().genuine, {"status"}).value("ok", false); }, 60s);
  }
  std::vector<json> events(const std::string& code) const {
    std::vector<json> out;
    const auto r = ctl(pki().genuine, {"events", "--last", "200"});
    const json j = json::parse(r.output, nullptr, false);
    EXPECT_FALSE(j.is_discarded() || !j.contains("body") || !j["body"].contains("events"))
        << "cstrctl events: exit " << r.exit_code << ": " << r.output << r.error;
    if (j.is_discarded() || !j.contains("body") || !j["body"].contains("events")) return out;
    for (const auto& e : j["body"]["events"])
      if (e["code"] == code) out.push_back(e);
    return out;
  }
  SecuredLoop start() const {
    return SecuredLoop(args({"--setpoint", "1.15"}), args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}),
                       args({}));
  }
};

TEST_F(SecurityIdentity, GenuineCstrctlIsRecordedAsItsCertificateWithTheUserAsClaimed) {
  auto loop = start();
  ASSERT_TRUE(waitForSupervisor()) << loop.supervisor.log();
  const auto r = ctl(pki().genuine, {"setpoint", "1.05", "--user", "bob"});
  ASSERT_EQ(r.exit_code, 0) << r.output << r.error << loop.supervisor.log();
  const auto ev = events("setpoint.requested");
  ASSERT_FALSE(ev.empty());
  const std::string text = ev.back()["text"];
  EXPECT_NE(text.find("by bob (claimed) via cstrctl (CN=cstrctl, authenticated)"), std::string::npos) << text;
  std::printf("recorded: %s\n", text.c_str());
  // A second console with a cstrctl certificate of its own: cstrctl names the tool by its
  // certificate's CN, so the record says which console asked.
  const auto second = ctl(pki().ops2_as_cstrctl, {"setpoint", "1.1", "--user", "carol"});
  ASSERT_EQ(second.exit_code, 0) << second.output << second.error;
  const auto again = events("setpoint.requested");
  ASSERT_EQ(again.size(), 2u);
  const std::string second_text = again.back()["text"];
  EXPECT_NE(second_text.find("by carol (claimed) via ops2 (CN=ops2, authenticated)"), std::string::npos) << second_text;
  std::printf("recorded: %s\n", second_text.c_str());
}

TEST_F(SecurityIdentity, ViewerCertificateCanReadTheLoopButItsRequestsNeverReachTheSupervisor) {
  auto loop = start();
  ASSERT_TRUE(waitForSupervisor()) << loop.supervisor.log();
  // It reads: the plant's measurements reach a participant with the viewer's certificate.
  {
    cstr::dds::Participant viewer({domain_, "viewer1", "", pki().genuine.string()});
    cstr::dds::Wakeup wake;
    MeasurementReader reader(viewer, cstr::dds::topic::kMeasurement, "measurement_reader", &wake, kNoDeadline);
    size_t read = 0;
    cstr::msg::Measurement m;
    EXPECT_TRUE(cstr::test::waitFor(
        [&] {
          while (reader.take(m)) ++read;
          return read >= 50;
        },
        20s))
        << read << " measurements read";
    // It cannot even make a request writer: its grant names no topic to publish.
    EXPECT_THROW((cstr::dds::Writer<cstr::msg::Request>(viewer, cstr::dds::topic::kRequest, "request_writer")),
                 cstr::dds::DdsError);
  }
  // cstrctl with the viewer's certificate: a clear error, naming its permissions, and no reply.
  const auto r = ctl(pki().viewer_as_cstrctl, {"setpoint", "1.05"});
  EXPECT_EQ(r.exit_code, 1) << "refused, as a refused request: " << r.output << r.error;
  EXPECT_NE(r.output.find("do not allow writing requests (topic cstr/request)"), std::string::npos)
      << r.output << r.error;
  const auto s = ctl(pki().viewer_as_cstrctl, {"status"});
  EXPECT_EQ(s.exit_code, 1) << s.output;
  // The supervisor never heard of it: no request event, and the plant's setpoint did not move.
  const json status = ctlJson(pki().genuine, {"status"});
  EXPECT_EQ(status["body"]["plant"]["setpoint"].get<double>(), 1.15) << status.dump();
  EXPECT_TRUE(events("setpoint.requested").empty());
  EXPECT_TRUE(events("request.bad").empty());
  EXPECT_TRUE(events("request.refused.forged").empty());
  std::printf("viewer's cstrctl: exit %d: %s\n", r.exit_code, r.output.c_str());
}

TEST_F(SecurityIdentity, ForgedToolIsRefusedAndAlarmedNamingTheWritersGuidAndCertificate) {
  auto loop = start();
  ASSERT_TRUE(waitForSupervisor()) << loop.supervisor.log();
  // A genuine certificate `holder`, writing a request whose tool says `tool`; the writer's GUID
  // and the reply.
  auto forge = [&](const std::string& holder, const std::string& tool, uint64_t id) {
    cstr::dds::Participant p({domain_, holder, "", pki().genuine.string()});
    cstr::dds::Wakeup wake;
    cstr::dds::Writer<cstr::msg::Request> requests(p, cstr::dds::topic::kRequest, "request_writer");
    cstr::dds::Reader<cstr::msg::Reply> replies(p, cstr::dds::topic::kReply, "request_reader", &wake);
    EXPECT_TRUE(requests.waitForMatched(1, 20s));
    EXPECT_TRUE(replies.waitForMatched(1, 20s));
    cstr::msg::Request q;
    q.loop_id("R1");
    q.client_id("forger-test");
    q.requester().user("alice");
    q.requester().tool(tool);
    q.request_id(id);
    q.args(cstr::requests::setpoint(1.05));
    std::optional<cstr::msg::Reply> got;
    cstr::test::waitFor(
        [&] {
          requests.write(q);
          cstr::msg::Reply y;
          for (int i = 0; i < 50 && !got; ++i) {
            while (replies.take(y))
              if (y.client_id() == "forger-test" && y.request_id() == id) got = y;
            if (!got) wake.waitFor(10ms);
          }
          return got.has_value();
        },
        20s);
    return std::make_pair(cstr::dds::WriterDirectory::text(requests.guid()), got);
  };
  auto standingText = [&] {
    const json alarms = ctlJson(pki().genuine, {"alarms"});
    for (const auto& a : alarms["body"]["alarms"])
      if (a["code"] == "request.forged") return a["text"].get<std::string>();
    ADD_FAILURE() << "no request.forged alarm: " << alarms.dump(1);
    return std::string();
  };

  // cstrctl's genuine certificate, claiming to be the HMI (whose users the supervisor trusts).
  const auto [guid, got] = forge("cstrctl", "cstr-hmi", 1);
  ASSERT_TRUE(got.has_value()) << loop.supervisor.log();
  EXPECT_EQ(got->code(), cstr::msg::REPLY_REFUSED) << got->message();
  EXPECT_NE(got->message().find("certificate CN=cstrctl"), std::string::npos) << got->message();
  // The standing alarm names the writer by GUID and certificate.
  std::string text = standingText();
  EXPECT_NE(text.find(guid), std::string::npos) << text << " (writer " << guid << ")";
  EXPECT_NE(text.find("certificate CN=cstrctl"), std::string::npos) << text;
  EXPECT_NE(text.find("claims the tool 'cstr-hmi'"), std::string::npos) << text;
  std::printf("alarm: %s\n", text.c_str());

  // Another console's certificate (CN=ops2) claiming to be cstrctl: a tool is its certificate.
  const auto [guid2, got2] = forge("ops2", "cstrctl", 2);
  ASSERT_TRUE(got2.has_value()) << loop.supervisor.log();
  EXPECT_EQ(got2->code(), cstr::msg::REPLY_REFUSED) << got2->message();
  text = standingText();
  EXPECT_NE(text.find(guid2), std::string::npos) << text << " (writer " << guid2 << ")";
  EXPECT_NE(text.find("certificate CN=ops2) claims the tool 'cstrctl'"), std::string::npos) << text;
  std::printf("alarm: %s\n", text.c_str());

  // Neither was carried out, and both attempts are on record, each naming its certificate.
  const json status = ctlJson(pki().genuine, {"status"});
  EXPECT_EQ(status["body"]["plant"]["setpoint"].get<double>(), 1.15) << status.dump();
  EXPECT_TRUE(events("setpoint.requested").empty());
  const auto refused = events("request.refused.forged");
  auto recorded = [&](const std::string& cn) {
    return std::any_of(refused.begin(), refused.end(), [&](const json& e) {
      return e["text"].get<std::string>().find("certificate CN=" + cn + ")") != std::string::npos;
    });
  };
  EXPECT_TRUE(recorded("cstrctl")) << json(refused).dump(1);
  EXPECT_TRUE(recorded("ops2")) << json(refused).dump(1);
}

// A swap's new command writer under DDS Security (Writer::setStrength makes a new writer, which the
// plant must match afresh, key exchange and all): every command written across the hand-over
// reaches a reader of the plant's ownership, because the old writer keeps writing until the new
// one is matched, and then goes. With the old one deleted at once, the commands written before the
// match were lost (the plant heard neither writer: fail-safe on a busy host).
TEST_F(Security, ASwapsNewCommandWriterLosesNoCommandAcrossTheHandOver) {
  cstr::dds::Participant controller({domain_, "pid", "", pki().genuine.string()});
  cstr::dds::Participant plant({domain_, "plant", "", pki().genuine.string()});
  CommandWriter writer(controller, cstr::dds::topic::kCommand, "command_writer",
                       cstr::dds::EndpointQos{.strength = 10});
  CommandReader reader(plant, cstr::dds::topic::kCommand, "command_reader", nullptr, kCommandObserver);
  ASSERT_TRUE(writer.waitForMatched(1, 30000ms));
  ASSERT_TRUE(reader.waitForMatched(1, 30000ms));
  std::set<uint64_t> heard;
  std::set<cstr::dds::WriterGuid> writers;
  auto drain = [&] {
    reader.takeBatch([&](const cstr::msg::Command& c, const cstr::dds::SampleMeta& meta) {
      heard.insert(c.answers_seq());
      writers.insert(meta.writer);
    });
  };
  constexpr uint64_t kSent = 60;
  for (uint64_t k = 0; k < kSent; ++k) {
    // The swap in the middle, and the next samples at once: before the new writer is matched.
    if (k == 20) {
      ASSERT_TRUE(writer.setStrength(20));
      ASSERT_TRUE(writer.retiring());
    }
    cstr::msg::Command c;
    c.loop_id("R1");
    c.controller_id("pid");
    c.u(1.0);
    c.answers_seq(k);
    writer.write(c);
    if (k < 20 || k > 25) std::this_thread::sleep_for(10ms);
    drain();
  }
  ASSERT_TRUE(cstr::test::waitFor(
      [&] {
        drain();
        return heard.size() >= kSent;
      },
      10s))
      << heard.size() << " of " << kSent << " commands heard";
  EXPECT_EQ(*heard.begin(), 0u);
  EXPECT_EQ(*heard.rbegin(), kSent - 1);
  EXPECT_EQ(writers.size(), 2u) << "the new writer took over";
  // The old writer goes at the first write after the new one is matched.
  ASSERT_TRUE(cstr::test::waitFor(
      [&] {
        cstr::msg::Command c;
        c.loop_id("R1");
        c.controller_id("pid");
        c.answers_seq(kSent);
        writer.write(c);
        return !writer.retiring();
      },
      15s));
}
