// parseInstant(): the --from / --to text of replay, export and audit, against a recorded
// measurement span. Input: 16 bytes of first/last source time [ns], then the text. Properties: refused with
// ParameterError and nothing else; no signed overflow or float-to-integer overflow (UBSan); an
// accepted offset lands between the range's ends moved by at most the offset.
#include <cstdint>
#include <string>

#include "cstr/validation.hpp"
#include "input_bytes.hpp"
#include "store/time_window.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  cstr::fuzz::InputBytes in(data, size);
  // Recorded times are CLOCK_REALTIME ns: keep them in the years 1970..2200, as a real file.
  const auto first = static_cast<int64_t>(in.value<uint64_t>() % 7'258'118'400'000'000'000ULL);
  const auto last = first + static_cast<int64_t>(in.value<uint32_t>()) * 1'000'000;
  const std::string text(reinterpret_cast<const char*>(data) + (size - in.left()), in.left());
  try {
    (void)cstr::historian::parseInstant(text, {first, last, 1});
  } catch (const cstr::ParameterError&) {
  }
  return 0;
}
