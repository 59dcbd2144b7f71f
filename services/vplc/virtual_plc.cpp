#include "virtual_plc.hpp"

#include <spdlog/spdlog.h>
#include <sys/select.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <stdexcept>
#include <thread>
#include <utility>

#include "cstr/feed_range.hpp"
#include "cstr/field_io/modbus_raw.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/validation.hpp"

namespace cstr::vplc {

using Clock = std::chrono::steady_clock;

/// A socket this program accepted or listens on: closed once, by its owner.
class VirtualPlc::Socket {
 public:
  explicit Socket(int fd) : fd_(fd) {}
  Socket(Socket&& o) noexcept : fd_(std::exchange(o.fd_, -1)) {}
  Socket& operator=(Socket&& o) noexcept {
    if (this != &o) {
      reset();
      fd_ = std::exchange(o.fd_, -1);
    }
    return *this;
  }
  ~Socket() { reset(); }
  [[nodiscard]] int fd() const noexcept { return fd_; }

 private:
  void reset() noexcept {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  int fd_;
};

void parseListen(const std::string& text, VplcConfig& config) {
  const auto colon = text.rfind(':');
  config.listen = text.substr(0, colon);
  if (config.listen.empty())
    throw ParameterError("--listen = '" + text +
                         "': the address is missing; allowed: ADDR[:PORT], e.g. 127.0.0.1:1502");
  if (colon == std::string::npos) return;
  const std::string port = text.substr(colon + 1);
  std::size_t end = 0;
  int p = 0;
  try {
    p = std::stoi(port, &end);
  } catch (const std::exception&) {
    end = 0;
  }
  if (end == 0 || end != port.size() || p < 1 || p > 65535)
    throw ParameterError("--listen = '" + text + "': port '" + port + "' is out of range; allowed: 1..65535");
  config.port = p;
}

FeedStep parseFeedStep(const std::string& text) {
  static const std::string kAllowed =
      "MIN:VALUE, model minutes >= 0 and C_Af in " + feedConcentrationRange() + ", e.g. 0.5:11";
  const auto colon = text.find(':');
  FeedStep step;
  std::size_t end_t = 0;
  std::size_t end_v = 0;
  try {
    step.at_min = std::stod(text.substr(0, colon), &end_t);
    step.c_af = std::stod(text.substr(colon + 1), &end_v);
  } catch (const std::exception&) {
    end_t = 0;
  }
  if (colon == std::string::npos || end_t == 0 || end_t != colon || end_v != text.size() - colon - 1)
    throw ParameterError("--feed-step = '" + text + "' is not MIN:VALUE; allowed: " + kAllowed);
  if (!(std::isfinite(step.at_min) && step.at_min >= 0.0) || !feedConcentrationAllowed(step.c_af))
    throw ParameterError("--feed-step = '" + text + "' is out of range; allowed: " + kAllowed);
  return step;
}

void VplcConfig::validate() const {
  requireInRange("port", port, 1, 65535);
  requireInRange("period [min]", period, 1e-4, 10.0);
  requireInRange("time-scale [model min per wall s]", time_scale, 1e-3, 1e4);
  requireNonNegative("safe-input [1/min]", safe_d);
  requireNonNegative("heartbeat-timeout [s]", heartbeat_timeout_s);
  requireNonNegative("seconds", duration_s);
  requireInRange("fault-delay [ms]", fault_delay_ms, 0.0, 10000.0);
  if (c_af && !feedConcentrationAllowed(*c_af))
    throw ParameterError(formatRangeError("c-af [mol/L]", *c_af, feedConcentrationRange()));
  for (const auto& [name, v] :
       {std::pair{"vendor", &vendor}, std::pair{"product-code", &product_code}, std::pair{"revision", &revision}})
    requireInRange(std::string(name) + " [bytes]", static_cast<double>(v->size()), 0.0,
                   static_cast<double>(kMaxDeviceIdValue));
}

namespace {

// Registers to allocate for a table: one past the highest address a signal of it uses.
int tableSize(const FieldRegisterMap& m, RegisterFunction f) {
  int n = 0;
  for (const FieldSignal* s : {&m.c_a, &m.c_b, &m.d})
    if (s->function == f) n = std::max(n, s->address + static_cast<int>(s->words()));
  if (f == RegisterFunction::HoldingRegister) n = std::max(n, m.heartbeat_address + 1);
  if (m.c_af && m.c_af->function == f) n = std::max(n, m.c_af->address + static_cast<int>(m.c_af->words()));
  if (f == RegisterFunction::Coil && m.device_failsafe) n = m.device_failsafe->address + 1;
  return n;
}

}  // namespace

VirtualPlc::VirtualPlc(FieldRegisterMap map, VplcConfig config)
    : map_(std::move(map)),
      config_(std::move(config)),
      process_(VanDeVusseParams{}, steadyState(VanDeVusseParams{}, VanDeVusseParams{}.d_s, VanDeVusseParams{}.caf_s),
               config_.period),
      ctx_(field_io::ModbusContext::tcpServer(config_.listen, config_.port)),
      mapping_(std::max(1, tableSize(map_, RegisterFunction::Coil)), 0,
               tableSize(map_, RegisterFunction::HoldingRegister), tableSize(map_, RegisterFunction::InputRegister)),
      d_(config_.safe_d),
      identity_{{kVendorName, config_.vendor},
                {kProductCode, config_.product_code},
                {kMajorMinorRevision, config_.revision}} {
  map_.validate();
  config_.validate();
  requireInRange("safe-input [1/min] (within [d] min..max)", config_.safe_d, map_.d.min, map_.d.max);
  if (config_.heartbeat_timeout_s == 0.0) config_.heartbeat_timeout_s = map_.heartbeat_timeout_s;
  if ((config_.c_af || !config_.feed_steps.empty()) && !map_.measuresFeed())
    throw ParameterError(std::string(config_.c_af ? "--c-af" : "--feed-step") +
                         ": the map's [c_af] is not an input register (its feed is written by the plant, or there is "
                         "none); allowed: a map with [c_af] function = \"input\"");
  if (map_.measuresFeed()) {
    // Within the analyser's range: it would saturate there, and the step would not be seen.
    if (config_.c_af)
      requireInRange("--c-af [mol/L] (within [c_af] min..max)", *config_.c_af, map_.c_af->min, map_.c_af->max);
    for (const FeedStep& f : config_.feed_steps)
      requireInRange("--feed-step " + significant(f.at_min) + ": C_Af [mol/L] (within [c_af] min..max)", f.c_af,
                     map_.c_af->min, map_.c_af->max);
    std::stable_sort(config_.feed_steps.begin(), config_.feed_steps.end(),
                     [](const FeedStep& a, const FeedStep& b) { return a.at_min < b.at_min; });
    c_af_ = config_.c_af.value_or(c_af_);
  }
  modbus_set_slave(ctx_.get(), map_.device.unit_id);
  const int fd = modbus_tcp_listen(ctx_.get(), 8);
  if (fd == -1)
    throw std::runtime_error("cannot listen on " + config_.listen + ":" + std::to_string(config_.port) + ": " +
                             field_io::modbusError(errno));
  listening_.emplace_back(fd);
  // The registers hold the state before the first scan: D reads as the safe D the device holds.
  const auto d = encodeSignal(map_.d, config_.safe_d);
  std::copy_n(d.begin(), map_.d.words(), mapping_.get()->tab_registers + map_.d.address);
  if (map_.c_af) publish(*map_.c_af, c_af_);  // the nominal feed until written, or the analyser's
  const FieldReading x = process_.read();     // the initial state, nothing integrated yet
  publish(map_.c_a, x.x.ca);
  publish(map_.c_b, x.x.cb);
  last_heartbeat_ = mapping_.get()->tab_registers[map_.heartbeat_address];
  if (map_.device_failsafe) mapping_.get()->tab_bits[map_.device_failsafe->address] = 1;
  spdlog::info("vplc: listening on {}:{} (unit {}), scan every {} ms, heartbeat timeout {} ms, safe D = {} 1/min",
               config_.listen, config_.port, map_.device.unit_id, config_.wallPeriodSeconds() * 1e3,
               config_.heartbeat_timeout_s * 1e3, config_.safe_d);
  spdlog::info("vplc: identifies as {}{}", describeIdentity(identity_),
               config_.fault_no_identification ? " (not told: --fault-no-identification)" : "");
}

VirtualPlc::~VirtualPlc() {
  // The sockets close themselves; the context must not close the last client's a second time.
  modbus_set_socket(ctx_.get(), -1);
}

void VirtualPlc::publish(const FieldSignal& s, double value) {
  // A transmitter saturates at its range ends, as a 4-20 mA loop does.
  const auto w = encodeSignal(s, std::clamp(value, s.min, s.max));
  uint16_t* table = s.function == RegisterFunction::InputRegister ? mapping_.get()->tab_input_registers
                                                                  : mapping_.get()->tab_registers;
  std::copy_n(w.begin(), s.words(), table + s.address);
}

void VirtualPlc::answer(std::size_t client) {
  uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH];
  modbus_set_socket(ctx_.get(), clients_[client].fd());
  const int n = modbus_receive(ctx_.get(), query);
  if (n == -1) {
    drop(client, "left (" + field_io::modbusError(errno) + ")");
    return;
  }
  if (n == 0) return;  // for another unit id: a gateway's other devices
  if (config_.fault_delay_ms > 0.0)
    std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(config_.fault_delay_ms));
  const int header = modbus_get_header_length(ctx_.get());
  if (n > header && query[header] == kModbusEncapsulatedInterface) {
    answerDeviceId(client, query, n);
    return;
  }
  if (modbus_reply(ctx_.get(), query, n, mapping_.get()) == -1)
    spdlog::warn("vplc: reply failed: {}", field_io::modbusError(errno));
}

