#pragma once
// Tamper evidence: every row's hash is SHA-256(previous row's hash || canonical form of the row),
// in global record-id order. The canonical form is defined here and in docs/historian.md
// ("Chain canonical form"); the recorder builds it from the values it binds, `verify` from the
// values SQLite returns, through the same encoder. OpenSSL EVP, no DDS, no SQLite.
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

struct evp_md_ctx_st;
struct evp_md_st;

namespace cstr::historian {

using Digest = std::array<uint8_t, 32>;

/// Byte encoding of one row: u8 length + table name, be64 rid, then per column a tag and payload:
/// 'N' (NULL) | 'I' be64 | 'R' be64 IEEE-754 bits (-0 written as +0) | 'T' be32 length + UTF-8 |
/// 'B' be32 length + bytes. NaN is NULL (SQLite stores it so).
class CanonicalRow {
 public:
  void begin(std::string_view table, int64_t rid);
  void null();
  void integer(int64_t v);
  void real(double v);
  void text(std::string_view v);
  void blob(std::span<const uint8_t> v);
  [[nodiscard]] std::span<const uint8_t> bytes() const noexcept { return buf_; }

 private:
  void be64(uint64_t v);
  void be32(uint32_t v);
  std::vector<uint8_t> buf_;
};

/// SHA-256 with one pre-fetched EVP_MD and one reused context (an implicit fetch per call costs
/// more than hashing a row).
class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  /// SHA-256(a || b).
  Digest operator()(std::span<const uint8_t> a, std::span<const uint8_t> b = {});

 private:
  evp_md_st* md_ = nullptr;
  evp_md_ctx_st* ctx_ = nullptr;
};

class HashChain {
 public:
  explicit HashChain(const Digest& head) : head_(head) {}
  /// Appends a row: head = SHA-256(head || canonical); returns the new head.
  const Digest& append(std::span<const uint8_t> canonical);
  /// The hash a row would have after `prev`, without changing the chain.
  Digest link(const Digest& prev, std::span<const uint8_t> canonical);
  [[nodiscard]] const Digest& head() const noexcept { return head_; }
  void reset(const Digest& head) { head_ = head; }

  /// The value before the first row of a new database: SHA-256("cstr-historian genesis v1|" + id).
  static Digest genesis(std::string_view database_id);

 private:
  Sha256 sha_;
  Digest head_;
};

[[nodiscard]] std::string toHex(std::span<const uint8_t> bytes);
[[nodiscard]] std::optional<Digest> digestFromHex(std::string_view hex);
/// 16 random bytes (OpenSSL RAND_bytes) as 32 hex digits: a database's identity.
[[nodiscard]] std::string randomId();

}  // namespace cstr::historian
