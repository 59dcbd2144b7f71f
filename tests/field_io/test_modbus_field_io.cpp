// ModbusFieldIo against cstr-vplc, a real Modbus TCP server in its own process: the reactor read
// and commanded through registers, the device killed with kill -9 and restarted, its heartbeat
// watch, a slow device, a second writer, a value out of range and a Modbus exception. Every case
// must give a named event, a bad reading while it lasts, and no exception. The security checks:
// a device whose identification (0x2B/0x0E) is not the map's gets no write, and neither does a
// peer outside [device] allow.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <optional>
#include <thread>

#include "cstr/field_io/modbus_context.hpp"
#include "cstr/field_io/modbus_field_io.hpp"
#include "cstr/plant.hpp"
#include "harness.hpp"

namespace cstr {
namespace {

using Clock = std::chrono::steady_clock;
using field_io::ModbusFieldIo;
using test::Process;

/// A TCP port on 127.0.0.1 nobody listens on now (the kernel's choice for port 0).
int freePort() {
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t n = sizeof a;
  if (s < 0 || ::bind(s, reinterpret_cast<sockaddr*>(&a), n) != 0 ||
      ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &n) != 0)
    throw std::runtime_error("no free port");
  ::close(s);
  return ntohs(a.sin_port);
}

/// The shipped example maps as cstr-vplc reads them (its port comes from --listen): the written
/// C_Af's, and the feed analyser's ([c_af] an input register after C_B).
std::string mapFile() { return std::string(CSTR_SOURCE_DIR) + "/deploy/config/field-io-vplc.toml"; }
std::string analyserFile() { return std::string(CSTR_SOURCE_DIR) + "/deploy/config/field-io-vplc-analyser.toml"; }

/// A shipped map, pointed at `port`.
FieldRegisterMap mapAt(const std::string& file, int port) {
  FieldRegisterMap m = readFieldRegisterMap(file);
  m.device.port = port;
  return m;
}
FieldRegisterMap exampleMap(int port) { return mapAt(mapFile(), port); }
FieldRegisterMap analyserMap(int port) { return mapAt(analyserFile(), port); }

class ModbusFieldIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    port_ = freePort();
    map_file_ = mapFile();
  }
  Process startPlc(std::vector<std::string> extra = {}) {
    std::vector<std::string> args{"--io-config", map_file_, "--listen", "127.0.0.1:" + std::to_string(port_)};
    args.insert(args.end(), extra.begin(), extra.end());
    Process p("cstr-vplc", args);
    // A client started before the server listens would only test the start-up race.
    const auto end = Clock::now() + std::chrono::seconds(10);
    while (p.log().find("vplc: listening on") == std::string::npos && p.running() && Clock::now() < end)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    if (p.log().find("vplc: listening on") == std::string::npos)
      throw std::runtime_error("cstr-vplc did not listen within 10 s: " + p.log());
    return p;
  }
  /// Polls at 100 Hz (read, then write d) until `done` or the timeout; returns whether done.
  bool pollUntil(ModbusFieldIo& io, double d, const std::function<bool(const FieldReading&)>& done,
                 std::chrono::milliseconds timeout, double c_af = 10.0) {
    const auto end = Clock::now() + timeout;
    auto next = Clock::now();
    while (Clock::now() < end) {
      const FieldReading r = io.read();
      io.write({d, c_af});
      for (FieldEvent& e : io.takeEvents()) events_.push_back(std::move(e));
      if (done(r)) return true;
      next += std::chrono::milliseconds(10);
      std::this_thread::sleep_until(next);
    }
    return false;
  }
  struct Polls {
    int good = 0;
    double slowest_s = 0.0;  // the longest read + write [s]
  };
  /// Polls every 10 ms for `span` (read, then write D = 0.8), timing each poll.
  Polls timedPolls(ModbusFieldIo& io, std::chrono::milliseconds span) {
    Polls p;
    const auto end = Clock::now() + span;
    while (Clock::now() < end) {
      const auto t0 = Clock::now();
      p.good += io.read().good() ? 1 : 0;
      io.write({0.8, 10.0});
      p.slowest_s = std::max(p.slowest_s, std::chrono::duration<double>(Clock::now() - t0).count());
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    for (FieldEvent& e : io.takeEvents()) events_.push_back(std::move(e));
    return p;
  }
  /// D's register and the heartbeat's (holding 0 and 1) as the device holds them, read by a
  /// client of the test's own: what a write would have changed.
  [[nodiscard]] std::array<uint16_t, 2> heldRegisters() const {
    field_io::ModbusContext c = field_io::ModbusContext::tcpClient("127.0.0.1", port_);
    std::array<uint16_t, 2> r{};
    if (modbus_connect(c.get()) == -1 || modbus_read_registers(c.get(), 0, 2, r.data()) != 2)
      throw std::runtime_error("cannot read the vPLC's holding registers: " + field_io::modbusError(errno));
    return r;
  }
  [[nodiscard]] long count(const std::string& code) const {
    return std::count_if(events_.begin(), events_.end(), [&](const FieldEvent& e) { return e.code == code; });
  }
  [[nodiscard]] std::vector<std::string> codes() const {
    std::vector<std::string> c;
    for (const auto& e : events_) c.push_back(e.code);
    return c;
  }
  [[nodiscard]] bool raised(const std::string& code) const {
    return std::any_of(events_.begin(), events_.end(), [&](const FieldEvent& e) { return e.code == code; });
  }
  [[nodiscard]] std::string eventText() const {
    std::string t;
    for (const auto& e : events_) t += e.code + ": " + e.text + "\n";
    return t;
  }
  int port_ = 0;
  std::string map_file_;
  std::vector<FieldEvent> events_;
};

