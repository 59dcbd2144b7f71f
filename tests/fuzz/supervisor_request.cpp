// The supervisor's request validation (cstr/request from cstrctl, cstr-hmi or anyone who can write
// the topic). Input: either the text form (the command and its arguments separated by NUL bytes,
// as the historian's request table holds them), turned into a typed request by
// requests::fromText, or the same bytes as the CDR a hostile writer could send. Properties:
// validateRequest refuses with BadRequest and nothing else; what it accepts is finite and within
// the documented bounds; a typed request survives CDR and its text form unchanged; printable()
// returns printable ASCII of bounded length.
#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastcdr/exceptions/Exception.h>

#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "cstr/dds/requests.hpp"
#include "request.hpp"

namespace sup = cstr::supervisor;
namespace rq = cstr::requests;

namespace {

void checkAccepted(const cstr::msg::Request& request) {
  try {
    const auto r = sup::validateRequest(request);
    if (r.timeout.count() < 1 || r.timeout.count() > 600000) std::abort();
    if (const auto* s = std::get_if<sup::SetpointCmd>(&r.command); s && !std::isfinite(s->value)) std::abort();
    if (const auto* d = std::get_if<sup::DisturbCmd>(&r.command); d && !std::isfinite(d->caf)) std::abort();
    if (const auto* e = std::get_if<sup::EventsCmd>(&r.command); e && (e->last < 1 || e->last > sup::kMaxEvents))
      std::abort();
    if (const auto* s = std::get_if<sup::SwapCmd>(&r.command); s && !cstr::validIdentifier(s->controller)) std::abort();
    if (const auto* t = std::get_if<sup::TuneCmd>(&r.command)) {
      if (t->parameters.empty() || t->parameters.size() > sup::kMaxParameters) std::abort();
      // Every value is a finite number or a word (a named choice), never both, never neither.
      for (const auto& p : t->parameters)
        if (p.name.empty() || !std::isfinite(p.value) || (!p.text.empty() && p.value != 0.0)) std::abort();
    }
  } catch (const sup::BadRequest& e) {
    if (std::string(e.what()).empty()) std::abort();  // every refusal says why
  }
}

std::vector<char> serialize(const cstr::msg::Request& r) {
  std::vector<char> buf(cstr::msg::Request::getCdrSerializedSize(r) + 64);
  eprosima::fastcdr::FastBuffer fb(buf.data(), buf.size());
  eprosima::fastcdr::Cdr cdr(fb);
  r.serialize(cdr);
  buf.resize(cdr.getSerializedDataLength());
  return buf;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string in(reinterpret_cast<const char*>(data), size);
  const std::string shown = sup::printable(in);
  for (char ch : shown)
    if (!std::isprint(static_cast<unsigned char>(ch))) std::abort();
  if (shown.size() > 48 + 3) std::abort();

  // The text form, as the historian replays it.
  std::vector<std::string> parts;
  for (size_t pos = 0;;) {
    const size_t z = in.find('\0', pos);
    parts.push_back(in.substr(pos, z == std::string::npos ? std::string::npos : z - pos));
    if (z == std::string::npos) break;
    pos = z + 1;
  }
  cstr::msg::Request typed;
  typed.loop_id("R1");
  typed.client_id("fuzz");
  try {
    uint32_t timeout_ms = 0;
    typed.args(rq::fromText(parts.front(), std::vector<std::string>(parts.begin() + 1, parts.end()), &timeout_ms));
    typed.timeout_ms(timeout_ms);
  } catch (const cstr::ParameterError& e) {
    if (std::string(e.what()).empty()) std::abort();
    typed.args()._d() = static_cast<cstr::msg::RequestKind>(rq::kUnknownKind);
  }
  checkAccepted(typed);
  // On the wire and back: the same request.
  auto bytes = serialize(typed);
  cstr::msg::Request back;
  {
    eprosima::fastcdr::FastBuffer fb(bytes.data(), bytes.size());
    eprosima::fastcdr::Cdr cdr(fb);
    back.deserialize(cdr);
  }
  // Compared as bytes: a NaN setpoint (refused, but a request all the same) is not == itself.
  if (serialize(back) != bytes) std::abort();
  // Its text form reads back as the same request (what the historian records, replay publishes).
  if (back.args()._d() != static_cast<cstr::msg::RequestKind>(rq::kUnknownKind)) {
    const auto text = rq::toText(back);
    uint32_t timeout_ms = 0;
    cstr::msg::Request again = back;
    again.args(rq::fromText(text.command, text.args, &timeout_ms));
    again.timeout_ms(timeout_ms);
    if (serialize(again) != bytes) std::abort();
  }

  // The raw bytes as the CDR of a Request from a hostile writer.
  std::vector<char> raw(in.begin(), in.end());
  cstr::msg::Request hostile;
  try {
    eprosima::fastcdr::FastBuffer fb(raw.data(), raw.size());
    eprosima::fastcdr::Cdr cdr(fb);
    hostile.deserialize(cdr);
  } catch (const eprosima::fastcdr::exception::Exception&) {
    return 0;  // truncated or oversized: Fast DDS drops such a sample
  } catch (const std::bad_alloc&) {
    return 0;
  }
  checkAccepted(hostile);
  return 0;
}
