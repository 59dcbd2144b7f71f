#include "latency_recorder.hpp"

#include <cstdio>
#include <memory>
#include <stdexcept>

namespace cstr::plant {

void LatencyRecorder::write(const std::string& path) const {
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "w"), &std::fclose);
  if (!f) throw std::runtime_error("cannot write latency file '" + path + "'");
  for (const int64_t ns : rtt_ns_) std::fprintf(f.get(), "%.3f\n", static_cast<double>(ns) / 1e3);
}

}  // namespace cstr::plant
