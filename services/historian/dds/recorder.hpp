#pragma once
// `cstr-historian record`: one reader per topic (historian QoS profiles: deep histories, the
// command reader EXCLUSIVE like the plant's), one loop thread that takes every sample, tracks
// sequence numbers per writer and per event source, and appends to the batched Store. Listeners
// only wake the loop.
#include <memory>
#include <string>

#include "cstr/dds/participant.hpp"
#include "store/store.hpp"

namespace cstr::historian {

struct RecorderConfig {
  StoreOptions store;
  // Command-reader timing mirrors the plant's (deadline and liveliness lease = deadline_periods
  // sample periods of wall time), so that it follows the same owner the plant applies.
  double period = 0.01;     // sample period [model min]
  double time_scale = 1.0;  // model minutes per wall second
  double deadline_periods = 3.0;
  double duration_s = 0.0;          // stop after this many wall seconds (0 = until SIGINT/SIGTERM)
  double anchor_interval_s = 60.0;  // publish the chain head as an event this often [wall s]
  // TEST FAULT, never on a real plant: after this many wall seconds the taker blocks for good
  // where it takes measurements, as a Fast DDS take() that never returns would (0 = off).
  double fault_stall_taker_after_s = 0.0;
  void validate() const;
};

struct RecorderSummary {
  uint64_t samples = 0;
  uint64_t duplicates = 0;  // redelivered by durability after a restart, already stored
  uint64_t gaps = 0;
  uint64_t lost = 0;      // samples in gaps of kind loss or outage
  uint64_t left_out = 0;  // samples not stored while the disk refused writes beyond the hold bound
  StoreStats store;
  // The taker thread was still inside a Fast DDS call when the record was closed: the process
  // must end without the DDS teardown, which would wait for it for good.
  bool dds_stuck = false;
};

struct RecorderImpl;

class Recorder {
 public:
  Recorder(const dds::ParticipantOptions& dds_options, RecorderConfig config);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;
  RecorderSummary run();

 private:
  std::unique_ptr<RecorderImpl> impl_;
};

}  // namespace cstr::historian
