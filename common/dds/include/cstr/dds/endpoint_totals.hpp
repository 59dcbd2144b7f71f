#pragma once
// What every DDS writer and reader of one participant add up to, for the metrics endpoint
// (services/common telemetry). Plain atomics, no Fast DDS types: the listeners of the endpoints
// update them, a scrape on another thread reads them.
#include <atomic>

namespace cstr::dds {

struct EndpointTotals {
  std::atomic<long> writers_matched{0};            // readers matched, summed over this participant's writers
  std::atomic<long> readers_matched{0};            // writers matched, summed over its readers
  std::atomic<long> offered_deadline_missed{0};    // writers: a sample not written within the deadline
  std::atomic<long> requested_deadline_missed{0};  // readers: a sample not received within the deadline
};

}  // namespace cstr::dds
