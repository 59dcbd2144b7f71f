// RequestIdentityCheck: a request's tool is its writer's certificate CN, or it is forged; without
// security every identity is recorded as unauthenticated.
#include "cstr/request_identity.hpp"

#include <gtest/gtest.h>

#include "cstr/validation.hpp"

namespace {
using cstr::IdentityVerdict;
using cstr::RequestIdentityCheck;
using cstr::RequestWriter;

const RequestWriter kHmiWriter{"01.0f.aa.bb.cc.dd.ee.ff.00.11.22.33|0.0.1.3", std::string("cstr-hmi")};
const RequestWriter kCtlWriter{"01.0f.aa.bb.cc.dd.ee.ff.00.11.22.44|0.0.1.3", std::string("cstrctl")};
const RequestWriter kUnsecuredWriter{"01.0f.aa.bb.cc.dd.ee.ff.00.11.22.55|0.0.1.3", std::nullopt};

TEST(RequestIdentity, TheHmiVouchesForItsLoggedInUserWhenItsCertificateNamesIt) {
  const auto id = RequestIdentityCheck(true).check({"alice", "cstr-hmi"}, kHmiWriter);
  EXPECT_EQ(id.verdict, IdentityVerdict::Accepted);
  EXPECT_TRUE(id.authenticated);
  EXPECT_TRUE(id.user_vouched);
  EXPECT_EQ(id.text(), "alice via cstr-hmi (CN=cstr-hmi, authenticated)");
}

TEST(RequestIdentity, CstrctlsUserIsAClaimUnderItsAuthenticatedCertificate) {
  const auto id = RequestIdentityCheck(true).check({"bob.smith", "cstrctl"}, kCtlWriter);
  EXPECT_EQ(id.verdict, IdentityVerdict::Accepted);
  EXPECT_TRUE(id.authenticated);
  EXPECT_FALSE(id.user_vouched);
  EXPECT_EQ(id.text(), "bob.smith (claimed) via cstrctl (CN=cstrctl, authenticated)");
}

TEST(RequestIdentity, AToolThatIsNotTheWritersCertificateIsForgedAndTheReasonNamesGuidAndCn) {
  // cstrctl's certificate speaking as the HMI, so that its user would be vouched for.
  const auto id = RequestIdentityCheck(true).check({"alice", "cstr-hmi"}, kCtlWriter);
  EXPECT_EQ(id.verdict, IdentityVerdict::Forged);
  EXPECT_FALSE(id.authenticated);
  EXPECT_FALSE(id.user_vouched);
  EXPECT_NE(id.reason.find(kCtlWriter.guid), std::string::npos) << id.reason;
  EXPECT_NE(id.reason.find("certificate CN=cstrctl"), std::string::npos) << id.reason;
  EXPECT_NE(id.reason.find("'cstr-hmi'"), std::string::npos) << id.reason;
  // Any other tool name is forged as well: the CN decides, not a list of known tools.
  EXPECT_EQ(RequestIdentityCheck(true).check({"bob", "my-script"}, kCtlWriter).verdict, IdentityVerdict::Forged);
}

TEST(RequestIdentity, UnsecuredEveryIdentityIsAcceptedAndMarkedUnauthenticated) {
  const RequestIdentityCheck unsecured(false);
  for (const char* tool : {"cstr-hmi", "cstrctl", "anything"}) {
    const auto id = unsecured.check({"alice", tool}, kUnsecuredWriter);
    EXPECT_EQ(id.verdict, IdentityVerdict::Accepted) << tool;
    EXPECT_FALSE(id.authenticated) << tool;
    EXPECT_FALSE(id.user_vouched) << tool;  // an unauthenticated HMI cannot vouch for anyone
    EXPECT_EQ(id.text(), "alice via " + std::string(tool) + " (unauthenticated)");
  }
}

TEST(RequestIdentity, SecuredAWriterWhoseCertificateIsNotKnownYetIsNotAnsweredRatherThanTrusted) {
  const auto id = RequestIdentityCheck(true).check({"alice", "cstr-hmi"}, kUnsecuredWriter);
  EXPECT_EQ(id.verdict, IdentityVerdict::Unresolved);
  EXPECT_FALSE(id.authenticated);
  EXPECT_NE(id.reason.find(kUnsecuredWriter.guid), std::string::npos) << id.reason;
}

TEST(RequestIdentity, AMalformedUserOrToolIsABadRequestNamingTheFieldTheValueAndTheRule) {
  const RequestIdentityCheck c(true);
  auto id = c.check({"", "cstrctl"}, kCtlWriter);
  EXPECT_EQ(id.verdict, IdentityVerdict::Malformed);
  EXPECT_EQ(id.reason, "identity.user = '' is invalid; allowed: 1..32 characters of [A-Za-z0-9_.-]");
  id = c.check({"alice", ""}, kCtlWriter);
  EXPECT_EQ(id.verdict, IdentityVerdict::Malformed);
  EXPECT_EQ(id.reason, "identity.tool = '' is invalid; allowed: 1..32 characters of [A-Za-z0-9_-]");
  id = c.check({"ali\nce", "cstrctl"}, kCtlWriter);
  EXPECT_EQ(id.verdict, IdentityVerdict::Malformed);
  EXPECT_EQ(id.user, "ali?ce");  // hostile text is made printable before it reaches a record
  EXPECT_EQ(c.check({std::string(33, 'a'), "cstrctl"}, kCtlWriter).verdict, IdentityVerdict::Malformed);
  EXPECT_EQ(c.check({"alice", "cstr.hmi"}, kCtlWriter).verdict, IdentityVerdict::Malformed);
}

TEST(RequestIdentity, UserNamesFollowTheHmisUsersFileRule) {
  EXPECT_TRUE(cstr::validUserName("alice"));
  EXPECT_TRUE(cstr::validUserName("j.doe-2_x"));
  EXPECT_FALSE(cstr::validUserName(""));
  EXPECT_FALSE(cstr::validUserName("a b"));
  EXPECT_FALSE(cstr::validUserName("root@host"));
  EXPECT_NO_THROW(cstr::requireUserName("--user", "alice"));
  try {
    cstr::requireUserName("--user", "a b");
    FAIL() << "no throw";
  } catch (const cstr::ParameterError& e) {
    EXPECT_STREQ(e.what(), "--user = 'a b' is invalid; allowed: 1..32 characters of [A-Za-z0-9_.-]");
  }
}

}  // namespace

// The audit reads the recorded text back: what text() wrote as authenticated, and nothing else.
TEST(RequestIdentity, TheRecordedTextSaysAuthenticatedOnlyWhenTextMadeItSo) {
  const auto secured = RequestIdentityCheck(true).check({"bob", "cstrctl"}, kCtlWriter);
  const auto unsecured = RequestIdentityCheck(false).check({"bob", "cstrctl"}, kUnsecuredWriter);
  EXPECT_TRUE(cstr::recordedAuthenticated(secured.text()));
  EXPECT_FALSE(cstr::recordedAuthenticated(unsecured.text()));
  EXPECT_FALSE(cstr::recordedAuthenticated("unknown@vm/cstrctl-15486"));
  EXPECT_FALSE(cstr::recordedAuthenticated(""));
}
