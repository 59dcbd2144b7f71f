// The field register map: every data type and word order through the codec, scaling both ways,
// bad quality, and each configuration error naming its key, value and allowed range.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <sstream>

#include "cstr/field_register_map.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

FieldSignal signal(FieldDataType type, double scale, double offset, double min, double max,
                   WordOrder order = WordOrder::HighWordFirst) {
  FieldSignal s;
  s.name = "x";
  s.function = RegisterFunction::HoldingRegister;
  s.type = type;
  s.word_order = order;
  s.scale = scale;
  s.offset = offset;
  s.min = min;
  s.max = max;
  return s;
}

FieldValue decode(const FieldSignal& s, std::array<uint16_t, 2> w) {
  return decodeSignal(s, std::span<const uint16_t>(w.data(), s.words()));
}

TEST(FieldCodec, Uint16ScaledRoundTripsWithinHalfACount) {
  const FieldSignal s = signal(FieldDataType::Uint16, 1e-4, 0.0, 0.0, 5.0);  // D: 0.0001 1/min per count
  EXPECT_EQ(encodeSignal(s, 4.0 / 7.0)[0], 5714);
  EXPECT_EQ(encodeSignal(s, 5.0)[0], 50000);  // above int16's range: uint16 holds it
  for (double v : {0.0, 0.12345, 4.0 / 7.0, 2.5, 5.0}) {
    const FieldValue back = decode(s, encodeSignal(s, v));
    EXPECT_TRUE(back.good()) << v;
    EXPECT_NEAR(back.value, v, 0.5e-4 + 1e-12) << v;  // half a count (0.12345 is a tie)
  }
}

TEST(FieldCodec, Int16ScaledWithOffsetCarriesNegativeCounts) {
  // A transmitter's -10..+10 mapped as -20000..20000 counts around an offset of 1.
  const FieldSignal s = signal(FieldDataType::Int16, 5e-4, 1.0, -9.0, 11.0);
  EXPECT_EQ(static_cast<int16_t>(encodeSignal(s, -9.0)[0]), -20000);
  EXPECT_EQ(encodeSignal(s, 1.0)[0], 0);
  EXPECT_EQ(encodeSignal(s, -9.0)[0], 0xB1E0);  // two's complement on the wire
  for (double v : {-9.0, -1.2345, 1.0, 3.3, 11.0}) {
    const FieldValue back = decode(s, encodeSignal(s, v));
    EXPECT_TRUE(back.good()) << v;
    EXPECT_NEAR(back.value, v, 2.5e-4) << v;
  }
}

TEST(FieldCodec, Float32WordOrdersPutTheHalvesWhereStated) {
  // 1.5f = 0x3FC00000: ABCD puts 0x3FC0 at the lower address, CDAB puts 0x0000 there.
  const FieldSignal hi = signal(FieldDataType::Float32, 1.0, 0.0, -10.0, 10.0, WordOrder::HighWordFirst);
  const FieldSignal lo = signal(FieldDataType::Float32, 1.0, 0.0, -10.0, 10.0, WordOrder::LowWordFirst);
  EXPECT_EQ(encodeSignal(hi, 1.5), (std::array<uint16_t, 2>{0x3FC0, 0x0000}));
  EXPECT_EQ(encodeSignal(lo, 1.5), (std::array<uint16_t, 2>{0x0000, 0x3FC0}));
  // -2.75f = 0xC0300000 read in each order.
  EXPECT_DOUBLE_EQ(decode(hi, {0xC030, 0x0000}).value, -2.75);
  EXPECT_DOUBLE_EQ(decode(lo, {0x0000, 0xC030}).value, -2.75);
  // The wrong order reads a different number: 0x00003FC0 is a denormal near 2.3e-41.
  EXPECT_LT(std::abs(decode(lo, {0x3FC0, 0x0000}).value), 1e-40);
  for (double v : {-9.99, -1.0 / 3.0, 0.0, 1.117, 6.5}) {
    EXPECT_NEAR(decode(hi, encodeSignal(hi, v)).value, v, std::abs(v) * 1.2e-7) << v;
    EXPECT_NEAR(decode(lo, encodeSignal(lo, v)).value, v, std::abs(v) * 1.2e-7) << v;
  }
}

