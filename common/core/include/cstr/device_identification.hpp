#pragma once
// Modbus "Read Device Identification" (function 0x2B, MEI type 0x0E; Modbus Application Protocol
// V1.1b3, 6.21): the request, a device's answer parsed, the answer a device gives, and the check
// of what it said against the register map's [identity]. Pure bytes of the PDU (from the function
// code on) and of the TCP frame's header, so that the field backend (the client) and the virtual
// PLC (the server) share one codec that unit tests cover byte by byte; libmodbus 3.1.6 has none.
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace cstr {

inline constexpr uint8_t kModbusEncapsulatedInterface = 0x2B;  // the function code (MEI transport)
inline constexpr uint8_t kMeiReadDeviceId = 0x0E;              // its MEI type
inline constexpr uint8_t kReadDeviceIdBasic = 0x01;            // stream access to the basic objects
inline constexpr uint8_t kReadDeviceIdIndividual = 0x04;       // one object
// The basic objects, mandatory in a device that offers the function.
inline constexpr uint8_t kVendorName = 0x00;
inline constexpr uint8_t kProductCode = 0x01;
inline constexpr uint8_t kMajorMinorRevision = 0x02;
inline constexpr std::size_t kMaxModbusPdu = 253;
/// The longest object value one answer can carry (the PDU less its 7-byte header and 2 per object).
inline constexpr std::size_t kMaxDeviceIdValue = kMaxModbusPdu - 7 - 2;

/// What the register map expects of the device; a key left out is not checked.
struct FieldDeviceIdentity {
  std::optional<std::string> vendor;        // object 0x00, VendorName
  std::optional<std::string> product_code;  // 0x01, ProductCode
  std::optional<std::string> revision;      // 0x02, MajorMinorRevision
  [[nodiscard]] bool checked() const noexcept { return vendor || product_code || revision; }
};

struct DeviceIdObject {
  uint8_t id = 0;
  std::string value;
  bool operator==(const DeviceIdObject&) const = default;
};

/// The request PDU: 0x2B 0x0E, the read code, the first object wanted.
std::vector<uint8_t> deviceIdRequest(uint8_t read_code = kReadDeviceIdBasic, uint8_t object_id = 0);

struct DeviceIdReply {
  enum class Kind { Objects, Exception, Malformed };
  Kind kind = Kind::Malformed;
  uint8_t exception_code = 0;  // Exception: the device's code (1, illegal function: it lacks 0x2B)
  std::string error;           // Malformed: what is wrong, for the event
  uint8_t conformity = 0;
  bool more_follows = false;  // the objects continue in another answer, from next_object_id
  uint8_t next_object_id = 0;
  std::vector<DeviceIdObject> objects;
};
/// A device's answer PDU. Never throws: an answer short, long, of another function or MEI type,
/// or inconsistent in its counts is Malformed, saying where.
DeviceIdReply parseDeviceIdReply(std::span<const uint8_t> pdu);

/// The server's answer PDU to a request PDU, from the device's objects (in id order). Stream
/// access (codes 1..3, each level holding the lower ones) from the object asked for, or from the
/// first if there is no such object (as the protocol says), as many as fit one PDU, "more follows"
/// otherwise; individual access (4): that object. Exceptions: 1 for another MEI type, 3 for a
/// request of the wrong length or an unknown code, 2 for an unknown object asked individually.
/// Throws std::invalid_argument if an object is longer than kMaxDeviceIdValue.
std::vector<uint8_t> deviceIdAnswer(std::span<const uint8_t> request, std::span<const DeviceIdObject> objects);
/// An exception answer PDU (0xAB and the code).
std::vector<uint8_t> deviceIdException(uint8_t code);

/// "" when the objects found hold every expected value; else each difference, e.g.
/// "vendor 'acme' expected, found 'cstr'". A device's value is compared with its trailing spaces
/// and NULs removed (the padding of a fixed-size field in a PLC's program).
std::string identityMismatch(const FieldDeviceIdentity& expected, std::span<const DeviceIdObject> found);
/// The basic objects found, for events: "vendor 'cstr', product-code 'cstr-vplc', revision '0.9.0'".
std::string describeIdentity(std::span<const DeviceIdObject> found);
/// The expected ones in the same words (keys not checked left out).
std::string describeIdentity(const FieldDeviceIdentity& expected);

/// Modbus TCP: a frame's whole length from its 7-byte MBAP header (transaction id, protocol id 0,
/// the length of what follows it, unit id); nullopt if the header is short, not Modbus (protocol
/// id other than 0) or its length is outside [2, 254]. libmodbus reads a 0x2B frame only in
/// part: the adapters read the rest by this.
std::optional<std::size_t> mbapFrameLength(std::span<const uint8_t> header) noexcept;

}  // namespace cstr
