#include "cstr/field_io/modbus_context.hpp"

#include <cerrno>
#include <stdexcept>

namespace cstr::field_io {

std::string modbusError(int e) { return modbus_strerror(e); }

void ModbusContext::Free::operator()(modbus_t* ctx) const noexcept {
  modbus_close(ctx);  // closes the socket it holds, if any (libmodbus sets it to -1 when closed)
  modbus_free(ctx);
}

ModbusContext ModbusContext::tcpClient(const std::string& host, int port) {
  modbus_t* ctx = modbus_new_tcp_pi(host.c_str(), std::to_string(port).c_str());
  if (ctx == nullptr)
    throw std::runtime_error("modbus_new_tcp_pi(" + host + ", " + std::to_string(port) + "): " + modbusError(errno));
  return ModbusContext(ctx);
}

ModbusContext ModbusContext::tcpServer(const std::string& address, int port) {
  modbus_t* ctx = modbus_new_tcp(address.c_str(), port);
  if (ctx == nullptr)
    throw std::runtime_error("modbus_new_tcp(" + address + ", " + std::to_string(port) + "): " + modbusError(errno));
  return ModbusContext(ctx);
}

ModbusMapping::ModbusMapping(int coils, int discrete_inputs, int holding_registers, int input_registers)
    : map_(modbus_mapping_new(coils, discrete_inputs, holding_registers, input_registers)) {
  if (!map_) throw std::runtime_error("modbus_mapping_new: " + modbusError(errno));
}

}  // namespace cstr::field_io
