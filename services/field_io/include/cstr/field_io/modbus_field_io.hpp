#pragma once
// The field backend for a Modbus TCP device (a PLC, an I/O gateway, cstr-vplc): per period one
// read of each data table the register map uses, and one write of D with the heartbeat. It never
// throws for a field fault: a lost device, a timeout, a Modbus exception, a garbled response or a
// value out of range give a bad reading and one named event when the fault starts (and one when
// it ends), and the connection comes back with a backoff that doubles up to reconnect-max-ms.
// Before anything is written on a connection, the peer's address must be in [device] allow and,
// when the map has an [identity], the device must identify itself as it says (function 0x2B/0x0E);
// otherwise the connection is closed unused, as refused (docs/field_io.md, "Security").
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cstr/device_identification.hpp"
#include "cstr/field_io.hpp"

namespace cstr::field_io {

// libmodbus's header defines ON and OFF as macros, which break Fast DDS's headers: it stays in
// the .cpp files, and the context is held through a pointer.
class ModbusContext;

class ModbusFieldIo final : public FieldIo {
 public:
  using Clock = std::chrono::steady_clock;
  /// Throws ParameterError if the map is invalid or a data table's signals do not fit one request.
  explicit ModbusFieldIo(FieldRegisterMap map);
  ~ModbusFieldIo() override;
  /// Connects first if it is time to (never blocks longer than one request timeout for it).
  FieldReading read() override;
  /// D and the heartbeat; skipped while disconnected, so the device's own heartbeat watch takes over.
  void write(const FieldCommand& command) override;
  std::vector<FieldEvent> takeEvents() override;
  [[nodiscard]] std::string source() const override;
  [[nodiscard]] bool connected() const noexcept { return ctx_ != nullptr; }
  [[nodiscard]] bool measuresFeed() const noexcept override { return map_.measuresFeed(); }

  struct Counters {
    uint64_t reads = 0;
    uint64_t bad_reads = 0;
    uint64_t retries = 0;   // requests repeated after a timeout
    uint64_t connects = 0;  // successful connections, the first included
    uint64_t failed_connects = 0;
    // Connections closed before any write: a peer outside [device] allow, or a device whose
    // identification is not the map's [identity] (or that gives none).
    uint64_t refused = 0;
  };
  [[nodiscard]] const Counters& counters() const noexcept { return counters_; }

 private:
  struct Block {  // one read request: consecutive registers of one table
    RegisterFunction function;
    int first = 0;
    std::vector<uint16_t> words;
    [[nodiscard]] bool holds(const FieldSignal& s) const { return s.function == function; }
    [[nodiscard]] FieldValue decode(const FieldSignal& s) const;
  };
  bool connect();
  /// The peer actually connected is in [device] allow (or there is no list); refused otherwise.
  bool peerAllowed();
  /// The device identifies itself as the map's [identity] says (function 0x2B/0x0E), once per
  /// connection and before its first write; refused otherwise. True when nothing is to be checked.
  bool verifyIdentity();
  /// One read device identification request from `object`; nullopt when the connection was lost.
  std::optional<DeviceIdReply> readDeviceId(uint8_t object);
  /// libmodbus's confirmation, completed to the whole frame; its length, or -1 with errno set.
  int receiveFrame(uint8_t* frame);
  /// `request` returns libmodbus's count; retried on a timeout, then the connection is dropped.
  template <typename Request>
  bool transact(const std::string& what, int expected, Request&& request);
  /// Drops the connection after request `what` failed with errno `e`, naming the fault.
  void lost(const std::string& what, int e);
  /// Closes a connection not to be used (code, why told once until `why` changes), with backoff.
  void refuse(const std::string& code, const std::string& why);
  /// The next attempt one backoff from now; the backoff doubles up to reconnect-max-ms.
  void backOff(Clock::time_point now);
  /// The device answered on this connection: the first time, it is (re)connected.
  void answered();
  void lose(const std::string& code, const std::string& text);
  /// The device is down (lost or refused): no answer, no verified identity; true if this starts
  /// the outage (its start is kept for the reconnect's event).
  bool markDown(Clock::time_point now);
  void fault(const std::string& key, const std::string& code, const std::string& text, double value);
  void clearFault();
  FieldReading bad(Quality q, const std::string& signal);
  /// The measured C_Af from the blocks just read (nullopt unless [c_af] is an input), its fault
  /// and recovery told once each.
  std::optional<FieldValue> measuredFeed();
  /// Signal s from the blocks just read (not finite when no block holds it).
  [[nodiscard]] FieldValue decoded(const FieldSignal& s) const;
  /// "c_b = 7 is out-of-range; allowed: [0, 5]": a bad value as every io.bad_quality names it.
  [[nodiscard]] static std::string badValueText(const FieldSignal& s, const FieldValue& v);

  FieldRegisterMap map_;
  std::vector<Block> blocks_;
  std::unique_ptr<ModbusContext> ctx_;  // set while connected
  Clock::time_point next_attempt_{};
  double backoff_s_;
  Clock::time_point lost_at_{};
  int attempts_ = 0;  // connection attempts in this outage
  bool ever_connected_ = false;
  bool outage_told_ = false;
  bool answered_ = false;  // the connection in use has carried an answer
  bool verified_ = false;  // the connection in use may be written to (its identity checked, if configured)
  std::string identity_;   // what the device said it is, for the connection event ("" = not checked)
  std::string refused_;    // the refusal last told ("" = none since the last good connection)
  uint16_t heartbeat_ = 0;
  std::optional<std::array<uint16_t, 2>> written_d_;  // what this backend wrote last (read back)
  bool readback_bad_ = false;
  bool device_failsafe_ = false;
  bool feed_bad_ = false;  // the measured C_Af's fault is in force (told once)
  std::string fault_;      // the data fault in force ("" = none): told once when it starts and when it ends
  std::vector<FieldEvent> events_;
  Counters counters_;
};

}  // namespace cstr::field_io
