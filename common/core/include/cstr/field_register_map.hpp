#pragma once
// The register map of a field device (a PLC or I/O gateway speaking Modbus): where each process
// signal lives, how its raw words turn into engineering units, which values are valid, and how
// often and how patiently the device is polled. Pure: no Modbus library, the words are plain
// uint16_t, so a backend (services/field_io) and the virtual PLC share one map and one codec.
#include <array>
#include <cstdint>
#include <iosfwd>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "cstr/device_identification.hpp"
#include "cstr/ipv4_allow_list.hpp"

namespace cstr {

/// The Modbus data table a signal lives in.
enum class RegisterFunction { HoldingRegister, InputRegister, Coil };
/// int16/uint16: one register, scaled; float32: IEEE 754 in two registers (scale, offset apply).
enum class FieldDataType { Int16, Uint16, Float32 };
/// Which half of a float32 the lower address holds. HighWordFirst is Modbus's big-endian "ABCD"
/// (Schneider, most gateways); LowWordFirst is "CDAB" (many Siemens and Wago programs).
enum class WordOrder { HighWordFirst, LowWordFirst };

std::string_view toString(RegisterFunction f) noexcept;  // "holding", "input", "coil"
std::string_view toString(FieldDataType t) noexcept;     // "int16", "uint16", "float32"
std::string_view toString(WordOrder o) noexcept;         // "high-first", "low-first"

/// Good, or why a value must not reach a control law. NoData: the device did not answer.
enum class Quality { Good, OutOfRange, NotFinite, NoData };
std::string_view toString(Quality q) noexcept;  // "good", "out-of-range", "not-finite", "no-data"

struct FieldValue {
  double value = 0.0;  // engineering units, also when bad (for the event's text)
  Quality quality = Quality::NotFinite;
  [[nodiscard]] bool good() const noexcept { return quality == Quality::Good; }
};

struct FieldSignal {
  std::string name;  // its table in the file: "c_b", "d", ...
  RegisterFunction function = RegisterFunction::InputRegister;
  uint16_t address = 0;  // zero-based protocol address (a PLC's 30001 is input register 0)
  FieldDataType type = FieldDataType::Uint16;
  WordOrder word_order = WordOrder::HighWordFirst;  // float32 only
  double scale = 1.0;                               // engineering units per raw count: value = raw * scale + offset
  double offset = 0.0;                              // engineering units at raw 0
  double min = 0.0;  // valid range [engineering units]; outside it the value is bad quality
  double max = 0.0;
  /// Registers it occupies (coil: 1 bit, counted as 1).
  [[nodiscard]] std::size_t words() const noexcept { return type == FieldDataType::Float32 ? 2 : 1; }
};

/// Raw words -> engineering value with its quality: out of [min, max] or not finite is bad.
/// `words` must hold signal.words() registers (throws std::invalid_argument otherwise).
FieldValue decodeSignal(const FieldSignal& signal, std::span<const uint16_t> words);
/// A coil's state as a value (0 or 1), always good.
FieldValue decodeCoil(bool on) noexcept;
/// Engineering value -> the words to write. Throws ParameterError naming the signal when the
/// value is outside [min, max] or not representable in the type: a command is never clipped
/// silently on its way to the device.
std::array<uint16_t, 2> encodeSignal(const FieldSignal& signal, double value);

struct FieldDeviceAddress {
  std::string host = "127.0.0.1";
  int port = 502;
  int unit_id = 1;  // Modbus unit identifier (slave id) behind a gateway; 1..247 (255: TCP direct)
  // The addresses the backend may connect to (empty: any). Modbus has no authentication: this,
  // the I/O network segment and the identity check are what stand between the plant and a
  // device it must not drive (docs/operations.md).
  std::vector<Ipv4Prefix> allow;
};

struct FieldPolling {
  double period_s = 0.01;        // one read and one write per period
  double timeout_s = 0.004;      // per request
  int retries = 1;               // extra attempts of a request that timed out, before disconnecting
  double reconnect_max_s = 2.0;  // backoff doubles from one period up to this
};

/// The reactor's signals on one device: two measured concentrations, the dilution rate written
/// to the feed pump, the heartbeat the device watches, and optionally the device's own
/// fail-safe flag.
struct FieldRegisterMap {
  FieldDeviceAddress device;
  FieldPolling polling;
  FieldSignal c_a;                             // measured C_A [mol/L], read
  FieldSignal c_b;                             // measured C_B [mol/L], read (the controlled output)
  FieldSignal d;                               // dilution rate D [1/min], written (and read back)
  uint16_t heartbeat_address = 0;              // holding register incremented every period (uint16, wraps)
  double heartbeat_timeout_s = 0.1;            // device side: no new heartbeat for this long = its safe state
  std::optional<FieldSignal> device_failsafe;  // coil the device sets while it holds its safe D
  // Feed concentration C_Af [mol/L], optional. "holding": the C_Af in force, written every period
  // (a simulated device's test input, so that a disturbance reaches the process). "input": read
  // every period with C_A and C_B, an analyser on the feed; no request can set it then.
  std::optional<FieldSignal> c_af;
  // What the device must say it is (function 0x2B/0x0E) before anything is written to it.
  FieldDeviceIdentity identity;
  /// Throws ParameterError naming the key, the value and the allowed range.
  void validate() const;
  /// The device measures the feed ([c_af] function = "input"): the plant reads C_Af, never sets it.
  [[nodiscard]] bool measuresFeed() const noexcept { return c_af && c_af->function == RegisterFunction::InputRegister; }
};

/// The map from a TOML file's text (format: docs/field_io.md, example
/// deploy/config/field-io-vplc.toml). `origin` names the file in errors; every error names the
/// key as `[table] key`, the value and what is allowed. The result is validated.
FieldRegisterMap parseFieldRegisterMap(std::istream& in, std::string_view origin);
/// The same from a file; throws ParameterError if it cannot be read.
FieldRegisterMap readFieldRegisterMap(const std::string& path);

}  // namespace cstr