TEST_F(ModbusFieldIoTest, TheDeviceIntegratesTheCommandedDAsTheSimulatorDoes) {
  Process plc = startPlc();
  ModbusFieldIo io(exampleMap(port_));
  ASSERT_TRUE(pollUntil(
      io, 1.0, [](const FieldReading& r) { return r.good() && !r.device_failsafe; }, std::chrono::seconds(5)))
      << eventText() << plc.log();
  EXPECT_EQ(codes().front(), "io.connected") << eventText();
  // The device started in its own safe state and left it at our first heartbeat.
  EXPECT_TRUE(raised("io.device_failsafe_cleared")) << eventText();
  // 3 s at D = 1.0 (3 model min): the device's C_B against the same CVODE plant run here.
  const std::size_t before = events_.size();
  int good = 0;
  int reads = 0;
  FieldReading last;
  pollUntil(
      io, 1.0,
      [&](const FieldReading& r) {
        ++reads;
        good += r.good() ? 1 : 0;
        last = r;
        return false;
      },
      std::chrono::seconds(3));
  const VanDeVusseParams p;
  NonlinearReactorPlant reference(p, steadyState(p, p.d_s, p.caf_s));
  for (int k = 0; k < 300; ++k) reference.step(1.0, p.caf_s, 0.01);
  // On a loaded host a live device can miss the 3 ms timeout: each such bad reading must be a
  // named outage, reconnected at once, and they must stay rare.
  const auto outages = static_cast<int>(
      std::count_if(events_.begin() + static_cast<std::ptrdiff_t>(before), events_.end(), [](const FieldEvent& e) {
        return e.code == "io.timeout" || e.code == "io.bad_response" || e.code == "io.disconnected";
      }));
  EXPECT_LE(reads - good, outages) << "a bad reading without its event:\n" << eventText();
  EXPECT_LE(reads - good, reads / 50) << eventText();
  EXPECT_EQ(io.counters().connects, 1u + static_cast<unsigned>(outages)) << eventText();
  EXPECT_GT(reads, 250);
  // Scan grids differ by a few periods at most, and C_B moves ~1e-3 mol/L per period here.
  EXPECT_NEAR(last.x.cb, reference.state().cb, 0.01) << eventText();
  EXPECT_NEAR(last.x.ca, reference.state().ca, 0.02);
  EXPECT_GT(std::abs(last.x.cb - steadyState(p, p.d_s, p.caf_s).cb), 0.05);  // the command moved it
  EXPECT_FALSE(raised("io.readback_mismatch")) << eventText();
}

