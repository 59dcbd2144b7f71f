// Read Device Identification (0x2B/0x0E) byte by byte: the request, good answers, one in two
// parts ("more follows"), exceptions, and every way an answer can be cut off or garbled; the
// server's answer the vPLC gives; the check against the map's [identity]; the TCP frame length.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "cstr/device_identification.hpp"

namespace cstr {
namespace {

using Bytes = std::vector<uint8_t>;
using Kind = DeviceIdReply::Kind;
using Objects = std::vector<DeviceIdObject>;

Bytes text(const std::string& s) { return Bytes(s.begin(), s.end()); }

// An answer PDU: header, then each object as id, length, value.
Bytes answer(uint8_t more, uint8_t next, const std::vector<DeviceIdObject>& objects, uint8_t mei = 0x0E) {
  Bytes b{0x2B, mei, 0x01, 0x81, more, next, static_cast<uint8_t>(objects.size())};
  for (const auto& o : objects) {
    b.push_back(o.id);
    b.push_back(static_cast<uint8_t>(o.value.size()));
    const Bytes v = text(o.value);
    b.insert(b.end(), v.begin(), v.end());
  }
  return b;
}

const std::vector<DeviceIdObject> kVplc{{0x00, "cstr"}, {0x01, "cstr-vplc"}, {0x02, "0.9.0"}};

TEST(DeviceIdentification, TheRequestAsksForTheBasicObjectsFromTheOneGiven) {
  EXPECT_EQ(deviceIdRequest(), (Bytes{0x2B, 0x0E, 0x01, 0x00}));
  EXPECT_EQ(deviceIdRequest(kReadDeviceIdBasic, 0x02), (Bytes{0x2B, 0x0E, 0x01, 0x02}));
}

TEST(DeviceIdentification, AGoodAnswerGivesItsObjects) {
  // A Schneider-style answer, written out: vendor, product code, revision in one PDU.
  const Bytes pdu{0x2B, 0x0E, 0x01, 0x01, 0x00, 0x00, 0x03, 0x00, 0x04, 'a', 'c', 'm',
                  'e',  0x01, 0x03, 'P',  'L',  'C',  0x02, 0x04, 'V',  '2', '.', '1'};
  const DeviceIdReply r = parseDeviceIdReply(pdu);
  ASSERT_EQ(r.kind, Kind::Objects) << r.error;
  EXPECT_FALSE(r.more_follows);
  EXPECT_EQ(r.conformity, 0x01);
  EXPECT_EQ(r.objects, (Objects{{0x00, "acme"}, {0x01, "PLC"}, {0x02, "V2.1"}}));
  // Zero objects is a valid answer too (its check then finds none).
  const DeviceIdReply none = parseDeviceIdReply(answer(0x00, 0x00, {}));
  EXPECT_EQ(none.kind, Kind::Objects);
  EXPECT_TRUE(none.objects.empty());
}

TEST(DeviceIdentification, MoreFollowsSaysWhereTheNextAnswerStarts) {
  const DeviceIdReply r = parseDeviceIdReply(answer(0xFF, 0x01, {{0x00, "cstr"}}));
  ASSERT_EQ(r.kind, Kind::Objects) << r.error;
  EXPECT_TRUE(r.more_follows);
  EXPECT_EQ(r.next_object_id, 0x01);
  EXPECT_EQ(r.objects.size(), 1u);
  const DeviceIdReply bad = parseDeviceIdReply(answer(0x01, 0x01, {{0x00, "cstr"}}));
  EXPECT_EQ(bad.kind, Kind::Malformed);
  EXPECT_EQ(bad.error, "more-follows byte 0x01, not 0x00 or 0xFF");
}

TEST(DeviceIdentification, AnExceptionAnswerCarriesItsCode) {
  const DeviceIdReply r = parseDeviceIdReply(Bytes{0xAB, 0x01});  // illegal function: no 0x2B here
  ASSERT_EQ(r.kind, Kind::Exception);
  EXPECT_EQ(r.exception_code, 0x01);
  EXPECT_EQ(parseDeviceIdReply(Bytes{0xAB, 0x02}).exception_code, 0x02);
  EXPECT_EQ(parseDeviceIdReply(Bytes{0xAB}).kind, Kind::Malformed);
  EXPECT_EQ(parseDeviceIdReply(Bytes{0xAB, 0x01, 0x00}).error, "an exception answer of 3 bytes, not 2");
}

TEST(DeviceIdentification, AnotherMeiTypeOrFunctionIsMalformed) {
  EXPECT_EQ(parseDeviceIdReply(answer(0x00, 0x00, kVplc, 0x0D)).error, "MEI type 0x0D, not 0x0E");  // CANopen
  Bytes other = answer(0x00, 0x00, kVplc);
  other[0] = 0x03;
  EXPECT_EQ(parseDeviceIdReply(other).error, "function code 0x03, not 0x2B");
  Bytes code = answer(0x00, 0x00, kVplc);
  code[2] = 0x07;
  EXPECT_EQ(parseDeviceIdReply(code).error, "read code 0x07, not 0x01..0x04");
}

TEST(DeviceIdentification, ATruncatedAnswerIsMalformedAtEveryLength) {
  const Bytes full = answer(0x00, 0x00, kVplc);
  // Every prefix shorter than the whole: never an exception, never objects.
  for (std::size_t n = 0; n < full.size(); ++n) {
    const DeviceIdReply r = parseDeviceIdReply(std::span<const uint8_t>(full.data(), n));
    EXPECT_EQ(r.kind, Kind::Malformed) << n << " bytes";
    EXPECT_FALSE(r.error.empty()) << n;
  }
  EXPECT_EQ(parseDeviceIdReply(std::span<const uint8_t>(full.data(), 5)).error,
            "5 bytes, shorter than the answer's 7-byte header");
  EXPECT_EQ(parseDeviceIdReply(std::span<const uint8_t>(full.data(), full.size() - 1)).error,
            "object 3 of 3 is cut off at byte " + std::to_string(full.size() - 1));
}

TEST(DeviceIdentification, GarbageCountsAndTrailingBytesAreMalformed) {
  Bytes count = answer(0x00, 0x00, kVplc);
  count[6] = 0xFF;  // 255 objects announced, 3 present
  EXPECT_EQ(parseDeviceIdReply(count).error, "object 4 of 255 is cut off at byte " + std::to_string(count.size()));
  Bytes length = answer(0x00, 0x00, kVplc);
  length[8] = 0xF0;  // the first object claims 240 bytes
  EXPECT_EQ(parseDeviceIdReply(length).kind, Kind::Malformed);
  Bytes tail = answer(0x00, 0x00, kVplc);
  tail.push_back(0x00);
  EXPECT_EQ(parseDeviceIdReply(tail).error, "1 bytes after the last of 3 objects");
  const Bytes ones(20, 0xFF);
  EXPECT_EQ(parseDeviceIdReply(ones).kind, Kind::Malformed);
}

TEST(DeviceIdentification, TheDevicesAnswerParsesBackToItsObjects) {
  const Bytes a = deviceIdAnswer(deviceIdRequest(), kVplc);
  EXPECT_EQ(a, answer(0x00, 0x00, kVplc));
  EXPECT_EQ(parseDeviceIdReply(a).objects, kVplc);
  // From object 1 on; an unknown object restarts the stream at the first.
  EXPECT_EQ(parseDeviceIdReply(deviceIdAnswer(deviceIdRequest(0x01, 0x01), kVplc)).objects.front().id, 0x01);
  EXPECT_EQ(parseDeviceIdReply(deviceIdAnswer(deviceIdRequest(0x01, 0x55), kVplc)).objects, kVplc);
  // Individual access: that object, or illegal data address.
  const DeviceIdReply one = parseDeviceIdReply(deviceIdAnswer(deviceIdRequest(0x04, 0x02), kVplc));
  EXPECT_EQ(one.objects, (Objects{{0x02, "0.9.0"}}));
  EXPECT_EQ(deviceIdAnswer(deviceIdRequest(0x04, 0x55), kVplc), (Bytes{0xAB, 0x02}));
  // A bad read code or length: illegal data value; another MEI type: illegal function.
  EXPECT_EQ(deviceIdAnswer(deviceIdRequest(0x05, 0x00), kVplc), (Bytes{0xAB, 0x03}));
  EXPECT_EQ(deviceIdAnswer(Bytes{0x2B, 0x0E, 0x01}, kVplc), (Bytes{0xAB, 0x03}));
  EXPECT_EQ(deviceIdAnswer(Bytes{0x2B, 0x0D, 0x01, 0x00}, kVplc), (Bytes{0xAB, 0x01}));
  EXPECT_EQ(deviceIdException(0x01), (Bytes{0xAB, 0x01}));
}

TEST(DeviceIdentification, ObjectsThatDoNotFitOnePduFollowInTheNext) {
  const Objects big{{0x00, std::string(200, 'v')}, {0x01, std::string(200, 'p')}, {0x02, "1.0"}};
  const Bytes first = deviceIdAnswer(deviceIdRequest(), big);
  EXPECT_LE(first.size(), kMaxModbusPdu);
  const DeviceIdReply r1 = parseDeviceIdReply(first);
  ASSERT_EQ(r1.kind, Kind::Objects) << r1.error;
  EXPECT_TRUE(r1.more_follows);
  EXPECT_EQ(r1.next_object_id, 0x01);
  ASSERT_EQ(r1.objects.size(), 1u);
  const DeviceIdReply r2 = parseDeviceIdReply(deviceIdAnswer(deviceIdRequest(0x01, r1.next_object_id), big));
  EXPECT_FALSE(r2.more_follows);
  EXPECT_EQ(r2.objects, (Objects{big[1], big[2]}));
  // The longest value that fits alone fits; one byte more is the caller's error.
  EXPECT_LE(deviceIdAnswer(deviceIdRequest(), Objects{{0x00, std::string(kMaxDeviceIdValue, 'x')}}).size(),
            kMaxModbusPdu);
  EXPECT_THROW(deviceIdAnswer(deviceIdRequest(), Objects{{0x00, std::string(kMaxDeviceIdValue + 1, 'x')}}),
               std::invalid_argument);
}

TEST(DeviceIdentification, TheCheckNamesEachDifferenceAndSkipsKeysLeftOut) {
  FieldDeviceIdentity want;
  EXPECT_FALSE(want.checked());
  EXPECT_EQ(identityMismatch(want, Objects{}), "");  // nothing configured: nothing to find
  want.vendor = "cstr";
  want.product_code = "cstr-vplc";
  EXPECT_TRUE(want.checked());
  EXPECT_EQ(identityMismatch(want, kVplc), "");  // the revision is not checked
  // Padding of a fixed-size PLC string is not a difference; case is.
  EXPECT_EQ(identityMismatch(want, Objects{{0x00, std::string("cstr  \0\0", 8)}, {0x01, "cstr-vplc"}}), "");
  EXPECT_EQ(identityMismatch(want, Objects{{0x00, "CSTR"}, {0x01, "cstr-vplc"}}),
            "vendor 'cstr' expected, found 'CSTR'");
  want.revision = "1.0";
  EXPECT_EQ(identityMismatch(want, Objects{{0x00, "acme"}}),
            "vendor 'cstr' expected, found 'acme'; product-code 'cstr-vplc' expected, the device sent none "
            "(object 0x01); revision '1.0' expected, the device sent none (object 0x02)");
  EXPECT_EQ(describeIdentity(kVplc), "vendor 'cstr', product-code 'cstr-vplc', revision '0.9.0'");
  EXPECT_EQ(describeIdentity(want), "vendor 'cstr', product-code 'cstr-vplc', revision '1.0'");
  // A device's control characters do not reach the event log as such.
  EXPECT_EQ(describeIdentity(Objects{{0x00, "a\nb\x1b"}}),
            "vendor 'a\\x0Ab\\x1B', product-code (none), revision (none)");
}

TEST(DeviceIdentification, TheTcpFrameLengthComesFromItsHeader) {
  // Transaction 0x0001, protocol 0, 6 bytes follow (unit id and a 5-byte PDU), unit 1.
  EXPECT_EQ(mbapFrameLength(Bytes{0x00, 0x01, 0x00, 0x00, 0x00, 0x06, 0x01}), 12u);
  EXPECT_EQ(mbapFrameLength(Bytes{0x00, 0x01, 0x00, 0x00, 0x00, 0xFE, 0x01}), 260u);           // the largest
  EXPECT_FALSE(mbapFrameLength(Bytes{0x00, 0x01, 0x00, 0x00, 0x00, 0xFF, 0x01}).has_value());  // too long
  EXPECT_FALSE(mbapFrameLength(Bytes{0x00, 0x01, 0x00, 0x00, 0x00, 0x01, 0x01}).has_value());  // no PDU
  EXPECT_FALSE(mbapFrameLength(Bytes{0x00, 0x01, 0x00, 0x01, 0x00, 0x06, 0x01}).has_value());  // not Modbus
  EXPECT_FALSE(mbapFrameLength(Bytes{0x00, 0x01, 0x00, 0x00, 0x00}).has_value());              // short
}

}  // namespace
}  // namespace cstr
