#pragma once
// Who may use cstr-hmi: the --users file (`name role sha256-of-token` per line). Pure: no HTTP.
#include <optional>
#include <string>
#include <vector>

namespace cstr::hmi {

// An operator runs the loop (swap, setpoint, disturbance, acknowledge); an engineer also tunes
// it, as in a DCS, where tuning is an engineering action; a viewer only reads.
enum class Role { Viewer, Operator, Engineer };

/// "viewer", "operator", "engineer".
const char* roleName(Role role);

/// May change the loop (every POST but tune).
inline bool mayOperate(Role role) { return role == Role::Operator || role == Role::Engineer; }

struct User {
  std::string name;
  Role role = Role::Viewer;
};

/// Lower-case hex SHA-256 of `text` (OpenSSL).
std::string sha256Hex(const std::string& text);

/// The shortest token accepted: 22 base64url characters carry 132 bits, so a hash of a token
/// (not a password) is enough, and a guessed one is out of reach.
inline constexpr std::size_t kMinTokenLength = 22;

/// A new token of 32 base64url characters (192 random bits from OpenSSL's RAND_bytes).
std::string newToken();

class UserTable {
 public:
  /// Parses the file's text; throws cstr::ParameterError naming the line, the field and what is
  /// allowed. Blank lines and lines starting with '#' are skipped. `source` names the file.
  static UserTable parse(const std::string& text, const std::string& source);
  static UserTable load(const std::string& path);

  /// The user whose token hashes to a listed digest; every entry is compared in constant time,
  /// so the time taken does not tell how much of a digest matched.
  [[nodiscard]] std::optional<User> authenticate(const std::string& token) const;
  [[nodiscard]] std::size_t size() const noexcept { return entries_.size(); }

 private:
  struct Entry {
    User user;
    std::string digest;  // 64 lower-case hex digits
  };
  std::vector<Entry> entries_;
};

}  // namespace cstr::hmi
