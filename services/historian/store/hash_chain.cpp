#include "store/hash_chain.hpp"

#include <openssl/evp.h>
#include <openssl/rand.h>

#include <bit>
#include <cmath>
#include <stdexcept>

namespace cstr::historian {

void CanonicalRow::be64(uint64_t v) {
  const std::size_t n = buf_.size();
  buf_.resize(n + 8);
  for (std::size_t i = 0; i < 8; ++i) buf_[n + i] = static_cast<uint8_t>(v >> (56 - 8 * i));
}
void CanonicalRow::be32(uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) buf_.push_back(static_cast<uint8_t>(v >> s));
}
void CanonicalRow::begin(std::string_view table, int64_t rid) {
  buf_.clear();
  buf_.reserve(512);
  buf_.push_back(static_cast<uint8_t>(table.size()));
  buf_.insert(buf_.end(), table.begin(), table.end());
  be64(static_cast<uint64_t>(rid));
}
void CanonicalRow::null() { buf_.push_back('N'); }
void CanonicalRow::integer(int64_t v) {
  buf_.push_back('I');
  be64(static_cast<uint64_t>(v));
}
void CanonicalRow::real(double v) {
  if (std::isnan(v)) return null();
  if (v == 0.0) v = 0.0;  // SQLite reads -0.0 back as +0.0 (it stores integral REALs as integers)
  buf_.push_back('R');
  be64(std::bit_cast<uint64_t>(v));
}
void CanonicalRow::text(std::string_view v) {
  buf_.push_back('T');
  be32(static_cast<uint32_t>(v.size()));
  buf_.insert(buf_.end(), v.begin(), v.end());
}
void CanonicalRow::blob(std::span<const uint8_t> v) {
  buf_.push_back('B');
  be32(static_cast<uint32_t>(v.size()));
  buf_.insert(buf_.end(), v.begin(), v.end());
}

// ---------------------------------------------------------------------------------------------
Sha256::Sha256() : md_(EVP_MD_fetch(nullptr, "SHA256", nullptr)), ctx_(EVP_MD_CTX_new()) {
  if (md_ == nullptr || ctx_ == nullptr) throw std::runtime_error("OpenSSL: SHA-256 is not available");
}
Sha256::~Sha256() {
  EVP_MD_CTX_free(ctx_);
  EVP_MD_free(md_);
}
Digest Sha256::operator()(std::span<const uint8_t> a, std::span<const uint8_t> b) {
  Digest out{};
  unsigned int n = 0;
  if (EVP_DigestInit_ex2(ctx_, md_, nullptr) != 1 || EVP_DigestUpdate(ctx_, a.data(), a.size()) != 1 ||
      (!b.empty() && EVP_DigestUpdate(ctx_, b.data(), b.size()) != 1) ||
      EVP_DigestFinal_ex(ctx_, out.data(), &n) != 1 || n != out.size())
    throw std::runtime_error("OpenSSL: SHA-256 failed");
  return out;
}

const Digest& HashChain::append(std::span<const uint8_t> canonical) {
  head_ = sha_(head_, canonical);
  return head_;
}
Digest HashChain::link(const Digest& prev, std::span<const uint8_t> canonical) { return sha_(prev, canonical); }

Digest HashChain::genesis(std::string_view database_id) {
  const std::string s = "cstr-historian genesis v1|" + std::string(database_id);
  Sha256 sha;
  return sha({reinterpret_cast<const uint8_t*>(s.data()), s.size()});
}

std::string toHex(std::span<const uint8_t> bytes) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string s;
  s.reserve(bytes.size() * 2);
  for (uint8_t b : bytes) {
    s.push_back(kDigits[b >> 4]);
    s.push_back(kDigits[b & 15]);
  }
  return s;
}

std::optional<Digest> digestFromHex(std::string_view hex) {
  if (hex.size() != 64) return std::nullopt;
  Digest d{};
  auto nibble = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  };
  for (std::size_t i = 0; i < 32; ++i) {
    const int hi = nibble(hex[2 * i]);
    const int lo = nibble(hex[2 * i + 1]);
    if (hi < 0 || lo < 0) return std::nullopt;
    d[i] = static_cast<uint8_t>(hi * 16 + lo);
  }
  return d;
}

std::string randomId() {
  std::array<uint8_t, 16> b{};
  if (RAND_bytes(b.data(), static_cast<int>(b.size())) != 1) throw std::runtime_error("OpenSSL: RAND_bytes failed");
  return toHex(b);
}

}  // namespace cstr::historian
