#pragma once
// Who asked: the person and the tool a request names (idl/Request.idl's Identity), checked
// against who wrote it. Under DDS Security the supervisor knows the CN of the certificate that
// the request's writer authenticated with (cstr::dds::WriterDirectory); a tool is then who its
// certificate says it is, as a controller is for the plant (PlantArbiter). A request whose tool
// is not its writer's CN is forged: refused, and alarmed naming the writer. Without security
// nothing can be checked, and every identity is recorded as unauthenticated.
//
// The person is the tool's word. cstr-hmi logs its users in (users file, tokens), so an
// authenticated cstr-hmi vouches for the user it names; any other tool's user (cstrctl --user,
// or the name of cstrctl's uid) is recorded as claimed under the tool's certificate.
//
// Pure: the supervisor's DDS adapter passes the claim and what discovery knows of the writer.
#include <optional>
#include <string>
#include <string_view>

namespace cstr {

/// The tools that authenticate their users themselves (participant names = certificate CNs).
inline constexpr std::string_view kVouchingTools[] = {"cstr-hmi"};

/// User names: 1..32 characters of [A-Za-z0-9_.-], as the HMI's users file and cstrctl --user
/// take them (a login name with '.' is common, unlike in the control plane's ids).
bool validUserName(std::string_view name);
/// Throws ParameterError "field = 'name' is invalid; allowed: ..." unless validUserName(name).
void requireUserName(std::string_view field, std::string_view name);

/// What a request says about who sent it.
struct IdentityClaim {
  std::string user;
  std::string tool;
};

/// What discovery knows about a request's writer.
struct RequestWriter {
  std::string guid;                        // as Fast DDS tools print it, for the alarm
  std::optional<std::string> certificate;  // the CN of its participant's certificate; empty without security
};

enum class IdentityVerdict {
  Accepted,    // authenticated (its tool is its certificate's CN), or security is off
  Unresolved,  // security on, and discovery has not reported the writer's certificate yet
  Malformed,   // user or tool is not a valid name: a bad request
  Forged,      // the tool is not the writer's certificate CN: refused and alarmed
};
std::string_view toString(IdentityVerdict v) noexcept;  // "accepted", "unresolved", "malformed", "forged"

/// The identity as it is recorded: in the supervisor's events, in the requested_by of what it
/// publishes (and so in the historian's audit), in the events the HMI shows.
struct CheckedIdentity {
  IdentityVerdict verdict = IdentityVerdict::Malformed;
  std::string user;                        // printable
  std::string tool;                        // printable
  std::optional<std::string> certificate;  // the writer's certificate CN (printable)
  bool authenticated = false;              // the tool is the CN of the certificate its writer authenticated with
  bool user_vouched = false;               // authenticated, and a tool that logs its users in
  std::string reason;                      // why not accepted: the field, its value, what is allowed

  /// "alice via cstr-hmi (CN=cstr-hmi, authenticated)", "bob (claimed) via cstrctl (CN=cstrctl,
  /// authenticated)", "alice via cstr-hmi (unauthenticated)".
  [[nodiscard]] std::string text() const;
};

/// Whether an identity as recorded (CheckedIdentity::text(), in requested_by and in the
/// supervisor's events) says it was authenticated. Text of any other form (a record from before
/// the typed identity, "unknown@host/cstrctl-PID") was not: the audit reads the record with this.
[[nodiscard]] bool recordedAuthenticated(std::string_view identity_text) noexcept;

class RequestIdentityCheck {
 public:
  /// `secured`: DDS Security is on, so every writer has a certificate and every claim is checked.
  explicit RequestIdentityCheck(bool secured) noexcept : secured_(secured) {}

  [[nodiscard]] CheckedIdentity check(const IdentityClaim& claim, const RequestWriter& writer) const;
  [[nodiscard]] bool secured() const noexcept { return secured_; }

 private:
  bool secured_;
};

}  // namespace cstr
