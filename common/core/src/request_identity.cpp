#include "cstr/request_identity.hpp"

#include <algorithm>
#include <cctype>

#include "cstr/identifiers.hpp"
#include "cstr/validation.hpp"

namespace cstr {

namespace {
constexpr std::size_t kMaxUserNameLength = 32;
constexpr const char* kUserNameRule = "1..32 characters of [A-Za-z0-9_.-]";

bool vouches(std::string_view tool) {
  return std::find(std::begin(kVouchingTools), std::end(kVouchingTools), tool) != std::end(kVouchingTools);
}
}  // namespace

bool validUserName(std::string_view name) {
  if (name.empty() || name.size() > kMaxUserNameLength) return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_' || c == '-' || c == '.';
  });
}

void requireUserName(std::string_view field, std::string_view name) {
  if (!validUserName(name))
    throw ParameterError(std::string(field) + " = '" + printable(name) + "' is invalid; allowed: " + kUserNameRule);
}

std::string_view toString(IdentityVerdict v) noexcept {
  switch (v) {
    case IdentityVerdict::Accepted: return "accepted";
    case IdentityVerdict::Unresolved: return "unresolved";
    case IdentityVerdict::Malformed: return "malformed";
    case IdentityVerdict::Forged: return "forged";
  }
  return "?";
}

std::string CheckedIdentity::text() const {
  if (!authenticated) return user + " via " + tool + " (unauthenticated)";
  return user + (user_vouched ? "" : " (claimed)") + " via " + tool + " (CN=" + certificate.value_or("") +
         ", authenticated)";
}

bool recordedAuthenticated(std::string_view identity_text) noexcept {
  constexpr std::string_view kMark = ", authenticated)";  // text()'s ending, and only its
  return identity_text.size() >= kMark.size() && identity_text.substr(identity_text.size() - kMark.size()) == kMark;
}

CheckedIdentity RequestIdentityCheck::check(const IdentityClaim& claim, const RequestWriter& writer) const {
  CheckedIdentity id;
  id.user = printable(claim.user, 32);
  id.tool = printable(claim.tool, 32);
  if (writer.certificate) id.certificate = printable(*writer.certificate, 64);
  // The tool is a participant name, so a certificate CN: the control plane's identifier rule.
  if (!validIdentifier(claim.tool)) {
    id.reason = "identity.tool = '" + id.tool + "' is invalid; allowed: " + kIdentifierRule;
    return id;
  }
  if (!validUserName(claim.user)) {
    id.reason = "identity.user = '" + id.user + "' is invalid; allowed: " + kUserNameRule;
    return id;
  }
  if (!writer.certificate) {
    if (secured_) {
      // Fast DDS delivers a secured participant's data only once it authenticated, and the
      // directory learns the CN then: this is the moment in between. The client repeats.
      id.verdict = IdentityVerdict::Unresolved;
      id.reason = "the certificate of writer " + writer.guid + " is not known yet";
      return id;
    }
    id.verdict = IdentityVerdict::Accepted;
    return id;
  }
  if (*writer.certificate != claim.tool) {
    id.verdict = IdentityVerdict::Forged;
    id.reason = "writer " + writer.guid + " (certificate CN=" + *id.certificate + ") claims the tool '" + id.tool +
                "' for user '" + id.user + "': its certificate does not name that tool";
    return id;
  }
  id.verdict = IdentityVerdict::Accepted;
  id.authenticated = true;
  id.user_vouched = vouches(claim.tool);
  return id;
}

}  // namespace cstr