void VirtualPlc::drop(std::size_t client, const std::string& why) {
  spdlog::info("vplc: client on socket {} {}", clients_[client].fd(), why);
  modbus_set_socket(ctx_.get(), -1);
  clients_.erase(clients_.begin() + static_cast<std::ptrdiff_t>(client));
}

void VirtualPlc::answerDeviceId(std::size_t client, uint8_t* query, int n) {
  // libmodbus's server reads a 0x2B request only up to its function code (the rest would be taken
  // for the next request) and answers "illegal function": the rest is read here, and answered as
  // a PLC that offers the function does.
  const int fd = clients_[client].fd();
  const auto total = mbapFrameLength(std::span<const uint8_t>(query, static_cast<std::size_t>(n)));
  if (!total || *total < static_cast<std::size_t>(n) ||
      !field_io::readFrameRest(fd, query, static_cast<std::size_t>(n), *total, 0.1)) {
    drop(client, "sent a garbled device identification request: closed");
    return;
  }
  const auto header = static_cast<std::size_t>(modbus_get_header_length(ctx_.get()));
  const std::span<const uint8_t> request(query + header, *total - header);
  const std::vector<uint8_t> pdu =
      config_.fault_no_identification ? deviceIdException(0x01) : deviceIdAnswer(request, identity_);
  // The request's transaction and protocol id and unit id; the length of what follows it.
  std::vector<uint8_t> frame(query, query + 4);
  const std::size_t length = pdu.size() + 1;
  frame.push_back(static_cast<uint8_t>(length >> 8));
  frame.push_back(static_cast<uint8_t>(length & 0xFFu));
  frame.push_back(query[header - 1]);
  frame.insert(frame.end(), pdu.begin(), pdu.end());
  if (!field_io::sendFrame(fd, frame)) {
    drop(client, "left before its device identification answer (" + field_io::modbusError(errno) + ")");
    return;
  }
  spdlog::info("vplc: device identification read on socket {} from object {}: {}", fd,
               request.size() == 4 ? std::to_string(request[3]) : "?",
               pdu.size() == 2 ? "answered exception " + std::to_string(pdu[1]) : "answered");
}

