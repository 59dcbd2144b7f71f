// services/common telemetry: the --metrics address grammar, the enumeration gauge, one series
// per name and labels, and no watchdog without systemd.
#include <gtest/gtest.h>
#include <prometheus/text_serializer.h>

#include <sstream>

#include "cstr/tooling/telemetry.hpp"
#include "cstr/validation.hpp"

namespace {

using cstr::tooling::metricsListenAddress;

std::string scrape(cstr::tooling::Telemetry& t) {
  std::ostringstream out;
  prometheus::TextSerializer().Serialize(out, t.registry().Collect());
  return out.str();
}

TEST(MetricsAddress, HostDefaultsToLoopback) {
  EXPECT_EQ(metricsListenAddress("9464"), "127.0.0.1:9464");
  EXPECT_EQ(metricsListenAddress(":9464"), "127.0.0.1:9464");
  EXPECT_EQ(metricsListenAddress("0.0.0.0:1"), "0.0.0.0:1");
  EXPECT_EQ(metricsListenAddress("192.168.1.20:65535"), "192.168.1.20:65535");
}

TEST(MetricsAddress, BadValuesNameTheFieldValueAndForms) {
  for (const char* bad : {"", "0", "65536", "x", "host:80", "1.2.3:80", "[::1]:80", "::1:80", "127.0.0.1:", "-5"}) {
    try {
      metricsListenAddress(bad);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const cstr::ParameterError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("metrics = '" + std::string(bad) + "' is invalid"), std::string::npos) << what;
      EXPECT_NE(what.find("allowed: PORT, :PORT or IPV4:PORT"), std::string::npos) << what;
    }
  }
}

TEST(StateGauge, OneStateAtATime) {
  cstr::tooling::Telemetry t({}, "test");
  auto& family = t.gaugeFamily("cstr_test_mode", "test");
  cstr::tooling::StateGauge g(family, {{"loop", "R1"}}, {"normal", "failsafe", "starting"}, "mode", 2);
  EXPECT_NE(scrape(t).find("cstr_test_mode{loop=\"R1\",mode=\"starting\"} 1"), std::string::npos);
  g.set(1);
  const std::string s = scrape(t);
  EXPECT_NE(s.find("cstr_test_mode{loop=\"R1\",mode=\"failsafe\"} 1"), std::string::npos) << s;
  EXPECT_NE(s.find("cstr_test_mode{loop=\"R1\",mode=\"starting\"} 0"), std::string::npos) << s;
  EXPECT_NE(s.find("cstr_test_mode{loop=\"R1\",mode=\"normal\"} 0"), std::string::npos) << s;
}

TEST(Telemetry, SameSeriesTwiceIsOneSeries) {
  cstr::tooling::Telemetry t({}, "test");
  auto& a = t.counter("cstr_test_samples_total", "test", {{"loop", "R1"}});
  auto& b = t.counter("cstr_test_samples_total", "test", {{"loop", "R1"}});
  a.Increment();
  b.Increment(2);
  EXPECT_EQ(&a, &b);
  EXPECT_DOUBLE_EQ(a.Value(), 3.0);
}

TEST(Telemetry, NoWatchdogWithoutNotifySocket) {
  unsetenv("NOTIFY_SOCKET");
  setenv("WATCHDOG_USEC", "1000000", 1);
  cstr::tooling::Telemetry t({}, "test");
  EXPECT_EQ(t.watchdogInterval().count(), 0);
  EXPECT_FALSE(t.metricsOn());
  t.alive();  // nothing to tell: must not fail
  unsetenv("WATCHDOG_USEC");
}

}  // namespace
