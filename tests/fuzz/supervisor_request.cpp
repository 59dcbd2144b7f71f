// The supervisor's request parser (cstr/request from cstrctl or anyone who can write the topic).
// Input: the command and its arguments separated by NUL bytes. Properties: parseRequest refuses
// with BadRequest and nothing else; what it accepts is finite and within the documented bounds;
// printable() returns printable ASCII of bounded length.
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "request.hpp"

namespace sup = cstr::supervisor;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string in(reinterpret_cast<const char*>(data), size);
  std::vector<std::string> parts;
  for (size_t pos = 0;;) {
    const size_t z = in.find('\0', pos);
    parts.push_back(in.substr(pos, z == std::string::npos ? std::string::npos : z - pos));
    if (z == std::string::npos) break;
    pos = z + 1;
  }
  const std::string command = parts.front();
  const std::vector<std::string> args(parts.begin() + 1, parts.end());
  const std::string shown = sup::printable(in);
  for (char ch : shown)
    if (!std::isprint(static_cast<unsigned char>(ch))) std::abort();
  if (shown.size() > 48 + 3) std::abort();
  try {
    const auto r = sup::parseRequest(command, args);
    if (r.timeout.count() < 1 || r.timeout.count() > 600000) std::abort();
    if (const auto* s = std::get_if<sup::SetpointCmd>(&r.command); s && !std::isfinite(s->value)) std::abort();
    if (const auto* d = std::get_if<sup::DisturbCmd>(&r.command); d && !std::isfinite(d->caf)) std::abort();
    if (const auto* e = std::get_if<sup::EventsCmd>(&r.command); e && (e->last < 1 || e->last > sup::kMaxEvents))
      std::abort();
    if (const auto* t = std::get_if<sup::TuneCmd>(&r.command)) {
      if (t->parameters.empty()) std::abort();
      // Every value is a finite number or a word (a named choice), never both, never neither.
      for (const auto& p : t->parameters)
        if (p.name.empty() || !std::isfinite(p.value) || (!p.text.empty() && p.value != 0.0)) std::abort();
    }
  } catch (const sup::BadRequest& e) {
    if (std::string(e.what()).empty()) std::abort();  // every refusal says why
  }
  return 0;
}
