#include "users.hpp"

#include <openssl/evp.h>
#include <openssl/rand.h>

#include <cctype>
#include <fstream>
#include <sstream>

#include "cstr/validation.hpp"

namespace cstr::hmi {

std::string sha256Hex(const std::string& text) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  if (EVP_Digest(text.data(), text.size(), digest, &length, EVP_sha256(), nullptr) != 1)
    throw std::runtime_error("SHA-256 failed (OpenSSL)");
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < length; ++i) {
    out += hex[digest[i] >> 4];
    out += hex[digest[i] & 0xf];
  }
  return out;
}

const char* roleName(Role role) {
  switch (role) {
    case Role::Viewer: return "viewer";
    case Role::Operator: return "operator";
    case Role::Engineer: return "engineer";
  }
  return "viewer";
}

std::string newToken() {
  unsigned char bytes[24];
  if (RAND_bytes(bytes, sizeof bytes) != 1) throw std::runtime_error("no random bytes (OpenSSL RAND_bytes)");
  static const char* alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
  std::string out;
  for (std::size_t i = 0; i < sizeof bytes; i += 3) {  // 3 bytes -> 4 characters, no padding
    const unsigned v = (bytes[i] << 16U) | (bytes[i + 1] << 8U) | bytes[i + 2];
    for (int k = 3; k >= 0; --k) out += alphabet[(v >> (6U * static_cast<unsigned>(k))) & 63U];
  }
  return out;
}

namespace {
bool isName(const std::string& s) {
  if (s.empty() || s.size() > 32) return false;
  for (const char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '-' || c == '_' || c == '.')) return false;
  return true;
}
bool isDigest(const std::string& s) {
  if (s.size() != 64) return false;
  for (const char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}
}  // namespace

UserTable UserTable::parse(const std::string& text, const std::string& source) {
  UserTable table;
  std::istringstream in(text);
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    std::istringstream words(line);
    std::string name, role, digest, extra;
    if (!(words >> name) || name[0] == '#') continue;
    const std::string where = source + " line " + std::to_string(number);
    words >> role >> digest;
    if (words >> extra)
      throw ParameterError(where + ": '" + extra + "' after the digest; allowed: name role sha256-of-token");
    if (!isName(name))
      throw ParameterError(where + ": name = '" + name + "' is invalid; allowed: 1..32 letters, digits, '-', '_', '.'");
    Role r;
    if (role == "viewer") {
      r = Role::Viewer;
    } else if (role == "operator") {
      r = Role::Operator;
    } else if (role == "engineer") {
      r = Role::Engineer;
    } else {
      throw ParameterError(where + ": role = '" + role + "' is unknown; allowed: viewer, operator, engineer");
    }
    for (auto& c : digest) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (!isDigest(digest))
      throw ParameterError(where + ": sha256 = '" + digest.substr(0, 80) +
                           "' is not a SHA-256 digest; allowed: 64 hex digits (sha256sum of the token)");
    for (const auto& e : table.entries_) {
      if (e.user.name == name) throw ParameterError(where + ": name '" + name + "' is listed twice");
      if (e.digest == digest)
        throw ParameterError(where + ": the token of '" + name + "' is also " + e.user.name + "'s");
    }
    table.entries_.push_back({{name, r}, digest});
  }
  return table;
}

UserTable UserTable::load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ParameterError("--users = '" + path + "' cannot be read");
  std::ostringstream text;
  text << in.rdbuf();
  return parse(text.str(), path);
}

std::optional<User> UserTable::authenticate(const std::string& token) const {
  if (token.size() < kMinTokenLength) return std::nullopt;
  const std::string digest = sha256Hex(token);
  std::optional<User> found;
  for (const auto& e : entries_) {
    unsigned char diff = 0;
    for (std::size_t i = 0; i < digest.size(); ++i) diff |= static_cast<unsigned char>(digest[i] ^ e.digest[i]);
    if (diff == 0) found = e.user;
  }
  return found;
}

}  // namespace cstr::hmi
