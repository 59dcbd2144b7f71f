// The simulator as a field backend: the same CVODE reactor, one period per read.
#include <gtest/gtest.h>

#include "cstr/simulated_field_io.hpp"

namespace cstr {
namespace {

TEST(SimulatedFieldIo, EachReadIntegratesOnePeriodWithTheInputLastWritten) {
  const VanDeVusseParams p;
  const ReactorState x0 = steadyState(p, p.d_s, p.caf_s);
  SimulatedFieldIo io(p, x0, 0.01);
  NonlinearReactorPlant reference(p, x0);
  const FieldReading first = io.read();  // sample 0: the initial state, nothing integrated
  EXPECT_TRUE(first.good());
  EXPECT_DOUBLE_EQ(first.x.cb, x0.cb);
  for (int k = 0; k < 50; ++k) {
    const double d = k < 25 ? 0.8 : 0.4;
    io.write({d, p.caf_s});
    reference.step(d, p.caf_s, 0.01);
    const FieldReading r = io.read();
    ASSERT_TRUE(r.good());
    EXPECT_NEAR(r.x.cb, reference.state().cb, 1e-12) << k;
    EXPECT_NEAR(r.x.ca, reference.state().ca, 1e-12) << k;
  }
  EXPECT_GT(std::abs(io.read().x.cb - x0.cb), 1e-3);  // the steps moved the reactor
  EXPECT_EQ(io.source(), "simulator");
  EXPECT_TRUE(io.takeEvents().empty());
}

TEST(SimulatedFieldIo, AnUnphysicalInputIsAnEventNotACrash) {
  const VanDeVusseParams p;
  const ReactorState x0 = steadyState(p, p.d_s, p.caf_s);
  SimulatedFieldIo io(p, x0, 0.01);
  io.read();
  io.write({-1.0, p.caf_s});  // the gate never lets this through; the backend survives it anyway
  const FieldReading r = io.read();
  EXPECT_DOUBLE_EQ(r.x.cb, x0.cb);  // continues from the last good state
  const auto events = io.takeEvents();
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].code, "plant.integration_failed");
  EXPECT_EQ(events[0].severity, FieldSeverity::Critical);
}

}  // namespace
}  // namespace cstr
