// Unit tests of the sensing slots: adc_sample, ft_filter, wrench, deadband,
// bias, health. Expected values are closed-form / hand-computed.
#include <gtest/gtest.h>

#include "../support/ati_cal.hpp"

#include <cmath>
#include <limits>

#include "wtp/sense/sense.hpp"

using namespace wtp;
using namespace wtp::sense;

namespace {
AdcFormat bipolar10() {
  AdcFormat f;
  f.maxdata = 65535;
  for (int i = 0; i < kFtChannels; ++i) {
    f.min_v[static_cast<size_t>(i)] = -10.0;
    f.max_v[static_cast<size_t>(i)] = 10.0;
  }
  return f;
}
RawScan scan_all(uint32_t c) {
  RawScan s;
  s.counts.fill(c);
  return s;
}
Mat3 Rx(double a) { return Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix(); }
Mat3 Rz(double a) { return Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix(); }
const double g = 9.80665;
}  // namespace

// ------------------------------------------------------------------ adc_sample

TEST(AdcSample, LinearConversionLikeComediToPhys) {
  AdcFormat f = bipolar10();
  f.min_v[5] = 0.0;  // a unipolar 0..5 V channel
  f.max_v[5] = 5.0;
  RawScan s;
  s.counts = {32768, 49151, 16384, 1000, 40000, 13107};
  AdcSample out;
  adc_sample(s, f, 9.9, out);
  EXPECT_NEAR(out.volts[0], 10.0 / 65535.0, 1e-13);        // -10 + 20*32768/65535
  EXPECT_NEAR(out.volts[1], 5.0 - 5.0 / 65535.0, 1e-12);   // 327670/65535
  EXPECT_NEAR(out.volts[2], -5.0 + 5.0 / 65535.0, 1e-12);  // -327670/65535
  EXPECT_NEAR(out.volts[3], -10.0 + 20000.0 / 65535.0, 1e-12);
  EXPECT_NEAR(out.volts[4], -10.0 + 800000.0 / 65535.0, 1e-12);
  EXPECT_NEAR(out.volts[5], 1.0, 1e-12);  // 5 * 13107 / 65535 = 1
  EXPECT_EQ(out.rail_mask, 0);
}

TEST(AdcSample, RailFlags) {
  const AdcFormat f = bipolar10();
  RawScan s;
  // 0 and maxdata are rails; 65534 is 9.99969 V >= 9.9; 3 is -9.99908 V;
  // 64000 is 9.5317 V (fine); 70000 is above maxdata (clipped, railed).
  s.counts = {0, 65535, 65534, 3, 64000, 70000};
  AdcSample out;
  adc_sample(s, f, 9.9, out);
  EXPECT_EQ(out.rail_mask, 0x01 | 0x02 | 0x04 | 0x08 | 0x20);
  EXPECT_DOUBLE_EQ(out.volts[0], -10.0);
  EXPECT_DOUBLE_EQ(out.volts[1], 10.0);
  EXPECT_DOUBLE_EQ(out.volts[5], 10.0);
  // Lower threshold: 64000 (9.5317 V) now counts as saturated.
  adc_sample(s, f, 9.5, out);
  EXPECT_EQ(out.rail_mask, 0x3F);
}

// The rail rule in counts: v = -10 + 20 c / 65535, |v| < 9.9 V for
// c > 0.005 * 65535 = 327.675 and c < 0.995 * 65535 = 65207.325.
TEST(AdcSample, RailBandsAreTheRailRuleInCounts) {
  AdcFormat f = bipolar10();
  f.min_v[5] = 0.0;  // 0..5 V: |v| < 9.9 everywhere, only the end codes rail
  f.max_v[5] = 5.0;
  const RailBands b = rail_bands(f, 9.9);
  ASSERT_TRUE(b.valid);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(b.lo[size_t(i)], 328u) << i;
    EXPECT_EQ(b.hi[size_t(i)], 65207u) << i;
  }
  EXPECT_EQ(b.lo[5], 1u);
  EXPECT_EQ(b.hi[5], 65534u);
  // A slot judged in counts flags exactly what the conversion flags.
  AdcParams with, without;
  with.bands = b;
  AdcState sw, so;
  for (uint32_t c : {0u, 1u, 327u, 328u, 32768u, 65207u, 65208u, 65534u, 65535u, 70000u}) {
    RawScan sc = scan_all(c);
    adc_slot_step(&sc, 1, SensorStatus::ok, f, with, sw);
    adc_slot_step(&sc, 1, SensorStatus::ok, f, without, so);
    EXPECT_EQ(sw.last.rail_mask, so.last.rail_mask) << c;
  }
  // A format whose volts are not finite: every count railed, as the conversion says.
  f.min_v[0] = std::numeric_limits<double>::quiet_NaN();
  const RailBands n = rail_bands(f, 9.9);
  ASSERT_TRUE(n.valid);
  EXPECT_GT(n.lo[0], n.hi[0]);
  // Too many counts to tabulate at init: not built (each scan converted).
  f.maxdata = (1u << 24) - 1;
  EXPECT_FALSE(rail_bands(f, 9.9).valid);
}

