#pragma once
// The plant's field I/O, as ros2_control's hardware interface: the loop reads the process once per
// sample and writes the input to hold until the next one. The simulator is one backend
// (SimulatedFieldIo), a Modbus device another (services/field_io, ModbusFieldIo); the arbiter,
// the gate, the slew limit and the fail-safe decide the same way whichever is behind it.
#include <optional>
#include <string>
#include <vector>

#include "cstr/field_register_map.hpp"
#include "cstr/reactor_model.hpp"

namespace cstr {

/// A named fault or recovery of the field I/O (io.disconnected, io.reconnected, ...), in the
/// order it happened, for the service's event log.
/// As the event log's severities (idl/Common.idl), which the core does not include.
enum class FieldSeverity { Info, Warning, Alarm, Critical };

struct FieldEvent {
  std::string code;
  std::string text;
  FieldSeverity severity = FieldSeverity::Info;  // a fault is an alarm, a recovery information
  double value = 0.0;
  [[nodiscard]] bool alarm() const noexcept { return severity >= FieldSeverity::Alarm; }
};

struct FieldReading {
  ReactorState x;                     // measured C_A, C_B [mol/L]; meaningless unless good()
  Quality quality = Quality::NoData;  // the worst of every signal: a bad reading is no basis for a command
  std::string bad_signal;             // which signal made it bad ("" when good)
  bool device_failsafe = false;       // the device holds its own safe input (heartbeat lost)
  // The device's measured feed C_Af [mol/L] with its own quality, when its map measures it
  // ([c_af] function = "input"). Not part of quality: C_Af is not the controlled output.
  std::optional<FieldValue> c_af;
  [[nodiscard]] bool good() const noexcept { return quality == Quality::Good; }
};

struct FieldCommand {
  double d = 0.0;  // dilution rate to hold until the next read [1/min]
  double c_af =
      0.0;  // feed concentration in force [mol/L]: the simulator integrates with it; a device measures its own
};

class FieldIo {
 public:
  virtual ~FieldIo() = default;
  FieldIo() = default;
  FieldIo(const FieldIo&) = delete;
  FieldIo& operator=(const FieldIo&) = delete;
  /// The process one period after the last write (the simulator integrates that period; a device
  /// is polled). Never throws for a field fault: it returns a bad reading and an event.
  virtual FieldReading read() = 0;
  /// The input to hold until the next read. A fault is an event, never an exception.
  virtual void write(const FieldCommand& command) = 0;
  /// The events since the last call, oldest first.
  virtual std::vector<FieldEvent> takeEvents() = 0;
  /// Where the measurements come from, as the plant declares it ("simulator", "modbus HOST:PORT unit N").
  [[nodiscard]] virtual std::string source() const = 0;
  /// The feed C_Af is measured by the device (readings carry c_af): no request may set it.
  [[nodiscard]] virtual bool measuresFeed() const noexcept { return false; }
};

}  // namespace cstr