// The feed disturbance reaches the device through its [c_af] register: at D = d_s and C_Af = 11,
// 3 model min (about 6 time constants) take C_B to the steady state of C_Af = 11, 8 % above 10's.
TEST_F(ModbusFieldIoTest, TheFeedConcentrationWrittenIsTheOneTheDeviceIntegratesWith) {
  Process plc = startPlc();
  ModbusFieldIo io(exampleMap(port_));
  const VanDeVusseParams p;
  ASSERT_TRUE(pollUntil(
      io, p.d_s, [](const FieldReading& r) { return r.good() && !r.device_failsafe; }, std::chrono::seconds(5)))
      << eventText() << plc.log();
  FieldReading last;
  pollUntil(
      io, p.d_s,
      [&](const FieldReading& r) {
        if (r.good()) last = r;
        return false;
      },
      std::chrono::seconds(3), 11.0);
  const double cb10 = steadyState(p, p.d_s, 10.0).cb;
  const double cb11 = steadyState(p, p.d_s, 11.0).cb;
  EXPECT_GT(cb11 - cb10, 0.08);  // the step to detect: 1.117 -> 1.204 mol/L
  EXPECT_NEAR(last.x.cb, cb11, 0.005) << eventText();
  EXPECT_NE(plc.log().find("C_Af = 11 mol/L from its register (was 10)"), std::string::npos) << plc.log();
}

TEST_F(ModbusFieldIoTest, KilledDeviceGivesBadReadingsAndIsReconnectedWithBackoffWhenItReturns) {
  std::optional<Process> plc(startPlc());
  ModbusFieldIo io(exampleMap(port_));
  ASSERT_TRUE(pollUntil(
      io, 0.8, [](const FieldReading& r) { return r.good() && !r.device_failsafe; }, std::chrono::seconds(5)))
      << eventText();
  const std::size_t at_kill = events_.size();
  const uint64_t connects = io.counters().connects;  // 1, or more after timeouts on a loaded host
  plc->kill9();
  plc.reset();
  // The next poll finds the connection gone: a bad reading and one io.disconnected.
  const auto killed = Clock::now();
  ASSERT_TRUE(pollUntil(
      io, 0.8, [](const FieldReading& r) { return r.quality == Quality::NoData; }, std::chrono::seconds(2)))
      << eventText();
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - killed).count(), 0.1);
  // 1.5 s without the device: never a good reading, each poll quick (no connect blocks the loop).
  const Polls down = timedPolls(io, std::chrono::milliseconds(1500));
  EXPECT_EQ(down.good, 0);
  EXPECT_LT(down.slowest_s, 0.003 * 3 + 0.005) << "a poll of a dead device must not block beyond its timeout";
  const auto lost =
      std::count_if(events_.begin() + static_cast<std::ptrdiff_t>(at_kill), events_.end(), [](const FieldEvent& e) {
        return e.alarm() && (e.code == "io.disconnected" || e.code == "io.bad_response" || e.code == "io.timeout");
      });
  EXPECT_EQ(lost, 1) << "one event per outage, not one per attempt:\n" << eventText();
  EXPECT_GT(io.counters().failed_connects, 3u);   // it kept trying ...
  EXPECT_LT(io.counters().failed_connects, 20u);  // ... with a backoff, not every period (150 polls)
  // Restarted: found within the backoff in force (at most reconnect-max-ms = 2 s) plus a poll.
  plc.emplace(startPlc());
  const auto restarted = Clock::now();
  ASSERT_TRUE(pollUntil(
      io, 0.8, [](const FieldReading& r) { return r.good() && !r.device_failsafe; }, std::chrono::seconds(5)))
      << eventText() << plc->log();
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - restarted).count(), 2.0 + 0.5);
  EXPECT_TRUE(raised("io.reconnected")) << eventText();
  EXPECT_EQ(io.counters().connects, connects + 1);
  // The restarted device came up in its safe state, and follows us again at our heartbeat.
  EXPECT_NE(plc->log().find("following the D register"), std::string::npos) << plc->log();
}