TEST(AdcSlot, EmptyReadsHoldAndCount) {
  const AdcFormat f = bipolar10();
  AdcParams p;
  AdcState s;
  RawScan sc = scan_all(49151);
  adc_slot_step(&sc, 1, SensorStatus::ok, f, p, s);
  EXPECT_EQ(s.empty_run, 0);
  for (int k = 0; k < 7; ++k) adc_slot_step(nullptr, 0, SensorStatus::ok, f, p, s);
  EXPECT_EQ(s.empty_run, 7);
  EXPECT_NEAR(s.last.volts[3], 5.0 - 5.0 / 65535.0, 1e-12);  // held
  AdcFrameFlags fr = adc_take_frame(s);
  EXPECT_EQ(fr.scans, 1u);
  EXPECT_EQ(fr.empty_slots, 7u);
  EXPECT_EQ(fr.empty_run, 7);
  // The frame counters restart, the run continues.
  adc_slot_step(nullptr, 0, SensorStatus::ok, f, p, s);
  fr = adc_take_frame(s);
  EXPECT_EQ(fr.scans, 0u);
  EXPECT_EQ(fr.empty_slots, 1u);
  EXPECT_EQ(fr.empty_run, 8);
  EXPECT_EQ(s.total_empty_slots, 8u);
}

TEST(AdcSlot, SeveralScansAllConsumedInOrder) {
  const AdcFormat f = bipolar10();
  AdcParams p;
  AdcState s;
  FtFilterState filt;
  RawScan sc[3] = {scan_all(100), scan_all(200), scan_all(0)};
  sc[2].counts = {600, 600, 600, 600, 600, 600};
  sense_fast_step(sc, 3, SensorStatus::ok, f, p, s, filt);
  EXPECT_EQ(s.total_scans, 3u);
  EXPECT_EQ(s.total_extra_scans, 2u);
  EXPECT_EQ(s.last_scan.counts[0], 600u);  // the newest is the held value
  EXPECT_EQ(filt.ch[0].sum(), 900);
  EXPECT_EQ(filt.ch[0].fill(), 3);
  EXPECT_NEAR(filt.volts[0], -10.0 + 20.0 * 300.0 / 65535.0, 1e-12);
  // Read errors: scans ignored, counted.
  sense_fast_step(sc, 3, SensorStatus::read_error, f, p, s, filt);
  EXPECT_EQ(s.total_scans, 3u);
  EXPECT_EQ(s.total_read_errors, 1u);
  EXPECT_EQ(filt.ch[0].fill(), 3);
}

// ------------------------------------------------------------------- ft_filter

TEST(FtFilter, TenTapMean) {
  MovingAverage10 m;
  EXPECT_EQ(m.fill(), 0);
  EXPECT_EQ(m.mean(), 0.0);
  m.push(1);
  m.push(2);
  m.push(3);
  EXPECT_DOUBLE_EQ(m.mean(), 2.0);  // partial window: mean of what there is
  for (uint32_t x = 4; x <= 10; ++x) m.push(x);
  EXPECT_EQ(m.fill(), 10);
  EXPECT_EQ(m.sum(), 55);
  EXPECT_DOUBLE_EQ(m.mean(), 5.5);
  m.push(11);  // 2..11
  EXPECT_EQ(m.sum(), 65);
  EXPECT_DOUBLE_EQ(m.mean(), 6.5);
  for (int k = 0; k < 10; ++k) m.push(65535);
  EXPECT_EQ(m.sum(), 655350);
}

