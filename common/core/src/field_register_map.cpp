#include "cstr/field_register_map.hpp"

#include <CLI/CLI.hpp>
#include <bit>
#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "cstr/validation.hpp"

namespace cstr {

std::string_view toString(RegisterFunction f) noexcept {
  switch (f) {
    case RegisterFunction::HoldingRegister: return "holding";
    case RegisterFunction::InputRegister: return "input";
    case RegisterFunction::Coil: return "coil";
  }
  return "?";
}

std::string_view toString(FieldDataType t) noexcept {
  switch (t) {
    case FieldDataType::Int16: return "int16";
    case FieldDataType::Uint16: return "uint16";
    case FieldDataType::Float32: return "float32";
  }
  return "?";
}

std::string_view toString(WordOrder o) noexcept { return o == WordOrder::HighWordFirst ? "high-first" : "low-first"; }

std::string_view toString(Quality q) noexcept {
  switch (q) {
    case Quality::Good: return "good";
    case Quality::OutOfRange: return "out-of-range";
    case Quality::NotFinite: return "not-finite";
    case Quality::NoData: return "no-data";
  }
  return "?";
}

namespace {

// The raw counts an integer type holds, as doubles (the scaling is done in double).
std::pair<double, double> rawLimits(FieldDataType t) {
  if (t == FieldDataType::Int16) return {-32768.0, 32767.0};
  return {0.0, 65535.0};
}

std::string number(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

Quality judge(const FieldSignal& s, double v) {
  if (!std::isfinite(v)) return Quality::NotFinite;
  return v >= s.min && v <= s.max ? Quality::Good : Quality::OutOfRange;
}

}  // namespace

FieldValue decodeSignal(const FieldSignal& s, std::span<const uint16_t> words) {
  if (words.size() != s.words())
    throw std::invalid_argument("signal " + s.name + ": " + std::to_string(words.size()) + " words given, " +
                                std::to_string(s.words()) + " needed");
  double raw = 0.0;
  switch (s.type) {
    case FieldDataType::Int16: raw = static_cast<int16_t>(words[0]); break;
    case FieldDataType::Uint16: raw = words[0]; break;
    case FieldDataType::Float32: {
      const uint32_t bits = s.word_order == WordOrder::HighWordFirst ? (uint32_t{words[0]} << 16) | words[1]
                                                                     : (uint32_t{words[1]} << 16) | words[0];
      raw = std::bit_cast<float>(bits);
      break;
    }
  }
  const double v = raw * s.scale + s.offset;
  return {v, judge(s, v)};
}

FieldValue decodeCoil(bool on) noexcept { return {on ? 1.0 : 0.0, Quality::Good}; }

std::array<uint16_t, 2> encodeSignal(const FieldSignal& s, double value) {
  if (judge(s, value) != Quality::Good)
    throw ParameterError(formatRangeError(s.name, value, "[" + number(s.min) + ", " + number(s.max) + "]"));
  const double raw = (value - s.offset) / s.scale;
  if (s.type == FieldDataType::Float32) {
    const auto bits = std::bit_cast<uint32_t>(static_cast<float>(raw));
    const auto hi = static_cast<uint16_t>(bits >> 16);
    const auto lo = static_cast<uint16_t>(bits & 0xFFFFu);
    return s.word_order == WordOrder::HighWordFirst ? std::array<uint16_t, 2>{hi, lo} : std::array<uint16_t, 2>{lo, hi};
  }
  const double counts = std::round(raw);
  const auto [lo, hi] = rawLimits(s.type);
  if (!(counts >= lo && counts <= hi))
    throw ParameterError(
        formatRangeError(s.name + " [raw counts]", counts,
                         "[" + number(lo) + ", " + number(hi) + "] (" + std::string(toString(s.type)) + ")"));
  if (s.type == FieldDataType::Int16) return {static_cast<uint16_t>(static_cast<int16_t>(counts)), 0};
  return {static_cast<uint16_t>(counts), 0};
}

namespace {

void validateSignal(const FieldSignal& s, std::initializer_list<RegisterFunction> allowed) {
  const std::string t = "[" + s.name + "] ";
  bool ok = false;
  std::string names;
  for (RegisterFunction f : allowed) {
    ok = ok || f == s.function;
    names += (names.empty() ? "" : ", ") + std::string(toString(f));
  }
  if (!ok)
    throw ParameterError(t + "function = \"" + std::string(toString(s.function)) +
                         "\" is not allowed; allowed: " + names);
  if (s.function == RegisterFunction::Coil) return;
  requireInRange(t + "address", s.address, 0, 65536.0 - static_cast<double>(s.words()));
  if (!(std::isfinite(s.scale) && s.scale != 0.0))
    throw ParameterError(formatRangeError(t + "scale", s.scale, "a finite number other than 0"));
  requireFinite(t + "offset", s.offset);
  requireFinite(t + "min", s.min);
  requireFinite(t + "max", s.max);
  if (!(s.min < s.max)) throw ParameterError(formatRangeError(t + "max", s.max, "> min = " + number(s.min)));
  if (s.type == FieldDataType::Float32) return;
  // Every valid value must have raw counts, or a valid command could not be written.
  const auto [lo, hi] = rawLimits(s.type);
  for (const auto& [key, v] : {std::pair{"min", s.min}, std::pair{"max", s.max}}) {
    const double counts = std::round((v - s.offset) / s.scale);
    if (!(counts >= lo && counts <= hi))
      throw ParameterError(t + key + " = " + number(v) + " needs " + number(counts) + " raw counts; allowed: [" +
                           number(lo) + ", " + number(hi) + "] for " + std::string(toString(s.type)) + " with scale " +
                           number(s.scale) + " and offset " + number(s.offset));
  }
}

// Two signals in one data table must not share a register.
void requireDisjoint(const std::vector<std::pair<std::string, std::pair<RegisterFunction, std::pair<int, int>>>>& s) {
  for (std::size_t i = 0; i < s.size(); ++i)
    for (std::size_t j = i + 1; j < s.size(); ++j) {
      const auto& [fa, ra] = s[i].second;
      const auto& [fb, rb] = s[j].second;
      if (fa == fb && ra.first < rb.second && rb.first < ra.second)
        throw ParameterError(s[j].first + " address = " + std::to_string(rb.first) + " overlaps " + s[i].first + " (" +
                             std::string(toString(fa)) + " registers " + std::to_string(ra.first) + ".." +
                             std::to_string(ra.second - 1) + "); allowed: a register no other signal uses");
    }
}

// A literal host is checked here; a name's address is known only when connecting (DNS may be down
// at start, or change), so the backend checks the peer it connected to (docs/field_io.md).
void validateDevice(const FieldDeviceAddress& d) {
  if (d.host.empty()) throw ParameterError("[device] host is empty; allowed: an IPv4 address or host name");
  if (const auto a = parseIpv4Address(d.host); a && !d.allow.empty() && !allowListContains(d.allow, *a))
    throw ParameterError("[device] host = \"" + d.host + "\" is not in [device] allow = " + formatAllowList(d.allow) +
                         "; allowed: an address in one of them");
}

void validateIdentity(const FieldDeviceIdentity& id) {
  for (const auto& [key, v] : {std::pair{"vendor", &id.vendor}, std::pair{"product-code", &id.product_code},
                               std::pair{"revision", &id.revision}}) {
    if (!*v) continue;
    if ((*v)->empty())
      throw ParameterError(std::string("[identity] ") + key +
                           " = \"\" is empty; allowed: the device's text (leave the key out: not checked)");
    requireInRange(std::string("[identity] ") + key + " [bytes]", static_cast<double>((*v)->size()), 1.0,
                   static_cast<double>(kMaxDeviceIdValue));
  }
}

}  // namespace

void FieldRegisterMap::validate() const {
  validateDevice(device);
  validateIdentity(identity);
  requireInRange("[device] port", device.port, 1, 65535);
  requireInRange("[device] unit-id", device.unit_id, 1, 255);
  requireInRange("[polling] period-ms", polling.period_s * 1e3, 1.0, 10000.0);
  requireInRange("[polling] retries", polling.retries, 0, 10);
  // A request and its retries end within the period, so a slow device costs one sample, not a
  // backlog. A retry waits one timeout more for the late answer before it asks again.
  requireInRange("[polling] timeout-ms", polling.timeout_s * 1e3, 0.1,
                 polling.period_s * 1e3 / (2 * polling.retries + 1));
  requireInRange("[polling] reconnect-max-ms", polling.reconnect_max_s * 1e3, polling.period_s * 1e3, 600000.0);
  requireInRange("[heartbeat] address", heartbeat_address, 0, 65535);
  // Two periods at least, or one late poll would trip the device into its safe state.
  requireInRange("[heartbeat] timeout-ms", heartbeat_timeout_s * 1e3, 2e3 * polling.period_s, 60000.0);
  validateSignal(c_a, {RegisterFunction::InputRegister, RegisterFunction::HoldingRegister});
  validateSignal(c_b, {RegisterFunction::InputRegister, RegisterFunction::HoldingRegister});
  validateSignal(d, {RegisterFunction::HoldingRegister});
  std::vector<std::pair<std::string, std::pair<RegisterFunction, std::pair<int, int>>>> used;
  for (const FieldSignal* s : {&c_a, &c_b, &d})
    used.push_back({"[" + s->name + "]", {s->function, {s->address, s->address + static_cast<int>(s->words())}}});
  used.push_back({"[heartbeat]", {RegisterFunction::HoldingRegister, {heartbeat_address, heartbeat_address + 1}}});
  if (device_failsafe) {
    validateSignal(*device_failsafe, {RegisterFunction::Coil});
    requireInRange("[" + device_failsafe->name + "] address", device_failsafe->address, 0, 65535);
  }
  if (c_af) {
    validateSignal(*c_af, {RegisterFunction::HoldingRegister, RegisterFunction::InputRegister});
    used.push_back(
        {"[" + c_af->name + "]", {c_af->function, {c_af->address, c_af->address + static_cast<int>(c_af->words())}}});
  }
  requireDisjoint(used);
}

namespace {

// One table of the file: its keys with their text, and which of them were used.
class Table {
 public:
  Table(std::string file, std::string name) : file_(std::move(file)), name_(std::move(name)) {}
  void add(const std::string& key, const std::vector<std::string>& inputs) {
    if (values_.count(key) != 0) fail(key, "is given twice or as a list", "one value");
    values_[key] = inputs;
  }
  [[nodiscard]] bool has(const std::string& key) const { return values_.count(key) != 0; }
  std::string text(const std::string& key, const std::string& allowed) {
    auto it = values_.find(key);
    if (it == values_.end()) fail(key, "is missing", allowed);
    // CLI11 joins a key given twice in a row into a list.
    if (it->second.size() != 1) fail(key, "is given twice or as a list", "one value");
    used_.insert(key);
    return it->second.front();
  }
  /// A list of strings (or one). CLI11 reads a space before a comma as an empty item: left out.
  std::vector<std::string> list(const std::string& key) {
    std::vector<std::string> items;
    for (const std::string& t : values_.at(key))
      if (!t.empty()) items.push_back(t);
    used_.insert(key);
    return items;
  }
  double number(const std::string& key, const std::string& allowed) {
    const std::string t = text(key, allowed);
    std::size_t end = 0;
    double v = std::numeric_limits<double>::quiet_NaN();
    try {
      v = std::stod(t, &end);
    } catch (const std::exception&) {
      end = 0;
    }
    if (end == 0 || end != t.size() || !std::isfinite(v)) fail(key, "= \"" + t + "\" is not a number", allowed);
    return v;
  }
  double number(const std::string& key, const std::string& allowed, double fallback) {
    return has(key) ? number(key, allowed) : fallback;
  }
  int integer(const std::string& key, double lo, double hi) {
    const std::string allowed = "an integer in [" + cstr::number(lo) + ", " + cstr::number(hi) + "]";
    const double v = number(key, allowed);
    if (v != std::floor(v) || v < lo || v > hi) fail(key, "= " + cstr::number(v) + " is out of range", allowed);
    return static_cast<int>(v);
  }
  int integer(const std::string& key, double lo, double hi, int fallback) {
    return has(key) ? integer(key, lo, hi) : fallback;
  }
  template <typename E>
  E choice(const std::string& key, std::initializer_list<E> options) {
    std::string names;
    for (E o : options) names += (names.empty() ? "" : ", ") + std::string(toString(o));
    const std::string t = text(key, names);
    for (E o : options)
      if (t == toString(o)) return o;
    fail(key, "= \"" + t + "\" is not allowed", names);
  }
  /// Keys nobody read: a typo must stop the service, not be ignored.
  void requireAllUsed(const std::string& keys) const {
    for (const auto& [key, v] : values_)
      if (used_.count(key) == 0) fail(key, "is unknown", keys);
  }
  [[noreturn]] void fail(const std::string& key, const std::string& what, const std::string& allowed) const {
    throw ParameterError("config '" + file_ + "': [" + name_ + "] " + key + " " + what + "; allowed: " + allowed);
  }
  [[nodiscard]] const std::string& name() const { return name_; }

