// Unit tests of the simulated F/T sensor + DAQ (SimSensorPort).
#include <gtest/gtest.h>

#include <cmath>

#include "wtp/sim/sensor.hpp"

using namespace wtp;

namespace {
SimSensorParams unit_params() {
  SimSensorParams p;  // C = I: gauge volts = S wrench
  return p;
}
}  // namespace

TEST(SimSensor, FormatIsBipolar16Bit) {
  SimSensorPort s;
  ASSERT_TRUE(s.configure(unit_params(), nullptr));
  const AdcFormat f = s.format();
  EXPECT_EQ(f.maxdata, 65535u);
  for (int i = 0; i < kFtChannels; ++i) {
    EXPECT_EQ(f.min_v[static_cast<size_t>(i)], -10.0);
    EXPECT_EQ(f.max_v[static_cast<size_t>(i)], 10.0);
  }
}

TEST(SimSensor, QuantisationOffsetAndClipping) {
  SimSensorParams p = unit_params();
  p.gauge_offset_v << 0, 0.5, 0, 0, 0, 0;
  SimSensorPort s;
  ASSERT_TRUE(s.configure(p, nullptr));
  SimSensorInputs in;
  in.f_h_world_n = Vec3(1.0, 0.0, 12.0);   // 12 V on Fz: beyond the rail
  in.tau_h_world_nm = Vec3(-11.0, 0.0, 0.0);  // -11 V on Tx
  s.advance(0.0, in);
  RawScan out[4];
  SensorStatus st;
  ASSERT_EQ(s.read_scans(out, 4, st), 1);
  EXPECT_EQ(st, SensorStatus::ok);
  EXPECT_EQ(out[0].counts[0], 36044u);  // round(11/20 * 65535) = round(36044.25)
  EXPECT_EQ(out[0].counts[1], 34406u);  // 0.5 V offset: round(34405.875)
  EXPECT_EQ(out[0].counts[2], 65535u);  // clipped high
  EXPECT_EQ(out[0].counts[3], 0u);      // clipped low
  EXPECT_EQ(out[0].counts[4], 32768u);  // 0 V: round(32767.5)
  EXPECT_EQ(out[0].counts[5], 32768u);
}

TEST(SimSensor, PhysicsThroughInverseCalibration) {
  SimSensorParams p;
  p.C = Mat6::Identity() * 20.0;  // 20 N (N m) per volt
  p.tool.mass_kg = 1.0;
  p.tool.com_S_m = Vec3(0.1, 0, 0);
  SimSensorPort s;
  ASSERT_TRUE(s.configure(p, nullptr));
  SimSensorInputs in;  // R_S = I, no operator: f_S = (0,0,-g), tau_S = (0, 0.1 g, 0)
  s.advance(0.0, in);
  const double g = 9.80665;
  EXPECT_NEAR(s.last_volts()[2], -g / 20.0, 1e-12);
  EXPECT_NEAR(s.last_volts()[4], 0.1 * g / 20.0, 1e-12);
  EXPECT_NEAR(s.last_volts()[0], 0.0, 1e-12);
}

TEST(SimSensor, QueueReadsOldestFirstAndOverflows) {
  SimSensorPort s;
  ASSERT_TRUE(s.configure(unit_params(), nullptr));
  SimSensorInputs in;
  for (int k = 0; k < 5; ++k) {
    in.f_h_world_n = Vec3(0.1 * k, 0, 0);
    s.advance(k * 1e-4, in);
  }
  RawScan out[8];
  SensorStatus st;
  ASSERT_EQ(s.read_scans(out, 3, st), 3);
  EXPECT_EQ(out[0].counts[0], 32768u);  // 0 V
  EXPECT_EQ(out[1].counts[0], 33095u);  // round(10.1/20*65535) = round(33095.175)
  ASSERT_EQ(s.read_scans(out, 8, st), 2);
  EXPECT_EQ(s.read_scans(out, 8, st), 0);
  EXPECT_EQ(st, SensorStatus::ok);
  for (int k = 0; k < SimSensorPort::kQueueScans + 3; ++k) s.advance(0.0, in);
  EXPECT_EQ(s.read_scans(out, 8, st), 0);
  EXPECT_EQ(st, SensorStatus::overflow);
  EXPECT_EQ(s.overflowed_scans(), 3u);
  EXPECT_EQ(s.read_scans(out, 8, st), 0);  // restarted empty
  EXPECT_EQ(st, SensorStatus::ok);
}

