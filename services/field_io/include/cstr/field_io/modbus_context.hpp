#pragma once
// RAII owners of libmodbus's objects: a context (closed and freed once, however its owner ends)
// and a server's register mapping. Nothing else in the project calls modbus_free.
#include <modbus/modbus.h>

#include <memory>
#include <string>

namespace cstr::field_io {

/// libmodbus's text for errno `e` (its own codes, e.g. "Illegal data address", and the system's).
std::string modbusError(int e);

class ModbusContext {
 public:
  /// A Modbus TCP client of host:port (a name or an address); not yet connected.
  static ModbusContext tcpClient(const std::string& host, int port);
  /// A Modbus TCP server context for listen address:port (an IPv4 address, or "0.0.0.0").
  static ModbusContext tcpServer(const std::string& address, int port);
  [[nodiscard]] modbus_t* get() const noexcept { return ctx_.get(); }

 private:
  struct Free {
    void operator()(modbus_t* ctx) const noexcept;
  };
  explicit ModbusContext(modbus_t* ctx) : ctx_(ctx) {}
  std::unique_ptr<modbus_t, Free> ctx_;
};

/// A server's data tables: coils, discrete inputs, holding and input registers from address 0.
class ModbusMapping {
 public:
  ModbusMapping(int coils, int discrete_inputs, int holding_registers, int input_registers);
  [[nodiscard]] modbus_mapping_t* get() const noexcept { return map_.get(); }

 private:
  struct Free {
    void operator()(modbus_mapping_t* m) const noexcept { modbus_mapping_free(m); }
  };
  std::unique_ptr<modbus_mapping_t, Free> map_;
};

}  // namespace cstr::field_io