 private:
  std::string file_;
  std::string name_;
  std::map<std::string, std::vector<std::string>> values_;
  std::set<std::string> used_;
};

double milliseconds(Table& t, const std::string& key, double fallback_s) {
  return t.number(key, "a number of milliseconds", fallback_s * 1e3) / 1e3;
}

FieldSignal readSignal(Table& t) {
  FieldSignal s;
  s.name = t.name();
  s.function = t.choice("function",
                        {RegisterFunction::HoldingRegister, RegisterFunction::InputRegister, RegisterFunction::Coil});
  if (s.function == RegisterFunction::Coil) {
    s.address = static_cast<uint16_t>(t.integer("address", 0, 65535));
    s.type = FieldDataType::Uint16;
    s.min = 0.0;
    s.max = 1.0;
    t.requireAllUsed("function, address (a coil has no type or scaling)");
    return s;
  }
  s.type = t.choice("type", {FieldDataType::Int16, FieldDataType::Uint16, FieldDataType::Float32});
  s.address = static_cast<uint16_t>(t.integer("address", 0, 65536.0 - static_cast<double>(s.words())));
  if (s.type == FieldDataType::Float32)
    s.word_order = t.choice("word-order", {WordOrder::HighWordFirst, WordOrder::LowWordFirst});
  s.scale = t.number("scale", "a finite number other than 0", 1.0);
  s.offset = t.number("offset", "a finite number", 0.0);
  s.min = t.number("min", "the lowest valid value [engineering units]");
  s.max = t.number("max", "the highest valid value [engineering units]");
  t.requireAllUsed(s.type == FieldDataType::Float32
                       ? "function, address, type, word-order, scale, offset, min, max"
                       : "function, address, type, scale, offset, min, max (word-order is for float32 only)");
  return s;
}

std::vector<Ipv4Prefix> readAllowList(Table& t) {
  static const std::string kAllowed = "IPv4 addresses and prefixes, e.g. [\"127.0.0.1\", \"10.1.2.0/24\"]";
  std::vector<Ipv4Prefix> allow;
  for (const std::string& item : t.list("allow")) {
    try {
      allow.push_back(parseIpv4Prefix(item));
    } catch (const std::invalid_argument& e) {
      t.fail("allow", "= \"" + item + "\" " + e.what(), kAllowed);
    }
  }
  // An empty list would refuse every device: say so at start, not as an outage.
  if (allow.empty()) t.fail("allow", "= [] is empty", kAllowed + " (leave the key out: any address)");
  return allow;
}

FieldDeviceIdentity readIdentity(Table& t) {
  FieldDeviceIdentity id;
  for (const auto& [key, v] : {std::pair{"vendor", &id.vendor}, std::pair{"product-code", &id.product_code},
                               std::pair{"revision", &id.revision}})
    if (t.has(key)) *v = t.text(key, "the device's text");
  t.requireAllUsed("vendor, product-code, revision (each optional)");
  return id;
}

}  // namespace

FieldRegisterMap parseFieldRegisterMap(std::istream& in, std::string_view origin) {
  const std::string file(origin);
  std::vector<CLI::ConfigItem> items;
  try {
    items = CLI::ConfigTOML().from_config(in);
  } catch (const std::exception& e) {
    throw ParameterError("config '" + file + "': " + e.what());
  }
  static const std::string kTables = "device, polling, heartbeat, c_a, c_b, d, device_failsafe, c_af, identity";
  std::map<std::string, Table> tables;
  for (const auto& item : items) {
    if (item.name == "++" || item.name == "--") continue;  // CLI11's section markers
    if (item.parents.size() != 1)
      throw ParameterError("config '" + file + "': key '" + item.fullname() +
                           "' is not in a table; allowed: keys in the tables " + kTables);
    const std::string& table = item.parents.front();
    static const std::set<std::string> kKnown{"device", "polling", "heartbeat",       "c_a",     "c_b",
                                              "d",      "c_af",    "device_failsafe", "identity"};
    if (kKnown.count(table) == 0)
      throw ParameterError("config '" + file + "': table [" + table + "] is unknown; allowed: " + kTables);
    tables.try_emplace(table, file, table).first->second.add(item.name, item.inputs);
  }
  auto table = [&](const std::string& name) -> Table& {
    auto it = tables.find(name);
    if (it == tables.end())
      throw ParameterError("config '" + file + "': table [" + name + "] is missing; needed: " + kTables +
                           " (device_failsafe, c_af and identity optional)");
    return it->second;
  };
  FieldRegisterMap m;
  Table& dev = table("device");
  m.device.host = dev.text("host", "an IPv4 address or host name");
  m.device.port = dev.integer("port", 1, 65535, m.device.port);
  m.device.unit_id = dev.integer("unit-id", 1, 255, m.device.unit_id);
  if (dev.has("allow")) m.device.allow = readAllowList(dev);
  dev.requireAllUsed("host, port, unit-id, allow");
  Table& poll = table("polling");
  m.polling.period_s = milliseconds(poll, "period-ms", m.polling.period_s);
  m.polling.timeout_s = milliseconds(poll, "timeout-ms", m.polling.timeout_s);
  m.polling.retries = poll.integer("retries", 0, 10, m.polling.retries);
  m.polling.reconnect_max_s = milliseconds(poll, "reconnect-max-ms", m.polling.reconnect_max_s);
  poll.requireAllUsed("period-ms, timeout-ms, retries, reconnect-max-ms");
  Table& hb = table("heartbeat");
  m.heartbeat_address = static_cast<uint16_t>(hb.integer("address", 0, 65535));
  m.heartbeat_timeout_s = milliseconds(hb, "timeout-ms", m.heartbeat_timeout_s);
  hb.requireAllUsed("address, timeout-ms");
  m.c_a = readSignal(table("c_a"));
  m.c_b = readSignal(table("c_b"));
  m.d = readSignal(table("d"));
  if (tables.count("device_failsafe") != 0) m.device_failsafe = readSignal(table("device_failsafe"));
  if (tables.count("c_af") != 0) m.c_af = readSignal(table("c_af"));
  if (tables.count("identity") != 0) m.identity = readIdentity(table("identity"));
  try {
    m.validate();
  } catch (const ParameterError& e) {
    throw ParameterError("config '" + file + "': " + e.what());
  }
  return m;
}

FieldRegisterMap readFieldRegisterMap(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw ParameterError("config '" + path + "' cannot be read");
  return parseFieldRegisterMap(f, path);
}

}  // namespace cstr
