#pragma once
// cstr-vplc: a virtual PLC. The simulated reactor (SimulatedFieldIo, the CVODE plant cstr-plant
// integrates) behind a Modbus TCP server laid out by the same register map the client reads, with
// the program a real PLC would run around it: one scan per period that watches the heartbeat and
// holds its own safe D when it stops, whoever was commanding.
#include <chrono>
#include <optional>
#include <string>
#include <vector>

#include "cstr/device_identification.hpp"
#include "cstr/field_io/modbus_context.hpp"
#include "cstr/simulated_field_io.hpp"
#include "cstr/version.hpp"

namespace cstr::vplc {

/// A change of the feed the device's analyser measures, for tests and demos ([c_af] an input).
struct FeedStep {
  double at_min = 0.0;  // model minutes since the device started (its scans x --period)
  double c_af = 0.0;    // [mol/L]
};

/// --feed-step MIN:VALUE; throws ParameterError naming --feed-step, the value and what is allowed.
FeedStep parseFeedStep(const std::string& text);

struct VplcConfig {
  std::string listen = "127.0.0.1";  // IPv4 address to listen on ("0.0.0.0": every interface)
  int port = 1502;
  double period = 0.01;            // scan and integration period [model min]
  double time_scale = 1.0;         // model minutes per wall second
  double safe_d = 4.0 / 7.0;       // the device's own fail-safe dilution rate [1/min] (--safe-input)
  double heartbeat_timeout_s = 0;  // [wall s] without a new heartbeat -> safe D; 0 = the map's
  double duration_s = 0.0;         // [wall s]; 0 = until SIGINT/SIGTERM
  double fault_delay_ms = 0.0;     // TEST FAULT: every answer this much late (a slow device)
  bool fault_garbage_c_b = false;  // TEST FAULT: C_B's registers hold all ones (a float32 NaN)
  // What it answers to Read Device Identification (0x2B/0x0E), the basic objects; the map's
  // [identity] is the client's expectation, not the device's to read.
  std::string vendor = "cstr";
  std::string product_code = "cstr-vplc";
  std::string revision = kVersion;
  bool fault_no_identification = false;  // TEST FAULT: answer 0x2B "illegal function", as a device without it
  // The feed its analyser measures when the map's [c_af] is an input (no client writes it):
  // the initial C_Af (nominal 10 mol/L when not given) and its steps, in any order.
  std::optional<double> c_af;
  std::vector<FeedStep> feed_steps;
  void validate() const;
  [[nodiscard]] double wallPeriodSeconds() const { return period / time_scale; }
};

/// --listen ADDR[:PORT] into config.listen and config.port (kept when PORT is not given); throws
/// ParameterError naming --listen, the value and what is allowed.
void parseListen(const std::string& text, VplcConfig& config);

class VirtualPlc {
 public:
  /// Listens at once; throws std::runtime_error naming the address if it cannot.
  VirtualPlc(FieldRegisterMap map, VplcConfig config);
  ~VirtualPlc();
  VirtualPlc(const VirtualPlc&) = delete;
  VirtualPlc& operator=(const VirtualPlc&) = delete;
  /// Scans until stopRequested() or the duration; returns the number of scans.
  uint64_t run();

 private:
  class Socket;
  void serveUntil(std::chrono::steady_clock::time_point until);
  void answer(std::size_t client);
  void answerDeviceId(std::size_t client, uint8_t* query, int n);
  void drop(std::size_t client, const std::string& why);
  void scan();
  /// The feed in force this scan: the [c_af] register a client writes, or the analyser's steps.
  void takeFeed(const uint16_t* holding);
  void publish(const FieldSignal& s, double value);

  FieldRegisterMap map_;
  VplcConfig config_;
  SimulatedFieldIo process_;
  field_io::ModbusContext ctx_;
  field_io::ModbusMapping mapping_;
  std::vector<Socket> listening_;  // one socket; a vector so Socket stays incomplete here
  std::vector<Socket> clients_;
  uint16_t last_heartbeat_ = 0;
  std::chrono::steady_clock::time_point last_beat_;
  bool ever_beat_ = false;
  bool failsafe_ = true;  // at power-up nobody commands the device: it holds its safe D
  double d_ = 0.0;        // the input the last scan applied [1/min]
  bool d_refused_ = false;
  double c_af_ = VanDeVusseParams{}.caf_s;  // the feed the last scan integrated with [mol/L]
  bool c_af_refused_ = false;
  std::size_t next_step_ = 0;  // the first of config_.feed_steps (sorted) not yet in force
  uint64_t scans_ = 0;
  std::vector<DeviceIdObject> identity_;  // vendor, product code, revision
};

}  // namespace cstr::vplc
