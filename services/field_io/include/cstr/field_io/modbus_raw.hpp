#pragma once
// What libmodbus 3.1.6 lacks for function 0x2B (Read Device Identification) and the allow-list:
// reading the rest of a frame it read only in part, sending a frame as it is, and the address of
// the peer a socket is connected to. Plain POSIX sockets; the framing rules are in the core
// (cstr/device_identification.hpp).
#include <cstdint>
#include <optional>
#include <span>
#include <string>

namespace cstr::field_io {

/// Reads frame[have, want) from socket `fd`, waiting at most timeout_s for each part. False with
/// errno set (ETIMEDOUT, ECONNRESET, or the socket's error).
bool readFrameRest(int fd, uint8_t* frame, std::size_t have, std::size_t want, double timeout_s);
/// Writes the whole frame; false with errno set.
bool sendFrame(int fd, std::span<const uint8_t> frame);
/// The IPv4 address (host order) of the peer of socket `fd`, an IPv4-mapped IPv6 peer included;
/// nullopt for another family or an error. `text` gets "ADDR:PORT" either way.
std::optional<uint32_t> peerIpv4(int fd, std::string& text);

}  // namespace cstr::field_io