void VirtualPlc::serveUntil(Clock::time_point until) {
  while (!tooling::stopRequested()) {
    const auto left = until - Clock::now();
    if (left <= Clock::duration::zero()) return;
    fd_set readable;
    FD_ZERO(&readable);
    int top = listening_.front().fd();
    FD_SET(top, &readable);
    for (const Socket& c : clients_) {
      FD_SET(c.fd(), &readable);
      top = std::max(top, c.fd());
    }
    const auto us = std::chrono::duration_cast<std::chrono::microseconds>(left).count();
    timeval tv{static_cast<time_t>(us / 1'000'000), static_cast<suseconds_t>(us % 1'000'000)};
    const int ready = ::select(top + 1, &readable, nullptr, nullptr, &tv);
    if (ready <= 0) {
      if (ready == -1 && errno != EINTR) throw std::runtime_error("select: " + field_io::modbusError(errno));
      continue;
    }
    if (FD_ISSET(listening_.front().fd(), &readable)) {
      int server = listening_.front().fd();
      const int fd = modbus_tcp_accept(ctx_.get(), &server);
      if (fd == -1) {
        spdlog::warn("vplc: accept failed: {}", field_io::modbusError(errno));
      } else if (static_cast<std::size_t>(fd) >= FD_SETSIZE || clients_.size() >= 16) {
        spdlog::warn("vplc: refused a client: {} connected already", clients_.size());
        Socket refused(fd);
      } else {
        clients_.emplace_back(fd);
        spdlog::info("vplc: client connected on socket {} ({} connected)", fd, clients_.size());
      }
    }
    // Backwards: answer() may remove the client it serves.
    for (std::size_t i = clients_.size(); i-- > 0;)
      if (FD_ISSET(clients_[i].fd(), &readable)) answer(i);
  }
}

