#include "cstr/device_identification.hpp"

#include <algorithm>
#include <cstdio>
#include <stdexcept>

namespace cstr {

namespace {

constexpr uint8_t kExceptionBit = 0x80;
constexpr uint8_t kConformityBasicStreamAndIndividual = 0x81;
constexpr std::size_t kHeader = 7;  // function, MEI type, code, conformity, more follows, next id, count

std::string hex(unsigned v) {
  char b[8];
  std::snprintf(b, sizeof b, "0x%02X", v);
  return b;
}

DeviceIdReply malformed(std::string why) {
  DeviceIdReply r;
  r.kind = DeviceIdReply::Kind::Malformed;
  r.error = std::move(why);
  return r;
}

// The highest object id a stream read with this code returns: basic, regular, extended.
unsigned lastIdOf(uint8_t code) { return code == 1 ? 0x02u : code == 2 ? 0x7Fu : 0xFFu; }

const DeviceIdObject* find(std::span<const DeviceIdObject> objects, uint8_t id) {
  const auto it = std::find_if(objects.begin(), objects.end(), [&](const DeviceIdObject& o) { return o.id == id; });
  return it == objects.end() ? nullptr : &*it;
}

// A device's text as events show it: bytes outside printable ASCII escaped, so that a device cannot
// write control characters into the event log.
std::string printable(const std::string& v) {
  std::string t;
  for (char c : v) t += c >= ' ' && c <= '~' ? std::string(1, c) : "\\x" + hex(static_cast<uint8_t>(c)).substr(2);
  return t;
}

std::string trimmed(std::string v) {
  while (!v.empty() && (v.back() == ' ' || v.back() == '\0')) v.pop_back();
  return v;
}

struct Key {
  const char* name;
  uint8_t id;
  const std::optional<std::string> FieldDeviceIdentity::*expected;
};
constexpr Key kKeys[] = {{"vendor", kVendorName, &FieldDeviceIdentity::vendor},
                         {"product-code", kProductCode, &FieldDeviceIdentity::product_code},
                         {"revision", kMajorMinorRevision, &FieldDeviceIdentity::revision}};

}  // namespace

std::vector<uint8_t> deviceIdRequest(uint8_t read_code, uint8_t object_id) {
  return {kModbusEncapsulatedInterface, kMeiReadDeviceId, read_code, object_id};
}

DeviceIdReply parseDeviceIdReply(std::span<const uint8_t> pdu) {
  if (pdu.empty()) return malformed("an empty answer");
  if (pdu[0] == (kModbusEncapsulatedInterface | kExceptionBit)) {
    if (pdu.size() != 2) return malformed("an exception answer of " + std::to_string(pdu.size()) + " bytes, not 2");
    DeviceIdReply r;
    r.kind = DeviceIdReply::Kind::Exception;
    r.exception_code = pdu[1];
    return r;
  }
  if (pdu[0] != kModbusEncapsulatedInterface) return malformed("function code " + hex(pdu[0]) + ", not 0x2B");
  if (pdu.size() < kHeader)
    return malformed(std::to_string(pdu.size()) + " bytes, shorter than the answer's 7-byte header");
  if (pdu[1] != kMeiReadDeviceId) return malformed("MEI type " + hex(pdu[1]) + ", not 0x0E");
  if (pdu[2] < kReadDeviceIdBasic || pdu[2] > kReadDeviceIdIndividual)
    return malformed("read code " + hex(pdu[2]) + ", not 0x01..0x04");
  if (pdu[4] != 0x00 && pdu[4] != 0xFF) return malformed("more-follows byte " + hex(pdu[4]) + ", not 0x00 or 0xFF");
  DeviceIdReply r;
  r.kind = DeviceIdReply::Kind::Objects;
  r.conformity = pdu[3];
  r.more_follows = pdu[4] == 0xFF;
  r.next_object_id = pdu[5];
  const unsigned count = pdu[6];
  std::size_t at = kHeader;
  for (unsigned i = 0; i < count; ++i) {
    if (at + 2 > pdu.size() || at + 2 + pdu[at + 1] > pdu.size())
      return malformed("object " + std::to_string(i + 1) + " of " + std::to_string(count) + " is cut off at byte " +
                       std::to_string(pdu.size()));
    const auto* value = reinterpret_cast<const char*>(pdu.data() + at + 2);
    r.objects.push_back({pdu[at], std::string(value, pdu[at + 1])});
    at += 2 + pdu[at + 1];
  }
  if (at != pdu.size())
    return malformed(std::to_string(pdu.size() - at) + " bytes after the last of " + std::to_string(count) +
                     " objects");
  return r;
}

std::vector<uint8_t> deviceIdException(uint8_t code) {
  return {static_cast<uint8_t>(kModbusEncapsulatedInterface | kExceptionBit), code};
}

std::vector<uint8_t> deviceIdAnswer(std::span<const uint8_t> request, std::span<const DeviceIdObject> objects) {
  for (const DeviceIdObject& o : objects)
    if (o.value.size() > kMaxDeviceIdValue)
      throw std::invalid_argument("device identification object " + hex(o.id) + " is " +
                                  std::to_string(o.value.size()) + " bytes; allowed: at most " +
                                  std::to_string(kMaxDeviceIdValue));
  if (request.size() >= 2 && request[1] != kMeiReadDeviceId) return deviceIdException(0x01);
  if (request.size() != 4 || request[2] < kReadDeviceIdBasic || request[2] > kReadDeviceIdIndividual)
    return deviceIdException(0x03);
  const uint8_t code = request[2];
  const uint8_t first = request[3];
  std::vector<uint8_t> out{
      kModbusEncapsulatedInterface, kMeiReadDeviceId, code, kConformityBasicStreamAndIndividual, 0x00, 0x00, 0x00};
  auto put = [&](const DeviceIdObject& o) {
    out.push_back(o.id);
    out.push_back(static_cast<uint8_t>(o.value.size()));
    out.insert(out.end(), o.value.begin(), o.value.end());
    ++out[6];
  };
  if (code == kReadDeviceIdIndividual) {
    const DeviceIdObject* o = find(objects, first);
    if (o == nullptr) return deviceIdException(0x02);
    put(*o);
    return out;
  }
  // An unknown first object restarts the stream at the beginning (6.21).
  const bool known = find(objects, first) != nullptr && first <= lastIdOf(code);
  for (const DeviceIdObject& o : objects) {
    if (o.id > lastIdOf(code) || (known && o.id < first)) continue;
    if (out.size() + 2 + o.value.size() > kMaxModbusPdu) {
      out[4] = 0xFF;  // more follows, from this object
      out[5] = o.id;
      break;
    }
    put(o);
  }
  return out;
}

std::string identityMismatch(const FieldDeviceIdentity& expected, std::span<const DeviceIdObject> found) {
  std::string diff;
  for (const Key& k : kKeys) {
    const std::optional<std::string>& want = expected.*k.expected;
    if (!want) continue;
    const DeviceIdObject* o = find(found, k.id);
    if (o != nullptr && trimmed(o->value) == *want) continue;
    diff += (diff.empty() ? "" : "; ") + std::string(k.name) + " '" + *want + "' expected, " +
            (o == nullptr ? "the device sent none (object " + hex(k.id) + ")" : "found '" + printable(o->value) + "'");
  }
  return diff;
}

std::string describeIdentity(std::span<const DeviceIdObject> found) {
  std::string t;
  for (const Key& k : kKeys) {
    const DeviceIdObject* o = find(found, k.id);
    t += (t.empty() ? "" : ", ") + std::string(k.name) + (o == nullptr ? " (none)" : " '" + printable(o->value) + "'");
  }
  return t;
}

std::string describeIdentity(const FieldDeviceIdentity& expected) {
  std::string t;
  for (const Key& k : kKeys)
    if (const auto& v = expected.*k.expected; v) t += (t.empty() ? "" : ", ") + std::string(k.name) + " '" + *v + "'";
  return t;
}

std::optional<std::size_t> mbapFrameLength(std::span<const uint8_t> header) noexcept {
  if (header.size() < 7 || header[2] != 0 || header[3] != 0) return std::nullopt;
  const std::size_t length = (std::size_t{header[4]} << 8) | header[5];
  if (length < 2 || length > kMaxModbusPdu + 1) return std::nullopt;
  return 6 + length;
}

}  // namespace cstr