TEST(FieldCodec, Float32ScaleAndOffsetApply) {
  const FieldSignal s = signal(FieldDataType::Float32, 0.001, 2.0, 0.0, 10.0);  // raw in milli-units above 2
  const auto w = encodeSignal(s, 3.25);
  EXPECT_FLOAT_EQ(std::bit_cast<float>((uint32_t{w[0]} << 16) | w[1]), 1250.0f);
  EXPECT_NEAR(decode(s, w).value, 3.25, 1e-6);
}

TEST(FieldCodec, OutOfRangeAndNotFiniteAreBadQuality) {
  const FieldSignal u = signal(FieldDataType::Uint16, 1e-4, 0.0, 0.0, 5.0);
  const FieldValue high = decode(u, {50001, 0});
  EXPECT_EQ(high.quality, Quality::OutOfRange);
  EXPECT_NEAR(high.value, 5.0001, 1e-9);                    // the value stays readable for the event
  EXPECT_EQ(decode(u, {50000, 0}).quality, Quality::Good);  // the bound itself is valid
  const FieldSignal f = signal(FieldDataType::Float32, 1.0, 0.0, 0.0, 5.0);
  EXPECT_EQ(decode(f, {0x7FC0, 0x0000}).quality, Quality::NotFinite);   // quiet NaN: garbage
  EXPECT_EQ(decode(f, {0x7F80, 0x0000}).quality, Quality::NotFinite);   // +inf
  EXPECT_EQ(decode(f, {0xBF80, 0x0000}).quality, Quality::OutOfRange);  // -1.0
  EXPECT_FALSE(FieldValue{}.good());
  EXPECT_EQ(decodeCoil(true).value, 1.0);
  EXPECT_TRUE(decodeCoil(false).good());
}

