#include "cstr/ipv4_allow_list.hpp"

#include <stdexcept>

namespace cstr {

namespace {

// A decimal number of 1..3 digits without a leading zero, at most `max`; nullopt otherwise.
std::optional<uint32_t> decimal(std::string_view t, uint32_t max) noexcept {
  if (t.empty() || t.size() > 3 || (t.size() > 1 && t.front() == '0')) return std::nullopt;
  uint32_t v = 0;
  for (char c : t) {
    if (c < '0' || c > '9') return std::nullopt;
    v = v * 10 + static_cast<uint32_t>(c - '0');
  }
  if (v > max) return std::nullopt;
  return v;
}

uint32_t mask(int length) noexcept { return length == 0 ? 0u : ~uint32_t{0} << (32 - length); }

}  // namespace

std::optional<uint32_t> parseIpv4Address(std::string_view text) noexcept {
  uint32_t address = 0;
  for (int part = 0; part < 4; ++part) {
    const auto dot = text.find('.');
    if ((part < 3) != (dot != std::string_view::npos)) return std::nullopt;  // exactly three dots
    const auto octet = decimal(text.substr(0, dot), 255);
    if (!octet) return std::nullopt;
    address = (address << 8) | *octet;
    text = part < 3 ? text.substr(dot + 1) : std::string_view{};
  }
  return address;
}

std::string formatIpv4Address(uint32_t a) {
  return std::to_string(a >> 24) + "." + std::to_string((a >> 16) & 0xFFu) + "." + std::to_string((a >> 8) & 0xFFu) +
         "." + std::to_string(a & 0xFFu);
}

bool Ipv4Prefix::contains(uint32_t address) const noexcept { return (address & mask(length)) == network; }

Ipv4Prefix parseIpv4Prefix(std::string_view text) {
  const auto slash = text.find('/');
  const auto address = parseIpv4Address(text.substr(0, slash));
  if (!address) throw std::invalid_argument("is not an IPv4 address (a.b.c.d, each 0..255) or prefix (a.b.c.d/n)");
  Ipv4Prefix p{*address, 32};
  if (slash == std::string_view::npos) return p;
  const auto length = decimal(text.substr(slash + 1), 32);
  if (!length) throw std::invalid_argument("has a prefix length that is not an integer in [0, 32]");
  p.length = static_cast<int>(*length);
  if ((p.network & ~mask(p.length)) != 0)
    throw std::invalid_argument("has address bits set past its /" + std::to_string(p.length) + " (the network is " +
                                formatIpv4Address(p.network & mask(p.length)) + "/" + std::to_string(p.length) +
                                ", the host alone " + formatIpv4Address(p.network) + ")");
  return p;
}

std::string toString(const Ipv4Prefix& p) {
  return formatIpv4Address(p.network) + (p.length == 32 ? "" : "/" + std::to_string(p.length));
}

bool allowListContains(std::span<const Ipv4Prefix> allow, uint32_t address) noexcept {
  for (const Ipv4Prefix& p : allow)
    if (p.contains(address)) return true;
  return false;
}

std::string formatAllowList(std::span<const Ipv4Prefix> allow) {
  std::string t = "[";
  for (const Ipv4Prefix& p : allow) t += (t.size() > 1 ? ", \"" : "\"") + toString(p) + "\"";
  return t + "]";
}

}  // namespace cstr