TEST(FtFilter, SlotConvertsMeanCountsToVolts) {
  const AdcFormat f = bipolar10();
  FtFilterState s;
  for (uint32_t k = 0; k < 10; ++k) {
    RawScan sc;
    for (int i = 0; i < kFtChannels; ++i) sc.counts[static_cast<size_t>(i)] = 30000 + 1000 * i + k;
    ft_filter_step(&sc, 1, f, s);
    EXPECT_EQ(s.valid, k == 9);
  }
  for (int i = 0; i < kFtChannels; ++i)  // mean count 30000 + 1000 i + 4.5
    EXPECT_NEAR(s.volts[i], -10.0 + 20.0 * (30004.5 + 1000.0 * i) / 65535.0, 1e-12);
  // An empty slot holds the output.
  const Vec6 held = s.volts;
  ft_filter_step(nullptr, 0, f, s);
  EXPECT_EQ(s.volts, held);
}

TEST(FtFilter, ExactOver1e8Samples) {
  // Integer running sum: after 10^8 samples the sum equals the direct sum of
  // the last 10 exactly (a floating running sum would have drifted).
  MovingAverage10 m;
  uint32_t last[10] = {};
  uint64_t x = 0x2545F4914F6CDD1Dull;
  const int64_t N = 100000000;
  for (int64_t k = 0; k < N; ++k) {
    x = x * 6364136223846793005ull + 1442695040888963407ull;  // LCG
    const uint32_t c = static_cast<uint32_t>(x >> 48);         // 0..65535
    m.push(c);
    last[k % 10] = c;
  }
  int64_t direct = 0;
  for (uint32_t c : last) direct += c;
  EXPECT_EQ(m.sum(), direct);
  EXPECT_EQ(m.fill(), 10);
  EXPECT_DOUBLE_EQ(m.mean(), static_cast<double>(direct) / 10.0);
}

// ---------------------------------------------------------------------- wrench

TEST(Wrench, CalibrationAndBias) {
  WrenchParams p;
  p.C.setZero();
  p.C.diagonal() << 10, 10, 20, 0.5, 0.5, 0.25;
  p.C(0, 1) = 1.0;
  WrenchInputs in;
  in.volts << 0.1, 0.2, -0.3, 1.0, -2.0, 4.0;
  in.bias_v << 0.1, 0, 0, 0, 0, 0;
  WrenchOutputs out;
  wrench_step(in, p, out);
  // V - b = (0, .2, -.3, 1, -2, 4): F = (0 + 0.2, 2, -6), T = (0.5, -1, 1).
  EXPECT_NEAR(out.wrench_S[0], 0.2, 1e-12);
  EXPECT_NEAR(out.wrench_S[1], 2.0, 1e-12);
  EXPECT_NEAR(out.wrench_S[2], -6.0, 1e-12);
  EXPECT_NEAR(out.wrench_S[3], 0.5, 1e-12);
  EXPECT_NEAR(out.wrench_S[4], -1.0, 1e-12);
  EXPECT_NEAR(out.wrench_S[5], 1.0, 1e-12);
  // No tool, R_S = I, P at S: the operator wrench is the sensor wrench.
  EXPECT_TRUE(out.f_h_n.isApprox(Vec3(0.2, 2, -6), 1e-12));
  EXPECT_TRUE(out.tau_h_nm.isApprox(Vec3(0.5, -1, 1), 1e-12));
  EXPECT_TRUE(out.finite);
}

TEST(Wrench, ForwardModelHandValuesSensorDown) {
  // R_S = Rx(pi) (sensor z down), 2 kg tool at c = (0.1, 0, 0.05), P at (0,0,0.1).
  ToolParams t;
  t.mass_kg = 2.0;
  t.com_S_m = Vec3(0.1, 0, 0.05);
  t.r_SP_S_m = Vec3(0, 0, 0.1);
  const Vec6 w = sensor_wrench_model(Vec3(10, 0, 0), Vec3::Zero(), Rx(kPi), t);
  const double W = 2.0 * g;
  // f_S = (10, 0, W); tau_S = (0,0,.1)x(10,0,0) + (.1,0,.05)x(0,0,W) = (0, 1 - 0.1 W, 0)
  EXPECT_NEAR(w[0], 10.0, 1e-12);
  EXPECT_NEAR(w[1], 0.0, 1e-12);
  EXPECT_NEAR(w[2], W, 1e-12);
  EXPECT_NEAR(w[3], 0.0, 1e-12);
  EXPECT_NEAR(w[4], 1.0 - 0.1 * W, 1e-12);
  EXPECT_NEAR(w[5], 0.0, 1e-12);
}