TEST_F(ModbusFieldIoTest, TheDeviceHoldsItsSafeDWhenTheHeartbeatStops) {
  Process plc = startPlc({"--safe-input", "0.3"});
  ModbusFieldIo io(exampleMap(port_));
  ASSERT_TRUE(pollUntil(
      io, 1.2, [](const FieldReading& r) { return r.good() && !r.device_failsafe; }, std::chrono::seconds(5)))
      << eventText();
  // Reads only from here: no heartbeat. The map's timeout is 100 ms.
  const auto stopped = Clock::now();
  std::optional<double> after_s;
  while (Clock::now() - stopped < std::chrono::seconds(2)) {
    if (io.read().device_failsafe) {
      after_s = std::chrono::duration<double>(Clock::now() - stopped).count();
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  for (FieldEvent& e : io.takeEvents()) events_.push_back(std::move(e));
  ASSERT_TRUE(after_s.has_value()) << eventText() << plc.log();
  EXPECT_GT(*after_s, 0.1 - 0.011);  // not before its timeout (one scan of slack) ...
  EXPECT_LT(*after_s, 0.1 + 0.05);   // ... and within a few scans of it
  EXPECT_TRUE(raised("io.device_failsafe")) << eventText();
  EXPECT_NE(plc.log().find("fail-safe, holding D = 0.3"), std::string::npos) << plc.log();
  // The heartbeat again: the device follows D, and says so.
  ASSERT_TRUE(pollUntil(
      io, 1.2, [](const FieldReading& r) { return r.good() && !r.device_failsafe; }, std::chrono::seconds(2)))
      << eventText();
}

TEST_F(ModbusFieldIoTest, ASlowDeviceIsATimeoutWithinTheRetriesNotAStall) {
  Process plc = startPlc({"--fault-delay-ms", "30"});  // > timeout-ms 3 x (1 + 2 retries 1)
  ModbusFieldIo io(exampleMap(port_));
  const Polls slow = timedPolls(io, std::chrono::seconds(2));
  EXPECT_EQ(slow.good, 0) << eventText();
  EXPECT_TRUE(raised("io.timeout")) << eventText();
  // The device accepts connections but never answers in time: one event, not one per reconnect,
  // and connections with a backoff (10, 20, 40, ... ms: 8 in 2 s), not one per period (200).
  EXPECT_EQ(events_.size(), 1u) << eventText();
  EXPECT_GE(io.counters().connects, 5u);
  EXPECT_LE(io.counters().connects, 10u);
  EXPECT_GT(io.counters().retries, 0u);
  // A request is at most 3 timeouts of 3 ms (one retry: the late answer, then the second attempt);
  // a poll is a connect or a read, and a write.
  EXPECT_LT(slow.slowest_s, 2 * 3 * 0.003 + 0.01);
}

TEST_F(ModbusFieldIoTest, ASecondWriterOfDIsDetectedByReadBack) {
  Process plc = startPlc();
  ModbusFieldIo io(exampleMap(port_));
  ModbusFieldIo intruder(exampleMap(port_));
  ASSERT_TRUE(pollUntil(
      io, 0.8, [](const FieldReading& r) { return r.good() && !r.device_failsafe; }, std::chrono::seconds(5)));
  intruder.read();
  intruder.write({2.0, 10.0});
  io.read();
  auto e = io.takeEvents();
  ASSERT_FALSE(e.empty());
  EXPECT_EQ(e.front().code, "io.readback_mismatch");
  EXPECT_NEAR(e.front().value, 2.0, 1e-4);
  EXPECT_NE(e.front().text.find("not the 0.8 written"), std::string::npos) << e.front().text;
}

TEST_F(ModbusFieldIoTest, AValueOutOfItsRangeIsBadQualityAndNamed) {
  Process plc = startPlc();
  FieldRegisterMap m = exampleMap(port_);
  m.c_b.max = 0.5;  // the reactor holds C_B = 1.117 mol/L: above this transmitter's valid range
  ModbusFieldIo io(m);
  ASSERT_TRUE(pollUntil(
      io, 0.8, [](const FieldReading& r) { return r.quality == Quality::OutOfRange; }, std::chrono::seconds(5)))
      << eventText();
  pollUntil(
      io, 0.8, [](const FieldReading&) { return false; }, std::chrono::milliseconds(200));
  const auto c = codes();
  EXPECT_EQ(std::count(c.begin(), c.end(), "io.bad_quality"), 1) << eventText();
  EXPECT_NE(eventText().find("c_b = 1.11"), std::string::npos) << eventText();
  EXPECT_NE(eventText().find("allowed: [0, 0.5]"), std::string::npos) << eventText();
}

// The analyser's C_Af is read with C_A and C_B from the device's input register, follows the
// device's --feed-step (model minutes: 1 s each here), and the device integrates with it.
TEST_F(ModbusFieldIoTest, AMeasuredFeedIsReadFromTheDeviceAndFollowsItsSteps) {
  map_file_ = analyserFile();
  Process plc = startPlc({"--c-af", "10.5", "--feed-step", "1:11.5"});
  ModbusFieldIo io(analyserMap(port_));
  EXPECT_TRUE(io.measuresFeed());
  const VanDeVusseParams p;
  FieldReading seen;
  auto feedNear = [&seen](double v) {
    return [v, &seen](const FieldReading& r) {
      seen = r;
      return r.good() && r.c_af && r.c_af->good() && std::abs(r.c_af->value - v) < 1e-4;
    };
  };
  // The C_Af written (11) must not reach the device: nobody writes a measured feed.
  const auto t0 = Clock::now();
  ASSERT_TRUE(pollUntil(io, p.d_s, feedNear(10.5), std::chrono::seconds(5), 11.0)) << eventText() << plc.log();
  RecordProperty("c_af_initial", std::to_string(seen.c_af->value));
  ASSERT_TRUE(pollUntil(io, p.d_s, feedNear(11.5), std::chrono::seconds(10), 11.0)) << eventText() << plc.log();
  RecordProperty("c_af_stepped", std::to_string(seen.c_af->value));
  RecordProperty("step_seen_s", std::to_string(std::chrono::duration<double>(Clock::now() - t0).count()));
  EXPECT_NE(plc.log().find("C_Af = 11.5 mol/L from its --feed-step at 1 min (was 10.5)"), std::string::npos)
      << plc.log();
  // The device's process moves with its feed: C_B settles at the steady state of C_Af = 11.5.
  const double cb = steadyState(p, p.d_s, 11.5).cb;
  ASSERT_TRUE(pollUntil(
      io, p.d_s, [&](const FieldReading& r) { return r.good() && std::abs(r.x.cb - cb) < 0.005; },
      std::chrono::seconds(15)))
      << eventText();
  RecordProperty("c_b_settled_s", std::to_string(std::chrono::duration<double>(Clock::now() - t0).count()));
  EXPECT_FALSE(raised("io.bad_quality")) << eventText();
  EXPECT_FALSE(raised("io.command_refused")) << eventText();
}

// An analyser reading outside the plant's [c_af] range is bad quality, told once, and the reading
// of C_A and C_B stays good (C_Af is not the controlled output); a good one again is a recovery.
TEST_F(ModbusFieldIoTest, AMeasuredFeedOutOfItsRangeIsBadQualityButTheReadingIsGood) {
  map_file_ = analyserFile();
  Process plc = startPlc({"--feed-step", "0.5:15", "--feed-step", "2:11"});
  FieldRegisterMap m = analyserMap(port_);
  m.c_af->max = 12.0;  // the plant's valid range, narrower than the device's [0, 20]
  ModbusFieldIo io(m);
  const VanDeVusseParams p;
  ASSERT_TRUE(pollUntil(
      io, p.d_s, [](const FieldReading& r) { return r.c_af && r.c_af->quality == Quality::OutOfRange && r.good(); },
      std::chrono::seconds(10)))
      << eventText() << plc.log();
  ASSERT_TRUE(pollUntil(
      io, p.d_s, [](const FieldReading& r) { return r.good() && r.c_af && r.c_af->good(); }, std::chrono::seconds(10)))
      << eventText() << plc.log();
  const auto c = codes();
  EXPECT_EQ(std::count(c.begin(), c.end(), "io.bad_quality"), 1) << eventText();
  EXPECT_NE(eventText().find("c_af = 15 is out-of-range; allowed: [0, 12]"), std::string::npos) << eventText();
  EXPECT_NE(eventText().find("io.recovered: c_af readings"), std::string::npos) << eventText();
  const auto bad =
      std::find_if(events_.begin(), events_.end(), [](const FieldEvent& e) { return e.code == "io.bad_quality"; });
  ASSERT_NE(bad, events_.end());
  EXPECT_NEAR(bad->value, 15.0, 1e-4);
}

TEST_F(ModbusFieldIoTest, GarbageInARegisterIsBadQualityAndNamed) {
  Process plc = startPlc({"--fault-garbage-c-b"});
  ModbusFieldIo io(exampleMap(port_));
  ASSERT_TRUE(pollUntil(
      io, 0.8, [](const FieldReading& r) { return r.quality == Quality::NotFinite; }, std::chrono::seconds(5)))
      << eventText();
  const Polls p = timedPolls(io, std::chrono::milliseconds(300));
  EXPECT_EQ(p.good, 0) << "no reading with garbage in C_B may be good";
  const auto c = codes();
  EXPECT_EQ(std::count(c.begin(), c.end(), "io.bad_quality"), 1) << eventText();
  EXPECT_NE(eventText().find("nan is not-finite; allowed: [0, 5]"), std::string::npos)
      << eventText();  // all ones: -nan
}

TEST_F(ModbusFieldIoTest, AModbusExceptionIsABadReadingOnALiveConnection) {
  Process plc = startPlc();
  FieldRegisterMap m = exampleMap(port_);
  m.c_b.address = 40;  // the device has input registers 0..3 only: illegal data address
  ModbusFieldIo io(m);
  ASSERT_TRUE(pollUntil(
      io, 0.8, [](const FieldReading& r) { return r.quality == Quality::NoData; }, std::chrono::seconds(5)));
  pollUntil(
      io, 0.8, [](const FieldReading&) { return false; }, std::chrono::milliseconds(300));
  EXPECT_TRUE(raised("io.exception")) << eventText();
  EXPECT_NE(eventText().find("Illegal data address"), std::string::npos) << eventText();
  EXPECT_TRUE(io.connected());
  EXPECT_EQ(io.counters().connects, 1u) << "an exception is an answer: no reconnection\n" << eventText() << plc.log();
}

std::size_t occurrences(const std::string& text, const std::string& part) {
  std::size_t n = 0;
  for (auto at = text.find(part); at != std::string::npos; at = text.find(part, at + 1)) ++n;
  return n;
}

TEST_F(ModbusFieldIoTest, ADeviceThatIdentifiesAsConfiguredIsWrittenTo) {
  Process plc = startPlc({"--revision", "9.8.7-test"});
  FieldRegisterMap m = exampleMap(port_);
  ASSERT_TRUE(m.identity.checked()) << "the shipped map checks the vPLC's identity";
  m.identity.revision = "9.8.7-test";
  ModbusFieldIo io(m);
  ASSERT_TRUE(pollUntil(
      io, 1.2, [](const FieldReading& r) { return r.good() && !r.device_failsafe; }, std::chrono::seconds(5)))
      << eventText() << plc.log();
  ASSERT_FALSE(events_.empty());
  EXPECT_EQ(events_.front().code, "io.connected") << eventText();
  EXPECT_NE(events_.front().text.find(
                "it identifies as configured: vendor 'cstr', product-code 'cstr-vplc', revision '9.8.7-test'"),
            std::string::npos)
      << eventText();
  EXPECT_EQ(heldRegisters()[0], 12000) << "D = 1.2 1/min written (0.0001 per count)";
  EXPECT_NE(plc.log().find("following the D register"), std::string::npos) << plc.log();
  EXPECT_EQ(occurrences(plc.log(), "device identification read on socket"), 1u) << plc.log();
  EXPECT_EQ(io.counters().refused, 0u);
}

TEST_F(ModbusFieldIoTest, ADeviceOfAnotherIdentityGetsNoWriteUntilTheRightOneReturns) {
  std::optional<Process> plc(startPlc({"--vendor", "acme", "--product-code", "PLC-9"}));
  ModbusFieldIo io(exampleMap(port_));
  const Polls refused = timedPolls(io, std::chrono::milliseconds(1500));
  EXPECT_EQ(refused.good, 0) << eventText();
  EXPECT_EQ(count("io.identity_mismatch"), 1) << "one event, not one per reconnect:\n" << eventText();
  EXPECT_NE(eventText().find("vendor 'cstr' expected, found 'acme'; product-code 'cstr-vplc' expected, found "
                             "'PLC-9' (it identifies as vendor 'acme', product-code 'PLC-9', revision '"),
            std::string::npos)
      << eventText();
  EXPECT_FALSE(raised("io.connected")) << eventText();
  // Reconnected with the backoff (10, 20, 40, ... ms: about 8 in 1.5 s), not every period (150).
  EXPECT_GE(io.counters().refused, 4u);
  EXPECT_LE(io.counters().refused, 12u);
  // Nothing reached the device: D is still its own safe D, the heartbeat was never written.
  EXPECT_EQ(heldRegisters(), (std::array<uint16_t, 2>{5714, 0}));
  EXPECT_EQ(plc->log().find("following the D register"), std::string::npos) << plc->log();
  // The right device in its place, on the same address: found within the backoff in force.
  plc->kill9();
  plc.reset();
  plc.emplace(startPlc());
  ASSERT_TRUE(pollUntil(
      io, 0.8, [](const FieldReading& r) { return r.good() && !r.device_failsafe; }, std::chrono::seconds(5)))
      << eventText() << plc->log();
  EXPECT_TRUE(raised("io.connected")) << eventText();
  EXPECT_EQ(heldRegisters()[0], 8000);
  EXPECT_NE(plc->log().find("following the D register"), std::string::npos) << plc->log();
}

TEST_F(ModbusFieldIoTest, ADeviceWithoutIdentificationIsRefusedOnlyWhenAnIdentityIsConfigured) {
  Process plc = startPlc({"--fault-no-identification"});
  {
    ModbusFieldIo io(exampleMap(port_));
    EXPECT_EQ(timedPolls(io, std::chrono::milliseconds(500)).good, 0);
    EXPECT_EQ(count("io.identity_mismatch"), 1) << eventText();
    EXPECT_NE(eventText().find("does not identify itself: read device identification (function 0x2B/0x0E) "
                               "answered Illegal function; [identity] expects vendor 'cstr', product-code "
                               "'cstr-vplc'"),
              std::string::npos)
        << eventText();
  }
  EXPECT_EQ(heldRegisters(), (std::array<uint16_t, 2>{5714, 0}));
  const std::size_t asked = occurrences(plc.log(), "device identification read on socket");
  EXPECT_GE(asked, 1u) << plc.log();
  // No [identity]: the function is never sent, and a device without it works.
  FieldRegisterMap m = exampleMap(port_);
  m.identity = {};
  ModbusFieldIo io(m);
  ASSERT_TRUE(pollUntil(
      io, 0.8, [](const FieldReading& r) { return r.good() && !r.device_failsafe; }, std::chrono::seconds(5)))
      << eventText() << plc.log();
  EXPECT_EQ(occurrences(plc.log(), "device identification read on socket"), asked) << plc.log();
}

TEST_F(ModbusFieldIoTest, AnIdentityLongerThanOneAnswerIsReadInParts) {
  const std::string vendor(200, 'v');
  const std::string product(200, 'p');
  Process plc = startPlc({"--vendor", vendor, "--product-code", product});
  FieldRegisterMap m = exampleMap(port_);
  m.identity.vendor = vendor;
  m.identity.product_code = product;
  ModbusFieldIo io(m);
  ASSERT_TRUE(pollUntil(
      io, 0.8, [](const FieldReading& r) { return r.good() && !r.device_failsafe; }, std::chrono::seconds(5)))
      << eventText() << plc.log();
  // 2 x 202 bytes of objects do not fit one 253-byte PDU: "more follows", a second request.
  EXPECT_EQ(occurrences(plc.log(), "device identification read on socket"), 2u) << plc.log();
}

TEST_F(ModbusFieldIoTest, APeerOutsideTheAllowListIsClosedBeforeAnyRequest) {
  Process plc = startPlc();
  FieldRegisterMap m = exampleMap(port_);
  m.device.host = "localhost";  // a name: what it resolved to is checked at each connect
  m.device.allow = {parseIpv4Prefix("10.0.0.0/8")};
  {
    ModbusFieldIo io(m);
    EXPECT_EQ(timedPolls(io, std::chrono::milliseconds(500)).good, 0);
    EXPECT_EQ(count("io.address_refused"), 1) << eventText();
    EXPECT_NE(eventText().find("connected to 127.0.0.1:" + std::to_string(port_) +
                               " for [device] host = \"localhost\", which is not in [device] allow = "
                               "[\"10.0.0.0/8\"]; closed before any request"),
              std::string::npos)
        << eventText();
    EXPECT_GE(io.counters().refused, 3u);
  }
  EXPECT_EQ(heldRegisters(), (std::array<uint16_t, 2>{5714, 0}));
  EXPECT_EQ(plc.log().find("device identification read"), std::string::npos) << "not even asked:\n" << plc.log();
  m.device.allow = {parseIpv4Prefix("192.168.0.0/16"), parseIpv4Prefix("127.0.0.0/8")};
  ModbusFieldIo io(m);
  ASSERT_TRUE(pollUntil(
      io, 0.8, [](const FieldReading& r) { return r.good() && !r.device_failsafe; }, std::chrono::seconds(5)))
      << eventText() << plc.log();
}

}  // namespace
}  // namespace cstr
