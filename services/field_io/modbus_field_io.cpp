#include "cstr/field_io/modbus_field_io.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <sstream>
#include <utility>

#include "cstr/field_io/modbus_context.hpp"
#include "cstr/field_io/modbus_raw.hpp"
#include "cstr/validation.hpp"

namespace cstr::field_io {

namespace {

std::string text(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// The device answered with a Modbus exception: the connection is sound, the request was not.
bool isException(int e) { return e > MODBUS_ENOBASE && e <= EMBXGTAR; }

}  // namespace

FieldValue ModbusFieldIo::Block::decode(const FieldSignal& s) const {
  const auto at = static_cast<std::size_t>(s.address - first);
  return decodeSignal(s, std::span<const uint16_t>(words.data() + at, s.words()));
}

ModbusFieldIo::ModbusFieldIo(FieldRegisterMap map) : map_(std::move(map)), backoff_s_(map_.polling.period_s) {
  map_.validate();
  // One request per data table and period; the read-back of D rides in the holding block, a
  // measured C_Af in the input block with C_A and C_B (one request when they are contiguous).
  std::vector<const FieldSignal*> polled{&map_.c_a, &map_.c_b, &map_.d};
  if (map_.measuresFeed()) polled.push_back(&*map_.c_af);
  for (RegisterFunction f : {RegisterFunction::InputRegister, RegisterFunction::HoldingRegister}) {
    int lo = 65536;
    int hi = -1;
    for (const FieldSignal* s : polled)
      if (s->function == f) {
        lo = std::min(lo, int{s->address});
        hi = std::max(hi, s->address + static_cast<int>(s->words()));
      }
    if (hi < 0) continue;
    if (hi - lo > MODBUS_MAX_READ_REGISTERS)
      throw ParameterError(formatRangeError("the " + std::string(toString(f)) + " signals' span [registers]", hi - lo,
                                            "at most 125 (one read request per period)"));
    blocks_.push_back({f, lo, std::vector<uint16_t>(static_cast<std::size_t>(hi - lo))});
  }
}

ModbusFieldIo::~ModbusFieldIo() = default;

std::string ModbusFieldIo::source() const {
  return "modbus " + map_.device.host + ":" + std::to_string(map_.device.port) + " unit " +
         std::to_string(map_.device.unit_id);
}

std::vector<FieldEvent> ModbusFieldIo::takeEvents() { return std::exchange(events_, {}); }

bool ModbusFieldIo::connect() {
  if (ctx_) return true;
  const auto now = Clock::now();
  if (now < next_attempt_) return false;
  ++attempts_;
  ModbusContext ctx = ModbusContext::tcpClient(map_.device.host, map_.device.port);
  const auto us = static_cast<uint32_t>(std::lround(map_.polling.timeout_s * 1e6));
  modbus_set_slave(ctx.get(), map_.device.unit_id);
  modbus_set_response_timeout(ctx.get(), us / 1'000'000, us % 1'000'000);
  modbus_set_byte_timeout(ctx.get(), us / 1'000'000, us % 1'000'000);
  if (modbus_connect(ctx.get()) == -1) {
    const int e = errno;
    ++counters_.failed_connects;
    if (!outage_told_) {
      outage_told_ = true;
      lost_at_ = now;
      events_.push_back({"io.disconnected",
                         "cannot connect to " + source() + ": " + modbusError(e) + "; retrying with backoff up to " +
                             text(map_.polling.reconnect_max_s) + " s",
                         FieldSeverity::Alarm});
    }
    backOff(now);
    return false;
  }
  ctx_ = std::make_unique<ModbusContext>(std::move(ctx));
  ++counters_.connects;
  answered_ = false;
  verified_ = !map_.identity.checked();  // nothing to check: a device without 0x2B keeps working
  written_d_.reset();                    // what the device holds now is not ours until we write
  return peerAllowed();
}

void ModbusFieldIo::backOff(Clock::time_point now) {
  // Doubling from one period: a device that restarts is found within a few periods, a dead one
  // costs one attempt per reconnect-max-ms.
  next_attempt_ = now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(backoff_s_));
  backoff_s_ = std::min(2.0 * backoff_s_, map_.polling.reconnect_max_s);
}

bool ModbusFieldIo::peerAllowed() {
  if (map_.device.allow.empty()) return true;
  // The address actually connected: a host name resolves at each connect, and what it resolved
  // to is what must be allowed.
  std::string peer;
  const auto address = peerIpv4(modbus_get_socket(ctx_->get()), peer);
  if (address && allowListContains(map_.device.allow, *address)) return true;
  refuse("io.address_refused", "connected to " + peer + " for [device] host = \"" + map_.device.host +
                                   "\", which is not in [device] allow = " + formatAllowList(map_.device.allow) +
                                   "; closed before any request");
  return false;
}

void ModbusFieldIo::refuse(const std::string& code, const std::string& why) {
  ctx_.reset();
  ++counters_.refused;
  const auto now = Clock::now();
  // As for a refused connection: the device is there but not one to write to, and asking every
  // period would not change that.
  backOff(now);
  markDown(now);
  if (refused_ == why) return;
  refused_ = why;
  events_.push_back({code, why + "; nothing is written to it, reconnecting with backoff", FieldSeverity::Alarm});
}

bool ModbusFieldIo::verifyIdentity() {
  if (verified_) return true;
  std::vector<DeviceIdObject> found;
  uint8_t object = 0;
  // Bounded: a device that always says "more follows" costs four requests, not the loop.
  for (int part = 0; part < 4; ++part) {
    const std::optional<DeviceIdReply> r = readDeviceId(object);
    if (!r) return false;  // lost, and told
    if (r->kind == DeviceIdReply::Kind::Exception) {
      const int e = r->exception_code;
      refuse("io.identity_mismatch",
             source() + " does not identify itself: read device identification (function 0x2B/0x0E) answered " +
                 (e < MODBUS_EXCEPTION_MAX ? modbusError(MODBUS_ENOBASE + e) : "exception " + std::to_string(e)) +
                 "; [identity] expects " + describeIdentity(map_.identity));
      return false;
    }
    if (r->kind == DeviceIdReply::Kind::Malformed) {
      lose("io.bad_response", "read device identification (function 0x2B/0x0E): " + r->error);
      return false;
    }
    found.insert(found.end(), r->objects.begin(), r->objects.end());
    if (!r->more_follows || r->next_object_id == object) break;
    object = r->next_object_id;
  }
  if (const std::string diff = identityMismatch(map_.identity, found); !diff.empty()) {
    refuse("io.identity_mismatch",
           source() + " is not the device configured: " + diff + " (it identifies as " + describeIdentity(found) + ")");
    return false;
  }
  verified_ = true;
  identity_ = describeIdentity(found);
  return true;
}

std::optional<DeviceIdReply> ModbusFieldIo::readDeviceId(uint8_t object) {
  const std::string what = "read device identification (function 0x2B/0x0E) from object " + std::to_string(object);
  std::vector<uint8_t> request{static_cast<uint8_t>(map_.device.unit_id)};  // libmodbus's raw form: unit, PDU
  for (uint8_t b : deviceIdRequest(kReadDeviceIdBasic, object)) request.push_back(b);
  uint8_t frame[MODBUS_TCP_MAX_ADU_LENGTH];
  for (int attempt = 0;; ++attempt) {
    errno = 0;
    int n = modbus_send_raw_request(ctx_->get(), request.data(), static_cast<int>(request.size()));
    if (n != -1) n = receiveFrame(frame);
    const int header = modbus_get_header_length(ctx_->get());
    if (n > header)
      return parseDeviceIdReply(std::span<const uint8_t>(frame + header, static_cast<std::size_t>(n - header)));
    const int e = n == -1 ? errno : EMBBADDATA;
    if (e == ETIMEDOUT && attempt < map_.polling.retries) {
      ++counters_.retries;
      modbus_flush(ctx_->get());  // a late part of the answer; the request is asked again
      continue;
    }
    lost(what, e);
    return std::nullopt;
  }
}

int ModbusFieldIo::receiveFrame(uint8_t* frame) {
  // libmodbus 3.1.6 knows no length for function 0x2B: it reads the answer up to its first byte
  // after the function code. The rest, by the frame's own header, is read here.
  const int n = modbus_receive_confirmation(ctx_->get(), frame);
  if (n == -1) return -1;
  const auto total = mbapFrameLength(std::span<const uint8_t>(frame, static_cast<std::size_t>(n)));
  if (!total || *total < static_cast<std::size_t>(n)) {
    errno = EMBBADDATA;
    return -1;
  }
  if (!readFrameRest(modbus_get_socket(ctx_->get()), frame, static_cast<std::size_t>(n), *total,
                     map_.polling.timeout_s))
    return -1;
  return static_cast<int>(*total);
}

void ModbusFieldIo::answered() {
  if (answered_) return;
  // Only now is the device back: a TCP connection to a device that never answers is no recovery.
  answered_ = true;
  const double outage = std::chrono::duration<double>(Clock::now() - lost_at_).count();
  const std::string identity = identity_.empty() ? "" : "; it identifies as configured: " + identity_;
  if (!ever_connected_) events_.push_back({"io.connected", "connected to " + source() + identity, FieldSeverity::Info});
  else if (outage_told_)
    events_.push_back({"io.reconnected",
                       "connected to " + source() + " again after " + text(std::round(outage * 1e3) / 1e3) + " s and " +
                           std::to_string(attempts_) + " attempt(s)" + identity,
                       FieldSeverity::Info, outage});
  ever_connected_ = true;
  outage_told_ = false;
  refused_.clear();
  attempts_ = 0;
  backoff_s_ = map_.polling.period_s;
}

void ModbusFieldIo::lose(const std::string& code, const std::string& why) {
  ctx_.reset();
  const auto now = Clock::now();
  if (answered_) {
    // A working connection broke: one attempt at once, a live device comes back at once.
    attempts_ = 0;
    backoff_s_ = map_.polling.period_s;
    next_attempt_ = now;
  } else {
    // This connection never carried an answer (a device that accepts and stays silent): back off
    // as for a refused connection, or it would be a reconnect per period.
    backOff(now);
  }
  if (markDown(now))
    events_.push_back(
        {code, why + "; disconnected from " + source() + ", reconnecting with backoff", FieldSeverity::Alarm});
}

bool ModbusFieldIo::markDown(Clock::time_point now) {
  answered_ = false;
  verified_ = false;
  if (outage_told_) return false;
  outage_told_ = true;
  lost_at_ = now;
  return true;
}

template <typename Request>
bool ModbusFieldIo::transact(const std::string& what, int expected, Request&& request) {
  for (int attempt = 0;; ++attempt) {
    errno = 0;
    const int n = request(ctx_->get());
    if (n == expected) return true;
    const int e = n == -1 ? errno : EMBBADDATA;
    if (e == ETIMEDOUT && attempt < map_.polling.retries) {
      ++counters_.retries;
      // Over TCP nothing is lost: a timeout is a slow device whose answer is still coming. Take it
      // (within one more timeout) before asking again, or it would pass for the retry's answer.
      uint8_t late[MODBUS_TCP_MAX_ADU_LENGTH];
      modbus_receive_confirmation(ctx_->get(), late);
      modbus_flush(ctx_->get());
      continue;
    }
    if (isException(e)) {
      answered();  // an exception is an answer: the connection is sound
      fault("io.exception:" + what, "io.exception", what + ": the device answered " + modbusError(e), 0.0);
      return false;
    }
    lost(what, e);
    return false;
  }
}

void ModbusFieldIo::lost(const std::string& what, int e) {
  // A timeout after the retries, a reset, a garbled answer: the stream cannot be trusted.
  lose(e == ETIMEDOUT                           ? "io.timeout"
       : e == EMBBADDATA || e >= MODBUS_ENOBASE ? "io.bad_response"
                                                : "io.disconnected",
       what + ": " + modbusError(e) +
           (e == ETIMEDOUT ? " (no answer within " + text(map_.polling.timeout_s * 1e3) + " ms, " +
                                 std::to_string(map_.polling.retries + 1) + " attempt(s))"
                           : ""));
}

void ModbusFieldIo::fault(const std::string& key, const std::string& code, const std::string& why, double value) {
  if (fault_ == key) return;
  fault_ = key;
  events_.push_back({code, why + "; no command is computed from this reading", FieldSeverity::Alarm, value});
}

void ModbusFieldIo::clearFault() {
  if (fault_.empty()) return;
  events_.push_back(
      {"io.recovered", "readings from " + source() + " are good again (after " + fault_ + ")", FieldSeverity::Info});
  fault_.clear();
}

FieldReading ModbusFieldIo::bad(Quality q, const std::string& signal) {
  ++counters_.bad_reads;
  FieldReading r;
  r.quality = q;
  r.bad_signal = signal;
  r.device_failsafe = device_failsafe_;
  return r;
}

FieldValue ModbusFieldIo::decoded(const FieldSignal& s) const {
  FieldValue v;
  for (const Block& b : blocks_)
    if (b.holds(s)) v = b.decode(s);
  return v;
}

std::string ModbusFieldIo::badValueText(const FieldSignal& s, const FieldValue& v) {
  return s.name + " = " + text(v.value) + " is " + std::string(toString(v.quality)) + "; allowed: [" + text(s.min) +
         ", " + text(s.max) + "]";
}

std::optional<FieldValue> ModbusFieldIo::measuredFeed() {
  if (!map_.measuresFeed()) return std::nullopt;
  const FieldSignal& s = *map_.c_af;
  const FieldValue v = decoded(s);
  // Its own fault, told once until good again: a bad C_Af does not make the reading bad.
  if (!v.good() && !feed_bad_)
    events_.push_back(
        {"io.bad_quality",
         badValueText(s, v) + "; C_Af is not the controlled output: measurements go on with the last good C_Af",
         FieldSeverity::Alarm, v.value});
  else if (v.good() && feed_bad_)
    events_.push_back({"io.recovered",
                       s.name + " readings from " + source() + " are good again (" + text(v.value) + " mol/L)",
                       FieldSeverity::Info, v.value});
  feed_bad_ = !v.good();
  return v;
}

FieldReading ModbusFieldIo::read() {
  ++counters_.reads;
  if (!connect() || !verifyIdentity()) return bad(Quality::NoData, "device");
  for (Block& b : blocks_) {
    const int n = static_cast<int>(b.words.size());
    const std::string what = "read " + std::string(toString(b.function)) + " registers " + std::to_string(b.first) +
                             ".." + std::to_string(b.first + n - 1);
    const bool ok = transact(what, n, [&](modbus_t* c) {
      return b.function == RegisterFunction::InputRegister ? modbus_read_input_registers(c, b.first, n, b.words.data())
                                                           : modbus_read_registers(c, b.first, n, b.words.data());
    });
    if (!ok) return bad(Quality::NoData, "device");
  }
  uint8_t bit = 0;
  if (map_.device_failsafe) {
    const std::string what = "read coil " + std::to_string(map_.device_failsafe->address);
    if (!transact(what, 1, [&](modbus_t* c) { return modbus_read_bits(c, map_.device_failsafe->address, 1, &bit); }))
      return bad(Quality::NoData, "device");
  }
  answered();
  if (map_.device_failsafe) {
    if ((bit != 0) != device_failsafe_)
      events_.push_back({bit != 0 ? "io.device_failsafe" : "io.device_failsafe_cleared",
                         bit != 0 ? "the device reports it holds its own safe D (it lost our heartbeat)"
                                  : "the device follows our D again",
                         bit != 0 ? FieldSeverity::Alarm : FieldSeverity::Info});
    device_failsafe_ = bit != 0;
  }
  const std::optional<FieldValue> feed = measuredFeed();
  FieldReading r;
  r.device_failsafe = device_failsafe_;
  r.c_af = feed;
  FieldValue values[2];
  const FieldSignal* signals[2] = {&map_.c_a, &map_.c_b};
  for (int i = 0; i < 2; ++i) {
    values[i] = decoded(*signals[i]);
    if (!values[i].good()) {
      const FieldSignal& s = *signals[i];
      fault("io.bad_quality:" + s.name, "io.bad_quality", badValueText(s, values[i]), values[i].value);
      FieldReading b = bad(values[i].quality, s.name);
      b.c_af = feed;
      return b;
    }
  }
  // Read-back: another Modbus client writing our output register is a second hand on the valve.
  for (const Block& b : blocks_)
    if (b.holds(map_.d) && written_d_) {
      const auto at = static_cast<std::size_t>(map_.d.address - b.first);
      const bool same =
          std::equal(b.words.begin() + static_cast<std::ptrdiff_t>(at),
                     b.words.begin() + static_cast<std::ptrdiff_t>(at + map_.d.words()), written_d_->begin());
      if (!same && !readback_bad_)
        events_.push_back(
            {"io.readback_mismatch",
             "holding register " + std::to_string(map_.d.address) + " (d) reads " + text(b.decode(map_.d).value) +
                 ", not the " +
                 text(decodeSignal(map_.d, std::span<const uint16_t>(written_d_->data(), map_.d.words())).value) +
                 " written: another client writes the device's D",
             FieldSeverity::Alarm, b.decode(map_.d).value});
      else if (same && readback_bad_)
        events_.push_back({"io.readback_ok", "d reads back as written again", FieldSeverity::Info});
      readback_bad_ = !same;
    }
  clearFault();
  r.x = {values[0].value, values[1].value};
  r.quality = Quality::Good;
  return r;
}

void ModbusFieldIo::write(const FieldCommand& command) {
  if (!ctx_ || !verified_) return;  // not connected, or not yet known to be the device configured
  std::array<uint16_t, 2> d{};
  try {
    d = encodeSignal(map_.d, command.d);
  } catch (const ParameterError& e) {
    // Neither D nor the heartbeat: the device's own watch takes it to its safe D.
    events_.push_back({"io.command_refused", std::string(e.what()) + "; not written, heartbeat withheld",
                       FieldSeverity::Alarm, command.d});
    return;
  }
  std::optional<std::array<uint16_t, 2>> c_af;
  if (map_.c_af && !map_.measuresFeed()) {
    try {
      c_af = encodeSignal(*map_.c_af, command.c_af);
    } catch (const ParameterError& e) {
      // The feed is no command of ours: D still goes out, the device keeps the C_Af it has.
      events_.push_back(
          {"io.command_refused", std::string(e.what()) + "; C_Af not written", FieldSeverity::Alarm, command.c_af});
    }
  }
  ++heartbeat_;
  const int n = static_cast<int>(map_.d.words());
  const int nf = c_af ? static_cast<int>(map_.c_af->words()) : 0;
  if (map_.heartbeat_address == map_.d.address + n) {
    // Adjacent: D and the heartbeat in one request, so the device never sees one without the
    // other; C_Af rides along when it follows the heartbeat (no extra round trip).
    const bool with_c_af = c_af && map_.c_af->address == map_.heartbeat_address + 1;
    uint16_t out[5] = {d[0], d[1], 0, 0, 0};
    out[n] = heartbeat_;
    if (with_c_af) std::copy_n(c_af->begin(), nf, out + n + 1);
    const int words = n + 1 + (with_c_af ? nf : 0);
    if (!transact(with_c_af ? "write d, heartbeat and c_af" : "write d and heartbeat", words,
                  [&](modbus_t* c) { return modbus_write_registers(c, map_.d.address, words, out); }))
      return;
    if (with_c_af) c_af.reset();
  } else {
    if (!transact("write d", n, [&](modbus_t* c) { return modbus_write_registers(c, map_.d.address, n, d.data()); }))
      return;
    if (!transact("write heartbeat", 1,
                  [&](modbus_t* c) { return modbus_write_register(c, map_.heartbeat_address, heartbeat_); }))
      return;
  }
  written_d_ = d;
  // A failure is an event and a reconnect, as for D.
  if (c_af)
    (void)transact("write c_af", nf,
                   [&](modbus_t* c) { return modbus_write_registers(c, map_.c_af->address, nf, c_af->data()); });
}

}  // namespace cstr::field_io