TEST(Wrench, ForwardModelHandValuesYawed) {
  // R_S = Rz(pi/2): world x -> S -y, world y -> S x. 1 kg at c = (0.02,0,0).
  ToolParams t;
  t.mass_kg = 1.0;
  t.com_S_m = Vec3(0.02, 0, 0);
  t.r_SP_S_m = Vec3(0, 0, 0.1);
  const Vec6 w = sensor_wrench_model(Vec3(0, 5, 0), Vec3(0, 0, 2), Rz(kPi / 2), t);
  // f_S = (5, 0, -g); tau_S = (0, 0.5, 0) + (0, 0, 2) + (0, 0.02 g, 0)
  EXPECT_NEAR(w[0], 5.0, 1e-12);
  EXPECT_NEAR(w[1], 0.0, 1e-12);
  EXPECT_NEAR(w[2], -g, 1e-12);
  EXPECT_NEAR(w[3], 0.0, 1e-12);
  EXPECT_NEAR(w[4], 0.5 + 0.02 * g, 1e-12);
  EXPECT_NEAR(w[5], 2.0, 1e-12);
}

TEST(Wrench, InvertsTheModelAtKnownPoses) {
  WrenchParams p;  // C = I: volts are the S wrench
  p.tool.mass_kg = 2.0;
  p.tool.com_S_m = Vec3(0.1, 0, 0.05);
  p.tool.r_SP_S_m = Vec3(0, 0, 0.1);
  const double W = 2.0 * g;
  WrenchInputs in;
  in.R_S = Rx(kPi);
  in.volts << 10, 0, W, 0, 1.0 - 0.1 * W, 0;  // the hand values of the test above
  WrenchOutputs out;
  wrench_step(in, p, out);
  EXPECT_NEAR((out.f_h_n - Vec3(10, 0, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(out.tau_h_nm.norm(), 0.0, 1e-12);
  // P frame = S frame rotated by S_R_P = I: f in P = R_S^T f = (10, 0, 0).
  EXPECT_NEAR((out.f_h_P_n - Vec3(10, 0, 0)).norm(), 0.0, 1e-12);

  WrenchParams p2;
  p2.tool.mass_kg = 1.0;
  p2.tool.com_S_m = Vec3(0.02, 0, 0);
  p2.tool.r_SP_S_m = Vec3(0, 0, 0.1);
  p2.tool.R_SP = Rz(kPi / 2);
  in.R_S = Rz(kPi / 2);
  in.volts << 5, 0, -g, 0, 0.5 + 0.02 * g, 2;
  wrench_step(in, p2, out);
  EXPECT_NEAR((out.f_h_n - Vec3(0, 5, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((out.tau_h_nm - Vec3(0, 0, 2)).norm(), 0.0, 1e-12);
  // R_P = Rz(pi): world (0,5,0) -> P (0,-5,0); (0,0,2) -> (0,0,2).
  EXPECT_NEAR((out.f_h_P_n - Vec3(0, -5, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((out.tau_h_P_nm - Vec3(0, 0, 2)).norm(), 0.0, 1e-12);
}

TEST(Wrench, NonFiniteInputGivesZeroAndFlag) {
  WrenchParams p;
  WrenchInputs in;
  in.volts[2] = std::numeric_limits<double>::quiet_NaN();
  WrenchOutputs out;
  out.f_h_n = Vec3(1, 2, 3);
  wrench_step(in, p, out);
  EXPECT_FALSE(out.finite);
  EXPECT_EQ(out.f_h_n, Vec3::Zero());
  EXPECT_EQ(out.tau_h_nm, Vec3::Zero());
}

// -------------------------------------------------------------------- deadband

TEST(Deadband, ScalarShape) {
  EXPECT_EQ(smooth_deadband(0.0, 2.0), 0.0);
  EXPECT_EQ(smooth_deadband(3.7, 0.0), 3.7);  // off
  EXPECT_EQ(smooth_deadband(-3.7, 0.0), -3.7);
  EXPECT_NEAR(smooth_deadband(2.0, 2.0), 2.0 * (1.0 - std::tanh(1.0)), 1e-15);
  EXPECT_NEAR(smooth_deadband(2.0, 2.0), 2.0 * 0.2384058440442351, 1e-14);
  EXPECT_NEAR(smooth_deadband(40.0, 2.0), 38.0, 1e-12);   // x - d for x >> d
  EXPECT_NEAR(smooth_deadband(-40.0, 2.0), -38.0, 1e-12); // odd
  // g'(0) = 0: g(x) ~ x^3 / (3 d^2).
  EXPECT_NEAR(smooth_deadband(1e-4, 1.0), 1e-12 / 3.0, 1e-20);
  // Series / closed form continuity at y = 1e-3.
  const double a = smooth_deadband(0.999999e-3, 1.0), b = smooth_deadband(1.000001e-3, 1.0);
  EXPECT_NEAR(a, 1e-9 / 3.0, 1e-14);
  EXPECT_NEAR(b, 1e-9 / 3.0, 1e-14);
  // Monotonic non-decreasing.
  double prev = 0.0;
  for (int k = 1; k < 4000; ++k) {
    const double v = smooth_deadband(k * 1e-3, 0.5);
    EXPECT_GE(v, prev);
    prev = v;
  }
}

TEST(Deadband, VectorIsIsotropic) {
  const Vec3 out = smooth_deadband(Vec3(3, 4, 0), 1.0);
  const double gmag = 5.0 - std::tanh(5.0);  // 4.000090795737405
  EXPECT_NEAR(out.norm(), gmag, 1e-12);
  EXPECT_NEAR(out.x(), 3.0 * gmag / 5.0, 1e-12);
  EXPECT_NEAR(out.y(), 4.0 * gmag / 5.0, 1e-12);
  EXPECT_EQ(smooth_deadband(Vec3::Zero(), 1.0), Vec3::Zero());
  EXPECT_EQ(smooth_deadband(Vec3(1, 2, 3), 0.0), Vec3(1, 2, 3));
}

TEST(Deadband, AppliedInWrenchStep) {
  WrenchParams p;
  p.deadband_force_n = 1.0;
  p.deadband_torque_nm = 0.1;
  WrenchInputs in;
  in.volts << 3, 4, 0, 0, 0, 0.05;
  WrenchOutputs out;
  wrench_step(in, p, out);
  EXPECT_NEAR(out.f_h_n.norm(), 5.0 - std::tanh(5.0), 1e-12);
  EXPECT_NEAR(out.f_h_raw_n.norm(), 5.0, 1e-12);
  EXPECT_NEAR(out.tau_h_nm.z(), 0.05 - 0.1 * std::tanh(0.5), 1e-12);
}

// ------------------------------------------------------------------------ bias

namespace {
// The real FT8578 UserAxis matrix, read from tests/data/FT8578-SI-130-10.cal.
Mat6 ati_C() { return testsupport::ati_user_axis(); }
}  // namespace

TEST(Bias, WindowAverageMinusToolWeight) {
  Mat6 C = Mat6::Identity();
  BiasEstimator b;
  ToolParams t;
  t.mass_kg = 1.0;
  t.com_S_m = Vec3(0.1, 0, 0);
  EXPECT_FALSE(b.valid());
  b.start(3);
  EXPECT_TRUE(b.running());
  EXPECT_EQ(b.remaining(), 3);
  Vec6 v1, v2, v3;
  v1 << 1, 2, 3, 4, 5, 6;
  v2 << 3, 2, 1, 0, -1, -2;
  v3 << 2, 2, 2, 2, 2, 2;
  EXPECT_FALSE(b.step(v1, Mat3::Identity(), C, t));
  Vec6 nan = Vec6::Constant(std::numeric_limits<double>::quiet_NaN());
  EXPECT_FALSE(b.step(nan, Mat3::Identity(), C, t));  // skipped
  EXPECT_FALSE(b.step(v2, Mat3::Identity(), C, t));
  EXPECT_EQ(b.remaining(), 1);
  EXPECT_TRUE(b.step(v3, Mat3::Identity(), C, t));
  EXPECT_FALSE(b.running());
  EXPECT_TRUE(b.valid());
  // mean = (2, 2, 2, 2, 2, 2); tool at R = I: f_S = (0,0,-g), tau_S = (0.1,0,0) x (0,0,-g) = (0, 0.1 g, 0).
  Vec6 expect;
  expect << 2, 2, 2 + g, 2, 2 - 0.1 * g, 2;
  EXPECT_NEAR((b.bias_v() - expect).norm(), 0.0, 1e-12);
  EXPECT_EQ(bias_window_cycles(0.1), 50);
  EXPECT_EQ(bias_window_cycles(0.001), 1);
  EXPECT_EQ(bias_window_cycles(2.0), 1000);
  Vec6 ex;
  ex << 0.1, 0.2, 0.3, 0.4, 0.5, 0.6;
  b.set_explicit(ex);
  EXPECT_EQ(b.bias_v(), ex);
}

TEST(Bias, ZeroAtBiasTimeAndToolCompensatedAfterReorientation) {
  const Mat6 C = ati_C();
  Mat6 Ci;
  ASSERT_TRUE(invert_calibration(C, Ci));
  WrenchParams p;
  p.C = C;
  p.tool.mass_kg = 2.0;
  p.tool.com_S_m = Vec3(0.03, -0.02, 0.06);
  p.tool.r_SP_S_m = Vec3(0.0, 0.0, 0.12);
  Vec6 offset;  // unloaded gauge output
  offset << 0.12, -0.35, 0.8, 0.05, -0.2, 0.3;
  const Mat3 R1 = rpy_to_R(kPi, 0.0, 0.0);  // sensor down
  const Mat3 R2 = rpy_to_R(0.4, -0.7, 1.1);
  auto volts_for = [&](const Vec3& f, const Vec3& tq, const Mat3& R) {
    return Vec6(Ci * sensor_wrench_model(f, tq, R, p.tool) + offset);
  };

  BiasEstimator b;
  b.start(50);
  for (int k = 0; k < 50; ++k) b.step(volts_for(Vec3::Zero(), Vec3::Zero(), R1), R1, Ci, p.tool);
  ASSERT_TRUE(b.valid());
  // The bias is exactly the unloaded gauge offset (the tool weight is not in it).
  EXPECT_NEAR((b.bias_v() - offset).norm(), 0.0, 1e-10);

  WrenchInputs in;
  WrenchOutputs out;
  in.bias_v = b.bias_v();
  in.R_S = R1;
  in.volts = volts_for(Vec3::Zero(), Vec3::Zero(), R1);
  wrench_step(in, p, out);
  EXPECT_NEAR(out.f_h_n.norm(), 0.0, 1e-9);  // zero at bias time
  EXPECT_NEAR(out.tau_h_nm.norm(), 0.0, 1e-9);
  // The sensor itself carries the tool weight: f_S = R1^T (0,0,-2g) = (0,0,2g).
  EXPECT_NEAR((out.wrench_S.head<3>() - Vec3(0, 0, 2 * g)).norm(), 0.0, 1e-9);

  // Only the orientation changes: still zero (weight compensated at R2).
  in.R_S = R2;
  in.volts = volts_for(Vec3::Zero(), Vec3::Zero(), R2);
  wrench_step(in, p, out);
  EXPECT_NEAR(out.f_h_n.norm(), 0.0, 1e-9);
  EXPECT_NEAR(out.tau_h_nm.norm(), 0.0, 1e-9);
  EXPECT_NEAR((out.wrench_S.head<3>() - R2.transpose() * Vec3(0, 0, -2 * g)).norm(), 0.0, 1e-9);

  // And an operator wrench at R2 comes out as applied.
  in.volts = volts_for(Vec3(12, -7, 20), Vec3(1.5, -0.8, 0.6), R2);
  wrench_step(in, p, out);
  EXPECT_NEAR((out.f_h_n - Vec3(12, -7, 20)).norm(), 0.0, 1e-9);
  EXPECT_NEAR((out.tau_h_nm - Vec3(1.5, -0.8, 0.6)).norm(), 0.0, 1e-9);
}

TEST(Bias, WindowSetBiasOutsideAWindowOnly) {
  const Mat6 Ci = Mat6::Identity();
  ToolParams t;  // no tool: the bias is the window's mean
  BiasWindow w;
  w.configure(2, true, Vec6::Zero());
  const Vec6 v = Vec6::Constant(0.5);
  Vec6 fit;
  fit << 0.11, -0.2, 0.3, -0.4, 0.05, 0.06;
  // Before any window: accepted, valid from then on, done() still false.
  EXPECT_TRUE(w.set_bias(fit));
  EXPECT_TRUE(w.estimator().valid());
  EXPECT_EQ(w.estimator().bias_v(), fit);
  EXPECT_FALSE(w.done());
  // While the supervisor holds the window open: refused, the window completes as usual.
  w.step(true, v, Mat3::Identity(), Ci, t);
  EXPECT_FALSE(w.set_bias(Vec6::Zero()));
  EXPECT_EQ(w.estimator().bias_v(), fit);
  w.step(true, v, Mat3::Identity(), Ci, t);
  EXPECT_TRUE(w.done());
  EXPECT_NEAR((w.estimator().bias_v() - v).norm(), 0.0, 1e-15);
  w.step(false, v, Mat3::Identity(), Ci, t);  // window closed
  // Closed again: accepted, done() kept; a non-finite bias is refused.
  EXPECT_TRUE(w.set_bias(fit));
  EXPECT_EQ(w.estimator().bias_v(), fit);
  EXPECT_TRUE(w.done());
  Vec6 bad = fit;
  bad[4] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(w.set_bias(bad));
  EXPECT_EQ(w.estimator().bias_v(), fit);
  // The next window replaces it by a fresh estimate.
  w.step(true, 2 * v, Mat3::Identity(), Ci, t);
  w.step(true, 2 * v, Mat3::Identity(), Ci, t);
  EXPECT_NEAR((w.estimator().bias_v() - 2 * v).norm(), 0.0, 1e-15);
}

TEST(Bias, InvertCalibration) {
  Mat6 Ci;
  EXPECT_TRUE(invert_calibration(ati_C(), Ci));
  EXPECT_NEAR((ati_C() * Ci - Mat6::Identity()).norm(), 0.0, 1e-10);
  Mat6 S = Mat6::Identity();
  S(5, 5) = 0.0;
  EXPECT_FALSE(invert_calibration(S, Ci));
  Mat6 N = Mat6::Identity();
  N(0, 0) = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(invert_calibration(N, Ci));
}

// ---------------------------------------------------------------------- health

TEST(Health, RangeLimitsPerAxis) {
  HealthParams p;
  HealthInputs in;
  in.adc.scans = 20;
  EXPECT_EQ(sensor_health(in, p), 0u);
  in.wrench_S << 130, -130, 400, 10, -10, 10;  // at the limits: fine
  EXPECT_EQ(sensor_health(in, p), 0u);
  in.wrench_S[2] = -400.01;
  EXPECT_EQ(sensor_health(in, p), fault_bit(Fault::sensor_range));
  in.wrench_S[2] = 0;
  in.wrench_S[4] = -10.001;
  EXPECT_EQ(sensor_health(in, p), fault_bit(Fault::sensor_range));
  in.wrench_S[4] = 0;
  in.wrench_S[0] = 130.5;
  EXPECT_EQ(sensor_health(in, p), fault_bit(Fault::sensor_range));
}

TEST(Health, SaturatedChannel) {
  const AdcFormat f = bipolar10();
  AdcParams ap;
  AdcState s;
  HealthParams hp;
  RawScan ok = scan_all(32768), rail = scan_all(32768);
  rail.counts[4] = 65535;
  adc_slot_step(&ok, 1, SensorStatus::ok, f, ap, s);
  HealthInputs in;
  in.adc = adc_take_frame(s);
  EXPECT_EQ(sensor_health(in, hp), 0u);
  adc_slot_step(&rail, 1, SensorStatus::ok, f, ap, s);
  adc_slot_step(&ok, 1, SensorStatus::ok, f, ap, s);  // railed once in the frame is enough
  in.adc = adc_take_frame(s);
  EXPECT_EQ(in.adc.rail_mask, 0x10);
  EXPECT_EQ(sensor_health(in, hp), fault_bit(Fault::sensor_saturated));
  adc_slot_step(&ok, 1, SensorStatus::ok, f, ap, s);
  in.adc = adc_take_frame(s);
  EXPECT_EQ(sensor_health(in, hp), 0u);
}

TEST(Health, StuckChannel) {
  const AdcFormat f = bipolar10();
  AdcParams ap;
  ap.stuck_enabled = true;
  ap.stuck_window_samples = 5;
  ap.stuck_tolerance_counts = 2;
  AdcState s;
  HealthParams hp;
  HealthInputs in;
  RawScan sc;
  // Channels 1..5 move by 3 counts each sample; channel 0 wobbles by +-1 only.
  for (int k = 0; k < 5; ++k) {
    for (int i = 0; i < kFtChannels; ++i) sc.counts[static_cast<size_t>(i)] = 30000 + (i ? 3 * k : k % 2);
    adc_slot_step(&sc, 1, SensorStatus::ok, f, ap, s);
  }
  in.adc = adc_take_frame(s);
  EXPECT_EQ(in.adc.stuck_mask, 0);  // first sample is the reference: 4 unchanged samples so far
  sc.counts[0] = 30001;
  for (int i = 1; i < kFtChannels; ++i) sc.counts[static_cast<size_t>(i)] += 3;
  adc_slot_step(&sc, 1, SensorStatus::ok, f, ap, s);
  in.adc = adc_take_frame(s);
  EXPECT_EQ(in.adc.stuck_mask, 0x01);
  EXPECT_EQ(sensor_health(in, hp), fault_bit(Fault::sensor_stuck));
  sc.counts[0] = 30003;  // moved by 3 > tolerance: released
  adc_slot_step(&sc, 1, SensorStatus::ok, f, ap, s);
  in.adc = adc_take_frame(s);
  EXPECT_EQ(sensor_health(in, hp), 0u);
  // Disabled by default.
  AdcParams off;
  AdcState s2;
  for (int k = 0; k < 100; ++k) adc_slot_step(&sc, 1, SensorStatus::ok, f, off, s2);
  EXPECT_EQ(adc_take_frame(s2).stuck_mask, 0);
}

TEST(Health, NanAndInf) {
  HealthParams p;
  HealthInputs in;
  in.volts[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(sensor_health(in, p), fault_bit(Fault::sensor_nan));
  in.volts[1] = 0;
  in.wrench_S[3] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(sensor_health(in, p), fault_bit(Fault::sensor_nan));  // no range fault from inf
  in.wrench_S[3] = 0;
  in.wrench_finite = false;
  EXPECT_EQ(sensor_health(in, p), fault_bit(Fault::sensor_nan));
}

TEST(Health, ReadErrorsAndMissingScans) {
  const AdcFormat f = bipolar10();
  AdcParams ap;
  AdcState s;
  HealthParams hp;  // missing_limit 50
  HealthInputs in;
  RawScan sc = scan_all(32768);
  adc_slot_step(&sc, 1, SensorStatus::ok, f, ap, s);
  for (int k = 0; k < 49; ++k) adc_slot_step(nullptr, 0, SensorStatus::ok, f, ap, s);
  in.adc = adc_take_frame(s);
  EXPECT_EQ(in.adc.empty_run, 49);
  EXPECT_EQ(sensor_health(in, hp), 0u);
  adc_slot_step(nullptr, 0, SensorStatus::ok, f, ap, s);
  in.adc = adc_take_frame(s);
  EXPECT_EQ(in.adc.empty_run, 50);
  EXPECT_EQ(sensor_health(in, hp), fault_bit(Fault::sensor_read));
  adc_slot_step(&sc, 1, SensorStatus::ok, f, ap, s);  // data again
  in.adc = adc_take_frame(s);
  EXPECT_EQ(sensor_health(in, hp), 0u);
  adc_slot_step(nullptr, 0, SensorStatus::read_error, f, ap, s);
  in.adc = adc_take_frame(s);
  EXPECT_EQ(sensor_health(in, hp), fault_bit(Fault::sensor_read));
  adc_slot_step(nullptr, 0, SensorStatus::overflow, f, ap, s);
  in.adc = adc_take_frame(s);
  EXPECT_EQ(in.adc.overflows, 1u);
  EXPECT_EQ(sensor_health(in, hp), fault_bit(Fault::sensor_read));
  EXPECT_EQ(first_fault(sensor_health(in, hp)), Fault::sensor_read);
}

// The bias-window protocol: a window of N cycles gives one estimate; a
// window closed early by the supervisor is finished on the next sample; a
// fixed bias needs no window.
TEST(Bias, WindowProtocolOfTheSupervisor) {
  ToolParams tool;  // no tool: the bias is the mean of the volts
  const Mat6 Ci = Mat6::Identity();
  BiasWindow w;
  w.configure(3, true, Vec6::Zero());
  EXPECT_FALSE(w.estimator().valid());
  const Vec6 v1 = Vec6::Constant(0.1), v2 = Vec6::Constant(0.4);
  w.step(true, v1, Mat3::Identity(), Ci, tool);
  w.step(true, v2, Mat3::Identity(), Ci, tool);
  EXPECT_FALSE(w.done());
  w.step(true, v2, Mat3::Identity(), Ci, tool);
  EXPECT_TRUE(w.done());
  EXPECT_NEAR(w.estimator().bias_v()[0], 0.3, 1e-15);
  // A new window: the old bias stays in use until it completes.
  w.step(false, v1, Mat3::Identity(), Ci, tool);
  w.step(true, v1, Mat3::Identity(), Ci, tool);
  EXPECT_FALSE(w.done());
  EXPECT_NEAR(w.estimator().bias_v()[0], 0.3, 1e-15);
  w.step(true, v1, Mat3::Identity(), Ci, tool);
  // Closed early: the third sample comes with the window already closed.
  w.step(false, v1, Mat3::Identity(), Ci, tool);
  EXPECT_TRUE(w.done());
  EXPECT_NEAR(w.estimator().bias_v()[0], 0.1, 1e-15);
  // Fixed bias: valid at once, windows change nothing about it being there.
  BiasWindow f;
  f.configure(3, false, Vec6::Constant(0.25));
  EXPECT_TRUE(f.estimator().valid());
  EXPECT_NEAR(f.estimator().bias_v()[5], 0.25, 1e-15);
}