TEST(SimSensor, FaultInjection) {
  SimSensorPort s;
  ASSERT_TRUE(s.configure(unit_params(), nullptr));
  SimSensorInputs in;
  RawScan out[4];
  SensorStatus st;
  in.f_h_world_n = Vec3(1, 2, 3);
  s.advance(0.0, in);
  s.set_stuck(1, true);
  s.set_saturate(2, true);
  s.set_saturate(3, true, false);
  in.f_h_world_n = Vec3(-1, -2, -3);
  s.advance(1e-4, in);
  ASSERT_EQ(s.read_scans(out, 4, st), 2);
  EXPECT_EQ(out[1].counts[0], 29491u);          // -1 V: round(9/20*65535) = round(29490.75)
  EXPECT_EQ(out[1].counts[1], out[0].counts[1]);  // held: round(12/20*65535) = 39321
  EXPECT_EQ(out[1].counts[1], 39321u);
  EXPECT_EQ(out[1].counts[2], 65535u);
  EXPECT_EQ(out[1].counts[3], 0u);
  s.set_disconnect(true);  // read_error
  s.advance(2e-4, in);
  EXPECT_EQ(s.read_scans(out, 4, st), 0);
  EXPECT_EQ(st, SensorStatus::read_error);
  s.set_disconnect(true, false);  // silent: no scans
  s.advance(3e-4, in);
  EXPECT_EQ(s.read_scans(out, 4, st), 0);
  EXPECT_EQ(st, SensorStatus::ok);
  s.clear_faults();
  s.advance(4e-4, in);
  ASSERT_EQ(s.read_scans(out, 4, st), 1);
  EXPECT_EQ(out[0].counts[1], 26214u);  // -2 V: round(8/20*65535) = 26214
  EXPECT_EQ(out[0].counts[2], 22937u);  // -3 V: round(7/20*65535) = round(22937.25)
}

TEST(SimSensor, NoiseIsGaussianAndDeterministic) {
  SimSensorParams p = unit_params();
  p.noise_force_n = 0.5;
  p.noise_torque_nm = 0.02;
  p.seed = 42;
  SimSensorPort a, b, c;
  ASSERT_TRUE(a.configure(p, nullptr));
  ASSERT_TRUE(b.configure(p, nullptr));
  p.seed = 43;
  ASSERT_TRUE(c.configure(p, nullptr));
  SimSensorInputs in;
  const int N = 40000;
  double s0 = 0, ss0 = 0, s5 = 0, ss5 = 0;
  bool all_same = true, any_diff_seed = false;
  for (int k = 0; k < N; ++k) {
    a.advance(k * 1e-4, in);
    b.advance(k * 1e-4, in);
    c.advance(k * 1e-4, in);
    all_same = all_same && a.last_volts() == b.last_volts();
    any_diff_seed = any_diff_seed || a.last_volts() != c.last_volts();
    s0 += a.last_volts()[0];
    ss0 += a.last_volts()[0] * a.last_volts()[0];
    s5 += a.last_volts()[5];
    ss5 += a.last_volts()[5] * a.last_volts()[5];
    RawScan sink[4];
    SensorStatus st;
    a.read_scans(sink, 4, st);
    b.read_scans(sink, 4, st);
    c.read_scans(sink, 4, st);
  }
  EXPECT_TRUE(all_same);
  EXPECT_TRUE(any_diff_seed);
  // Sample std within 3 % of the set one; mean within 4 standard errors.
  EXPECT_NEAR(std::sqrt(ss0 / N - (s0 / N) * (s0 / N)), 0.5, 0.015);
  EXPECT_NEAR(std::sqrt(ss5 / N - (s5 / N) * (s5 / N)), 0.02, 0.0006);
  EXPECT_NEAR(s0 / N, 0.0, 4 * 0.5 / std::sqrt(double(N)));
}

TEST(SimSensor, RejectsSingularCalibration) {
  SimSensorParams p;
  p.C(3, 3) = 0.0;
  SimSensorPort s;
  std::string err;
  EXPECT_FALSE(s.configure(p, &err));
  EXPECT_NE(err.find("not invertible"), std::string::npos);
}

// A zero drift is in the gauges: it reaches the volts through C^-1, as a real
// drift does, and clear_faults removes it.
TEST(SimSensor, DriftGoesThroughTheInverseCalibration) {
  SimSensorParams p;
  p.C = Mat6::Identity() * 20.0;  // 20 N (N m) per volt
  p.C(0, 1) = 5.0;                // a cross term: Fx = 20 V1 + 5 V2
  SimSensorPort s;
  ASSERT_TRUE(s.configure(p, nullptr));
  SimSensorInputs in;
  s.advance(0.0, in);
  const Vec6 v0 = s.last_volts();
  Vec6 d;
  d << 3.0, 0, 0, 0, 0, 0.2;  // 3 N on Fx, 0.2 N m on Tz
  s.set_drift(d);
  s.advance(1e-4, in);
  const Vec6 dv = s.last_volts() - v0;
  // C dv = d: V2 = 0, V1 = 3 / 20, V6 = 0.2 / 20
  EXPECT_NEAR(dv[0], 0.15, 1e-12);
  EXPECT_NEAR(dv[1], 0.0, 1e-12);
  EXPECT_NEAR(dv[5], 0.01, 1e-12);
  s.clear_faults();
  s.advance(2e-4, in);
  EXPECT_NEAR((s.last_volts() - v0).norm(), 0.0, 1e-15);
}
