#pragma once
// Which device addresses the field I/O may talk to: IPv4 addresses and CIDR prefixes, as in the
// register map's `[device] allow`. Pure text and arithmetic (no sockets), so that the config check
// at start and the check of the peer actually connected apply one rule.
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace cstr {

/// A dotted quad "a.b.c.d" (four decimal numbers 0..255, no sign, space or leading zero: "010"
/// would be octal to inet_aton) as a host-order number; nullopt for anything else, a name included.
std::optional<uint32_t> parseIpv4Address(std::string_view text) noexcept;
std::string formatIpv4Address(uint32_t address);

/// One entry of an allow-list: a network of `length` leading bits (32: one address).
struct Ipv4Prefix {
  uint32_t network = 0;
  int length = 32;
  [[nodiscard]] bool contains(uint32_t address) const noexcept;
  bool operator==(const Ipv4Prefix&) const = default;
};

/// "a.b.c.d" or "a.b.c.d/n" with n in 0..32 and no address bit set past n ("10.1.2.5/24" is a typo
/// for a host or a network; refused). Throws std::invalid_argument saying what is wrong; the
/// caller names the key.
Ipv4Prefix parseIpv4Prefix(std::string_view text);
/// "10.1.2.0/24"; an address alone for a /32.
std::string toString(const Ipv4Prefix& p);
/// Whether a prefix of the list holds the address (an empty list holds none).
bool allowListContains(std::span<const Ipv4Prefix> allow, uint32_t address) noexcept;
/// The list as the config writes it: ["127.0.0.1", "10.1.2.0/24"].
std::string formatAllowList(std::span<const Ipv4Prefix> allow);

}  // namespace cstr