TEST(FieldCodec, ACommandOutsideItsRangeIsNeverEncoded) {
  const FieldSignal s = signal(FieldDataType::Uint16, 1e-4, 0.0, 0.0, 5.0);
  try {
    encodeSignal(s, 5.2);
    FAIL() << "5.2 was encoded";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("x = 5.2 is out of range; allowed: [0, 5]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(encodeSignal(s, std::numeric_limits<double>::quiet_NaN()), ParameterError);
  EXPECT_THROW(encodeSignal(s, -1e-3), ParameterError);
  EXPECT_THROW(decodeSignal(s, std::span<const uint16_t>()), std::invalid_argument);
}

// The shipped example, with one line replaced or removed.
const char* kMap = R"(
[device]
host = "127.0.0.1"
port = 1502
unit-id = 1
[polling]
period-ms = 10
timeout-ms = 3
retries = 1
reconnect-max-ms = 2000
[heartbeat]
address = 10
timeout-ms = 100
[c_a]
function = "input"
address = 0
type = "float32"
word-order = "high-first"
min = 0.0
max = 10.0
[c_b]
function = "input"
address = 2
type = "float32"
word-order = "low-first"
min = 0.0
max = 5.0
[d]
function = "holding"
address = 0
type = "uint16"
scale = 0.0001
min = 0.0
max = 5.0
[device_failsafe]
function = "coil"
address = 0
)";

FieldRegisterMap parse(const std::string& text) {
  std::istringstream in(text);
  return parseFieldRegisterMap(in, "test.toml");
}

std::string replaced(const std::string& line, const std::string& with) {
  std::string t = kMap;
  const auto at = t.find(line + "\n");
  if (at == std::string::npos) throw std::logic_error("no line " + line);
  return t.replace(at, line.size() + 1, with.empty() ? "" : with + "\n");
}

std::string errorOf(const std::string& text) {
  try {
    parse(text);
  } catch (const ParameterError& e) {
    return e.what();
  }
  return "no error";
}

TEST(FieldRegisterMapConfig, ReadsEveryKey) {
  const FieldRegisterMap m = parse(kMap);
  EXPECT_EQ(m.device.host, "127.0.0.1");
  EXPECT_EQ(m.device.port, 1502);
  EXPECT_DOUBLE_EQ(m.polling.period_s, 0.010);
  EXPECT_DOUBLE_EQ(m.polling.timeout_s, 0.003);
  EXPECT_EQ(m.polling.retries, 1);
  EXPECT_DOUBLE_EQ(m.polling.reconnect_max_s, 2.0);
  EXPECT_EQ(m.heartbeat_address, 10);
  EXPECT_DOUBLE_EQ(m.heartbeat_timeout_s, 0.1);
  EXPECT_EQ(m.c_b.name, "c_b");
  EXPECT_EQ(m.c_b.function, RegisterFunction::InputRegister);
  EXPECT_EQ(m.c_b.address, 2);
  EXPECT_EQ(m.c_b.type, FieldDataType::Float32);
  EXPECT_EQ(m.c_b.word_order, WordOrder::LowWordFirst);
  EXPECT_DOUBLE_EQ(m.c_b.max, 5.0);
  EXPECT_EQ(m.d.function, RegisterFunction::HoldingRegister);
  EXPECT_DOUBLE_EQ(m.d.scale, 1e-4);
  EXPECT_DOUBLE_EQ(m.d.offset, 0.0);  // default
  ASSERT_TRUE(m.device_failsafe.has_value());
  EXPECT_EQ(m.device_failsafe->function, RegisterFunction::Coil);
}

TEST(FieldRegisterMapConfig, TheShippedExampleIsValid) {
  const FieldRegisterMap m = readFieldRegisterMap(std::string(CSTR_SOURCE_DIR) + "/deploy/config/field-io-vplc.toml");
  EXPECT_EQ(m.device.port, 1502);
  EXPECT_EQ(m.d.address, 0);
  EXPECT_TRUE(m.device_failsafe.has_value());
}

TEST(FieldRegisterMapConfig, TheShippedExampleWritesCAfRightAfterTheHeartbeat) {
  const FieldRegisterMap m = readFieldRegisterMap(std::string(CSTR_SOURCE_DIR) + "/deploy/config/field-io-vplc.toml");
  ASSERT_TRUE(m.c_af.has_value());
  EXPECT_EQ(m.c_af->function, RegisterFunction::HoldingRegister);
  EXPECT_EQ(m.c_af->address, m.heartbeat_address + 1);  // D, heartbeat and C_Af in one write request
  EXPECT_EQ(encodeSignal(*m.c_af, 11.0)[0], 1100);      // 0.01 mol/L per count
  EXPECT_DOUBLE_EQ(m.c_af->max, 100.0);                 // the operator's whole range (feed_range.hpp)
}

TEST(FieldRegisterMapConfig, TheFeedConcentrationIsAnOptionalHoldingRegisterOfItsOwn) {
  EXPECT_FALSE(parse(kMap).c_af.has_value());
  const std::string c_af =
      "\n[c_af]\nfunction = \"holding\"\naddress = 11\ntype = \"uint16\"\nscale = 0.01\nmin = 0\nmax = 100\n";
  const FieldRegisterMap m = parse(std::string(kMap) + c_af);
  ASSERT_TRUE(m.c_af.has_value());
  EXPECT_EQ(m.c_af->address, 11);
  std::string on_heartbeat = std::string(kMap) + c_af;
  on_heartbeat.replace(on_heartbeat.find("address = 11"), 12, "address = 10");
  EXPECT_NE(errorOf(on_heartbeat).find("[c_af] address = 10 overlaps [heartbeat] (holding registers 10..10)"),
            std::string::npos)
      << errorOf(on_heartbeat);
  EXPECT_FALSE(m.measuresFeed());  // written: the plant's disturbance is the feed in force
}

// An analyser on the feed: [c_af] as an input register, read with C_A and C_B, never written.
TEST(FieldRegisterMapConfig, TheFeedConcentrationMayBeAMeasuredInputRegister) {
  const std::string c_af =
      "\n[c_af]\nfunction = \"input\"\naddress = 4\ntype = \"float32\"\nword-order = \"high-first\"\nmin = 0\nmax = 20\n";
  const FieldRegisterMap m = parse(std::string(kMap) + c_af);
  ASSERT_TRUE(m.c_af.has_value());
  EXPECT_EQ(m.c_af->function, RegisterFunction::InputRegister);
  EXPECT_EQ(m.c_af->address, 4);
  EXPECT_TRUE(m.measuresFeed());
  // Its registers are decoded and judged by the one codec: 25 mol/L is outside [0, 20].
  EXPECT_EQ(decodeSignal(*m.c_af, std::array<uint16_t, 2>{0x41C8, 0x0000}).quality, Quality::OutOfRange);
  EXPECT_NEAR(decodeSignal(*m.c_af, encodeSignal(*m.c_af, 11.0)).value, 11.0, 1e-6);
  // Input register 10 is not the heartbeat's holding register 10: another table, no overlap.
  std::string other_table = std::string(kMap) + c_af;
  other_table.replace(other_table.find("address = 4"), 11, "address = 10");
  EXPECT_TRUE(parse(other_table).measuresFeed());
  // On C_B's input registers 2..3: refused, naming both.
  std::string on_c_b = std::string(kMap) + c_af;
  on_c_b.replace(on_c_b.find("address = 4"), 11, "address = 3");
  EXPECT_NE(errorOf(on_c_b).find("[c_af] address = 3 overlaps [c_b] (input registers 2..3)"), std::string::npos)
      << errorOf(on_c_b);
}

TEST(FieldRegisterMapConfig, TheFeedConcentrationIsHoldingOrInputNothingElse) {
  const std::string coil = std::string(kMap) + "\n[c_af]\nfunction = \"coil\"\naddress = 5\n";
  EXPECT_NE(
      errorOf(coil).find("config 'test.toml': [c_af] function = \"coil\" is not allowed; allowed: holding, input"),
      std::string::npos)
      << errorOf(coil);
  const std::string discrete = std::string(kMap) + "\n[c_af]\nfunction = \"discrete\"\naddress = 5\n";
  EXPECT_NE(errorOf(discrete).find("[c_af] function = \"discrete\" is not allowed; allowed: holding, input, coil"),
            std::string::npos)
      << errorOf(discrete);
}

TEST(FieldRegisterMapConfig, TheShippedAnalyserExampleReadsCAfWithCAAndCB) {
  const FieldRegisterMap m =
      readFieldRegisterMap(std::string(CSTR_SOURCE_DIR) + "/deploy/config/field-io-vplc-analyser.toml");
  ASSERT_TRUE(m.measuresFeed());
  EXPECT_EQ(m.c_af->type, FieldDataType::Float32);
  // Right after C_B: C_A, C_B and C_Af are one read of input registers 0..5.
  EXPECT_EQ(m.c_af->address, m.c_b.address + m.c_b.words());
  EXPECT_EQ(m.c_a.address, 0);
  EXPECT_DOUBLE_EQ(m.c_af->max, 20.0);
}

TEST(FieldRegisterMapConfig, TheFailsafeCoilIsOptional) {
  std::string t = kMap;
  t.erase(t.find("[device_failsafe]"));
  EXPECT_FALSE(parse(t).device_failsafe.has_value());
}

struct ConfigError {
  std::string line;     // replaced ...
  std::string with;     // ... by this ("" = removed)
  std::string message;  // a part of the error
};

class FieldRegisterMapError : public ::testing::TestWithParam<ConfigError> {};

TEST_P(FieldRegisterMapError, NamesTheKeyTheValueAndWhatIsAllowed) {
  const ConfigError& c = GetParam();
  const std::string e = errorOf(replaced(c.line, c.with));
  EXPECT_NE(e.find("config 'test.toml': "), std::string::npos) << e;
  EXPECT_NE(e.find(c.message), std::string::npos) << e;
}

INSTANTIATE_TEST_SUITE_P(
    EachKey, FieldRegisterMapError,
    ::testing::Values(
        ConfigError{"port = 1502", "port = 70000",
                    "[device] port = 70000 is out of range; allowed: an integer in [1, 65535]"},
        ConfigError{"port = 1502", "port = 15.5", "[device] port = 15.5 is out of range"},
        ConfigError{"port = 1502", "port = \"x\"", "[device] port = \"x\" is not a number"},
        ConfigError{"unit-id = 1", "unit-id = 0",
                    "[device] unit-id = 0 is out of range; allowed: an integer in [1, 255]"},
        ConfigError{"host = \"127.0.0.1\"", "", "[device] host is missing"},
        ConfigError{"host = \"127.0.0.1\"", "host = \"127.0.0.1\"\nhots = 1",
                    "[device] hots is unknown; allowed: host, port, unit-id"},
        ConfigError{"period-ms = 10", "period-ms = 0.5",
                    "[polling] period-ms = 0.5 is out of range; allowed: [1, 10000]"},
        ConfigError{"timeout-ms = 3", "timeout-ms = 3.5",
                    "[polling] timeout-ms = 3.5 is out of range; allowed: [0.1, 3.33333]"},
        ConfigError{"retries = 1", "retries = 11",
                    "[polling] retries = 11 is out of range; allowed: an integer in [0, 10]"},
        ConfigError{"reconnect-max-ms = 2000", "reconnect-max-ms = 5",
                    "[polling] reconnect-max-ms = 5 is out of range; allowed: [10, 600000]"},
        ConfigError{"timeout-ms = 100", "timeout-ms = 15",
                    "[heartbeat] timeout-ms = 15 is out of range; allowed: [20, 60000]"},
        ConfigError{"address = 10", "", "[heartbeat] address is missing"},
        ConfigError{"address = 10", "address = 0", "[heartbeat] address = 0 overlaps [d] (holding registers 0..0)"},
        ConfigError{"address = 2", "address = 1", "[c_b] address = 1 overlaps [c_a] (input registers 0..1)"},
        ConfigError{"address = 2", "address = 65535",
                    "[c_b] address = 65535 is out of range; allowed: an integer in [0, 65534]"},
        ConfigError{"word-order = \"low-first\"", "word-order = \"big\"",
                    "[c_b] word-order = \"big\" is not allowed; allowed: high-first, low-first"},
        ConfigError{"word-order = \"low-first\"", "", "[c_b] word-order is missing; allowed: high-first, low-first"},
        ConfigError{"type = \"uint16\"", "type = \"int32\"",
                    "[d] type = \"int32\" is not allowed; allowed: int16, uint16, float32"},
        ConfigError{
            "type = \"uint16\"", "type = \"uint16\"\nword-order = \"high-first\"",
            "[d] word-order is unknown; allowed: function, address, type, scale, offset, min, max (word-order is for float32 only)"},
        ConfigError{"function = \"holding\"", "function = \"input\"",
                    "[d] function = \"input\" is not allowed; allowed: holding"},
        ConfigError{"function = \"holding\"", "function = \"discrete\"",
                    "[d] function = \"discrete\" is not allowed; allowed: holding, input, coil"},
        ConfigError{"scale = 0.0001", "scale = 0",
                    "[d] scale = 0 is out of range; allowed: a finite number other than 0"},
        ConfigError{"scale = 0.0001", "scale = 0.00001",
                    "[d] max = 5 needs 500000 raw counts; allowed: [0, 65535] for uint16"},
        ConfigError{"max = 5.0\n[device_failsafe]", "max = -1\n[device_failsafe]",
                    "[d] max = -1 is out of range; allowed: > min = 0"},
        ConfigError{"[device_failsafe]", "[device_failsafe]\ntype = \"uint16\"",
                    "[device_failsafe] type is unknown; allowed: function, address (a coil has no type or scaling)"},
        ConfigError{"[c_a]", "[c_x]",
                    "table [c_x] is unknown; allowed: device, polling, heartbeat, c_a, c_b, d, device_failsafe"},
        ConfigError{"[heartbeat]", "[heartbeat]\naddress = 11",
                    "[heartbeat] address is given twice or as a list; allowed: one value"}));

TEST(Ipv4AllowList, AddressesAreStrictDottedQuads) {
  EXPECT_EQ(parseIpv4Address("127.0.0.1"), 0x7F000001u);
  EXPECT_EQ(parseIpv4Address("255.255.255.255"), 0xFFFFFFFFu);
  EXPECT_EQ(parseIpv4Address("0.0.0.0"), 0u);
  // A name, a short or long quad, an octet over 255, a sign, a space, and "010" (octal to inet_aton).
  for (const char* bad : {"localhost", "plc-1.io", "10.1.2", "10.1.2.3.4", "10.1.2.256", "10.1.2.-1", "10.1.2. 3",
                          "10.1.2.3 ", "010.1.2.3", "10..2.3", "", "1.2.3.4/8"})
    EXPECT_FALSE(parseIpv4Address(bad).has_value()) << bad;
  EXPECT_EQ(formatIpv4Address(0x0A010200u), "10.1.2.0");
}

TEST(Ipv4AllowList, PrefixesHoldTheirNetworkOnly) {
  const Ipv4Prefix net = parseIpv4Prefix("10.1.2.0/24");
  EXPECT_EQ(net, (Ipv4Prefix{0x0A010200u, 24}));
  EXPECT_TRUE(net.contains(*parseIpv4Address("10.1.2.0")));
  EXPECT_TRUE(net.contains(*parseIpv4Address("10.1.2.255")));
  EXPECT_FALSE(net.contains(*parseIpv4Address("10.1.3.0")));
  EXPECT_FALSE(net.contains(*parseIpv4Address("10.1.1.255")));
  const Ipv4Prefix host = parseIpv4Prefix("127.0.0.1");
  EXPECT_EQ(host.length, 32);
  EXPECT_TRUE(host.contains(0x7F000001u));
  EXPECT_FALSE(host.contains(0x7F000002u));
  EXPECT_TRUE(parseIpv4Prefix("0.0.0.0/0").contains(0xC0A80001u));  // everything, if one means it
  EXPECT_TRUE(parseIpv4Prefix("127.0.0.0/8").contains(*parseIpv4Address("127.45.6.7")));
  EXPECT_EQ(toString(net), "10.1.2.0/24");
  EXPECT_EQ(toString(host), "127.0.0.1");
  const std::vector<Ipv4Prefix> list{host, net};
  EXPECT_TRUE(allowListContains(list, *parseIpv4Address("10.1.2.9")));
  EXPECT_FALSE(allowListContains(list, *parseIpv4Address("10.9.9.9")));
  EXPECT_FALSE(allowListContains({}, 0x7F000001u));
  EXPECT_EQ(formatAllowList(list), "[\"127.0.0.1\", \"10.1.2.0/24\"]");
}

TEST(Ipv4AllowList, ABadPrefixSaysWhatIsWrong) {
  auto why = [](const char* t) {
    try {
      parseIpv4Prefix(t);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(why("10.1.2.0/33"), "has a prefix length that is not an integer in [0, 32]");
  EXPECT_EQ(why("10.1.2.0/"), "has a prefix length that is not an integer in [0, 32]");
  EXPECT_EQ(why("10.1.2.0/024"), "has a prefix length that is not an integer in [0, 32]");
  EXPECT_EQ(why("plc.local/24"), "is not an IPv4 address (a.b.c.d, each 0..255) or prefix (a.b.c.d/n)");
  EXPECT_EQ(why("10.1.2.5/24"),
            "has address bits set past its /24 (the network is 10.1.2.0/24, the host alone 10.1.2.5)");
}

TEST(FieldRegisterMapConfig, TheAllowListTakesAddressesAndPrefixes) {
  EXPECT_TRUE(parse(kMap).device.allow.empty());  // no list: any address
  const FieldRegisterMap m =
      parse(replaced("unit-id = 1", "unit-id = 1\nallow = [\"127.0.0.1\", \"10.1.2.0/24\" , \"192.168.0.0/16\"]"));
  EXPECT_EQ(m.device.allow,
            (std::vector<Ipv4Prefix>{{0x7F000001u, 32}, {0x0A010200u, 24}, {0xC0A80000u, 16}}));  // the space: no item
  EXPECT_EQ(parse(replaced("unit-id = 1", "unit-id = 1\nallow = \"127.0.0.0/8\"")).device.allow.size(), 1u);
  // A host name is not checked here: its address is known when the backend connects.
  const FieldRegisterMap named =
      parse(replaced("host = \"127.0.0.1\"", "host = \"plc-1.io\"\nallow = [\"10.0.0.0/8\"]"));
  EXPECT_EQ(named.device.host, "plc-1.io");
}

TEST(FieldRegisterMapConfig, AHostOutsideTheAllowListIsRefusedNamingBoth) {
  const std::string e =
      errorOf(replaced("host = \"127.0.0.1\"", "host = \"10.9.9.9\"\nallow = [\"127.0.0.1\", \"10.1.2.0/24\"]"));
  EXPECT_EQ(e,
            "config 'test.toml': [device] host = \"10.9.9.9\" is not in [device] allow = [\"127.0.0.1\", "
            "\"10.1.2.0/24\"]; allowed: an address in one of them");
  // The same when a program builds the map: validate() is the one check.
  FieldRegisterMap m = parse(kMap);
  m.device.allow = {parseIpv4Prefix("10.0.0.0/8")};
  EXPECT_THROW(m.validate(), ParameterError);
  m.device.host = "10.200.0.1";
  EXPECT_NO_THROW(m.validate());
}

TEST(FieldRegisterMapConfig, TheIdentityKeysAreOptionalEachAlone) {
  EXPECT_FALSE(parse(kMap).identity.checked());
  const FieldRegisterMap m = parse(std::string(kMap) + "[identity]\nvendor = \"cstr\"\n");
  EXPECT_EQ(m.identity.vendor, "cstr");
  EXPECT_FALSE(m.identity.product_code.has_value());  // not checked
  EXPECT_FALSE(m.identity.revision.has_value());
  const FieldRegisterMap all = parse(std::string(kMap) +
                                     "[identity]\nvendor = \"Siemens\"\nproduct-code = \"6ES7 214-1AG40-0XB0\"\n"
                                     "revision = \"V4.5\"\n");
  EXPECT_EQ(all.identity.product_code, "6ES7 214-1AG40-0XB0");
  EXPECT_EQ(all.identity.revision, "V4.5");
}

INSTANTIATE_TEST_SUITE_P(
    SecurityKeys, FieldRegisterMapError,
    ::testing::Values(
        ConfigError{"host = \"127.0.0.1\"", "host = \"127.0.0.1\"\nallow = [\"127.0.0.1\", \"10.1.2.0/33\"]",
                    "[device] allow = \"10.1.2.0/33\" has a prefix length that is not an integer in [0, 32]; "
                    "allowed: IPv4 addresses and prefixes, e.g. [\"127.0.0.1\", \"10.1.2.0/24\"]"},
        ConfigError{"host = \"127.0.0.1\"", "host = \"127.0.0.1\"\nallow = [\"plc.local\"]",
                    "[device] allow = \"plc.local\" is not an IPv4 address"},
        ConfigError{"host = \"127.0.0.1\"", "host = \"127.0.0.1\"\nallow = []",
                    "[device] allow = [] is empty; allowed: IPv4 addresses and prefixes"},
        ConfigError{"host = \"127.0.0.1\"", "host = \"127.0.0.1\"\nallow = [\"10.0.0.0/8\"]",
                    "[device] host = \"127.0.0.1\" is not in [device] allow = [\"10.0.0.0/8\"]"},
        ConfigError{"[c_a]", "[identity]\nvendor = \"\"\n[c_a]",
                    "[identity] vendor = \"\" is empty; allowed: the device's text (leave the key out: not checked)"},
        ConfigError{"[c_a]", "[identity]\nvendr = \"cstr\"\n[c_a]",
                    "[identity] vendr is unknown; allowed: vendor, product-code, revision (each optional)"},
        ConfigError{"[c_a]", "[identity]\nrevision = \"" + std::string(245, 'r') + "\"\n[c_a]",
                    "[identity] revision [bytes] = 245 is out of range; allowed: [1, 244]"}));

TEST(FieldRegisterMapConfig, AMissingTableAndAnUnreadableFileAreNamed) {
  std::string t = kMap;
  t.erase(t.find("[c_a]"), t.find("[c_b]") - t.find("[c_a]"));
  EXPECT_NE(errorOf(t).find("table [c_a] is missing"), std::string::npos) << errorOf(t);
  EXPECT_NE(errorOf("top = 1\n" + std::string(kMap)).find("key 'top' is not in a table"), std::string::npos);
  EXPECT_THROW(readFieldRegisterMap("/nonexistent/map.toml"), ParameterError);
}

}  // namespace
}  // namespace cstr