void VirtualPlc::takeFeed(const uint16_t* holding) {
  if (!map_.c_af) return;
  if (map_.measuresFeed()) {
    // The analyser measures what the world feeds: here the steps given, at their model minute.
    const double now_min = static_cast<double>(scans_) * config_.period;
    for (; next_step_ < config_.feed_steps.size() && config_.feed_steps[next_step_].at_min <= now_min + 1e-9;
         ++next_step_) {
      const FeedStep& f = config_.feed_steps[next_step_];
      if (f.c_af != c_af_)
        spdlog::info("vplc: C_Af = {} mol/L from its --feed-step at {} min (was {})", f.c_af, f.at_min, c_af_);
      c_af_ = f.c_af;
    }
    publish(*map_.c_af, c_af_);
    return;
  }
  // The feed is the world, not a command: it stays in force through a heartbeat loss.
  const FieldValue c =
      decodeSignal(*map_.c_af, std::span<const uint16_t>(holding + map_.c_af->address, map_.c_af->words()));
  if (c.good() && c.value != c_af_) {
    spdlog::info("vplc: C_Af = {} mol/L from its register (was {})", c.value, c_af_);
    c_af_ = c.value;
    c_af_refused_ = false;
  } else if (!c.good() && !c_af_refused_) {
    c_af_refused_ = true;
    spdlog::warn("vplc: C_Af register holds {} ({}): keeping C_Af = {} mol/L", c.value, toString(c.quality), c_af_);
  }
}

void VirtualPlc::scan() {
  const auto now = Clock::now();
  uint16_t* holding = mapping_.get()->tab_registers;
  const uint16_t beat = holding[map_.heartbeat_address];
  if (beat != last_heartbeat_) {
    last_heartbeat_ = beat;
    last_beat_ = now;
    ever_beat_ = true;
    if (failsafe_) spdlog::info("vplc: heartbeat {}: following the D register", beat);
    failsafe_ = false;
  } else if (!failsafe_ && std::chrono::duration<double>(now - last_beat_).count() > config_.heartbeat_timeout_s) {
    failsafe_ = true;
    spdlog::warn("vplc: heartbeat stood still at {} for {} ms (> {} ms): fail-safe, holding D = {} 1/min", beat,
                 std::lround(std::chrono::duration<double, std::milli>(now - last_beat_).count()),
                 config_.heartbeat_timeout_s * 1e3, config_.safe_d);
  }
  if (failsafe_) {
    d_ = config_.safe_d;
  } else {
    const FieldValue d = decodeSignal(map_.d, std::span<const uint16_t>(holding + map_.d.address, map_.d.words()));
    if (d.good()) {
      d_ = d.value;
      d_refused_ = false;
    } else if (!d_refused_) {
      d_refused_ = true;
      spdlog::warn("vplc: D register holds {} ({}; allowed [{}, {}]): keeping D = {} 1/min", d.value,
                   toString(d.quality), map_.d.min, map_.d.max, d_);
    }
  }
  takeFeed(holding);
  process_.write({d_, c_af_});
  const FieldReading x = process_.read();
  for (const FieldEvent& e : process_.takeEvents()) spdlog::error("vplc: {}: {}", e.code, e.text);
  publish(map_.c_a, x.x.ca);
  publish(map_.c_b, x.x.cb);
  if (config_.fault_garbage_c_b) {
    uint16_t* table = map_.c_b.function == RegisterFunction::InputRegister ? mapping_.get()->tab_input_registers
                                                                           : mapping_.get()->tab_registers;
    std::fill_n(table + map_.c_b.address, map_.c_b.words(), uint16_t{0xFFFF});
  }
  if (map_.device_failsafe) mapping_.get()->tab_bits[map_.device_failsafe->address] = failsafe_ ? 1 : 0;
  ++scans_;
}

uint64_t VirtualPlc::run() {
  const auto period =
      std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(config_.wallPeriodSeconds()));
  const auto end = config_.duration_s > 0.0 ? Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                                 std::chrono::duration<double>(config_.duration_s))
                                            : Clock::time_point::max();
  auto next = Clock::now() + period;
  while (!tooling::stopRequested() && Clock::now() < end) {
    serveUntil(next);
    next += period;
    // Late by more than a scan (the host stalled): a new grid, not a burst of scans.
    if (Clock::now() > next) next = Clock::now() + period;
    scan();
  }
  spdlog::info("vplc: stopped after {} scans, {}", scans_, failsafe_ ? "in fail-safe" : "following D");
  return scans_;
}

}  // namespace cstr::vplc
