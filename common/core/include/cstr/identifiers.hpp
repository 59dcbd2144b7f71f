#pragma once
// The one validator of names and numbers that reach the control plane: loop and controller ids,
// event and alarm codes, and numbers typed by an operator. Every executable (the services,
// cstrctl, cstr-hmi) calls these, so a value one of them accepts the others accept too.
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <optional>
#include <string>
#include <string_view>

#include "cstr/number_text.hpp"
#include "cstr/validation.hpp"

namespace cstr {

inline constexpr std::size_t kMaxIdentifierLength = 32;
inline constexpr std::size_t kMaxCodeLength = 64;
inline constexpr std::size_t kMaxNumberTextLength = 256;

/// Hostile text made safe to echo in a message or a log line: printable ASCII, at most max chars.
inline std::string printable(std::string_view text, std::size_t max = 48) {
  std::string out;
  for (char c : text.substr(0, max)) out += std::isprint(static_cast<unsigned char>(c)) != 0 ? c : '?';
  if (text.size() > max) out += "...";
  return out;
}

/// The rules as a refusal states them ("...; allowed: <rule>"), beside the checks that apply them.
inline constexpr const char* kIdentifierRule = "1..32 characters of [A-Za-z0-9_-]";
inline constexpr const char* kCodeRule = "up to 64 characters of [A-Za-z0-9_.-]";

/// Loop ids, controller ids, tuning keys and choices: 1..32 characters of [A-Za-z0-9_-].
/// Why no '.': the processes that own an id (cstr-plant --loop, cstr-controller --id, the
/// certificates of scripts/make_certs.sh) have always refused it, so no deployed id has one and
/// a dotted id in a request could only name nothing. '.' stays the separator of event codes.
inline bool validIdentifier(std::string_view id) {
  if (id.empty() || id.size() > kMaxIdentifierLength) return false;
  for (char c : id)
    if (!(std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_' || c == '-')) return false;
  return true;
}

/// Event and alarm codes, or a prefix of one (alarm.active.dead, command.refused.): dotted
/// identifiers, 1..64 characters of [A-Za-z0-9_.-]. An alarm's numeric id passes too.
inline bool validCode(std::string_view code) {
  if (code.empty() || code.size() > kMaxCodeLength) return false;
  for (char c : code)
    if (!(std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_' || c == '-' || c == '.')) return false;
  return true;
}

/// Throws ParameterError "field = 'id' is invalid; allowed: ..." unless validIdentifier(id).
inline void requireIdentifier(std::string_view field, std::string_view id) {
  if (!validIdentifier(id))
    throw ParameterError(std::string(field) + " = '" + printable(id) +
                         "' is invalid; allowed: 1..32 characters of [A-Za-z0-9_-]");
}

/// The whole of `text` as a double (strtod syntax, including nan and inf); nullopt if it is empty,
/// starts with a space, is longer than 256 characters or has anything left over.
inline std::optional<double> parseNumber(std::string_view text) {
  if (text.empty() || text.size() > kMaxNumberTextLength) return std::nullopt;
  if (std::isspace(static_cast<unsigned char>(text.front())) != 0) return std::nullopt;
  const std::string s(text);  // strtod needs a terminated string
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size()) return std::nullopt;
  return v;  // an ERANGE overflow gives +-inf, which the finiteness check refuses
}

/// What a number typed by an operator may be: finite, in [lo, hi]; `unit` follows the value in
/// messages, `note` the range ("(and reachable, which the supervisor checks)").
struct NumberRule {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  std::string_view unit;
  std::string_view note;

  [[nodiscard]] std::string allowed() const {
    const auto g = [](double v) { return significant(v); };
    std::string r;
    if (std::isfinite(lo) && std::isfinite(hi)) r = "[" + g(lo) + ", " + g(hi) + "]";
    else if (std::isfinite(lo)) r = ">= " + g(lo);
    else if (std::isfinite(hi)) r = "<= " + g(hi);
    else r = "a finite number";
    if (!note.empty()) r += " " + std::string(note);
    return r;
  }
};

namespace detail {
inline double checkNumber(std::string_view field, double v, std::string_view shown, const NumberRule& rule) {
  const std::string name(field);
  if (!std::isfinite(v))
    throw ParameterError(name + " = '" + printable(shown) + "' is not a finite number; allowed: " + rule.allowed());
  if (!(v >= rule.lo && v <= rule.hi))
    throw ParameterError(name + " = " + printable(shown) + (rule.unit.empty() ? "" : " " + std::string(rule.unit)) +
                         " is out of range; allowed: " + rule.allowed());
  return v;
}
}  // namespace detail

/// The whole of `text` as a finite number within `rule`, or a ParameterError naming the field,
/// the value and the allowed range.
inline double parseFiniteNumber(std::string_view field, std::string_view text, const NumberRule& rule = {}) {
  const auto v = parseNumber(text);
  if (!v)
    throw ParameterError(std::string(field) + " = '" + printable(text) +
                         "' is not a number; allowed: " + rule.allowed());
  return detail::checkNumber(field, *v, text, rule);
}

/// A number that arrived typed (a wire field, a JSON number): finite and within `rule`, or the
/// same ParameterError as parseFiniteNumber's.
inline double requireNumber(std::string_view field, double v, const NumberRule& rule = {}) {
  char shown[32];
  std::snprintf(shown, sizeof shown, "%.17g", v);
  return detail::checkNumber(field, v, shown, rule);
}

}  // namespace cstr
