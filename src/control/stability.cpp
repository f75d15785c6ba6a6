// The stability observer (include/wtp/control/stability.hpp; config/operator.md, "Stability observer").
#include "wtp/control/stability.hpp"

#include <algorithm>
#include <cmath>

namespace wtp {
namespace control {

namespace {

constexpr double kLn2 = 0.69314718055994530942;
constexpr double kQuietIndex = 0.5;  // below this the interaction counts as quiet (hysteresis under 1)

// One sample through the high-pass biquad and the low-pass, per axis.
Vec3 band_step(const StabilityParams& p, const Vec3& x, BandState& s) {
  const Biquad& h = p.hp;
  const Vec3 y = h.b0 * x + s.z1;
  s.z1 = h.b1 * x - h.a1 * y + s.z2;
  s.z2 = h.b2 * x - h.a2 * y;
  s.y += p.lp_alpha * (y - s.y);
  return s.y;
}

// Lobes of the band force, per axis: a crossing (with a hysteresis of a
// quarter of the axis' band RMS) closes the lobe under way, whose height is
// pushed into the short history with the crossing's tick.
void track_lobes(const Vec3& fb, StabilityState& st) {
  for (int i = 0; i < 3; ++i) {
    const double h = 0.25 * std::sqrt(std::max(0.0, st.f2_axis[i]));
    const signed char side = fb[i] > h ? 1 : (fb[i] < -h ? -1 : 0);
    if (side != 0 && st.sign[i] != 0 && side != st.sign[i]) {
      for (int k = 0; k + 1 < kLobes; ++k) st.lobe_n(i, k) = st.lobe_n(i, k + 1);
      st.lobe_n(i, kLobes - 1) = st.peak_n[i];
      for (int k = 0; k < kLobes; ++k) st.cross_tick(i, k) = st.cross_tick(i, k + 1);
      st.cross_tick(i, kLobes) = st.tick;
      st.peak_n[i] = 0.0;
    }
    if (side != 0) st.sign[i] = side;
    st.peak_n[i] = std::max(st.peak_n[i], std::abs(fb[i]));
  }
}

// The newest lobes of the main axis in a row reaching kLobeShare of its
// present amplitude (sqrt(2) RMS), and whether that is a sustained
// oscillation in the band: all kLobes of them, their kLobes + 1 crossings
// within kLobes + 1 of the band's longest half-periods.
int judge_lobes(const StabilityParams& p, const StabilityState& st, int axis, bool& oscillating) {
  const double floor_n = kLobeShare * std::sqrt(2.0 * std::max(0.0, st.f2_axis[axis]));
  int n = 0;
  while (n < kLobes && st.lobe_n(axis, kLobes - 1 - n) >= floor_n && st.lobe_n(axis, kLobes - 1 - n) > 0.0) ++n;
  const double span_s = double(uint32_t(st.tick - st.cross_tick(axis, 0))) * p.dt_s;
  oscillating = n == kLobes && span_s <= double(kLobes + 1) / (2.0 * p.spec.band_lo_hz);
  return n;
}

}  // namespace

const char* stability_spec_error(const StabilitySpec& s) {
  auto in = [](double x, double lo, double hi) { return std::isfinite(x) && x >= lo && x <= hi; };
  if (!(s.band_lo_hz > 0.0) || !(s.band_hi_hz > s.band_lo_hz) || !(s.band_hi_hz <= 100.0))
    return "band_hz must satisfy 0 < low < high <= 100 Hz";
  if (!in(s.window_s, 0.02, 5.0)) return "window_s must be in [0.02, 5] s";
  if (!(s.threshold_w > 0.0) || !std::isfinite(s.threshold_w)) return "threshold_w must be > 0";
  if (!in(s.rise_s, 0.005, 10.0)) return "rise_s must be in [0.005, 10] s";
  if (!(s.adapt_max > 1.0) || !(s.adapt_max <= 1000.0)) return "adapt_max must be in (1, 1000]";
  if (!in(s.hold_s, 0.0, 60.0)) return "hold_s must be in [0, 60] s";
  if (!in(s.relax_s, 0.01, 600.0)) return "relax_s must be in [0.01, 600] s";
  if (!in(s.floor_keep, 0.0, 1.0)) return "floor_keep must be in [0, 1]";
  if (!in(s.floor_relax_s, 0.01, 3600.0)) return "floor_relax_s must be in [0.01, 3600] s";
  return nullptr;
}

StabilityParams make_stability(const StabilitySpec& s, double dt_s) {
  StabilityParams p;
  p.spec = s;
  p.dt_s = dt_s > 0.0 ? dt_s : 0.002;
  // Butterworth high-pass by the bilinear transform, the corner prewarped.
  const double nyq = 0.49 / p.dt_s;
  const double fc = std::min(s.band_lo_hz, nyq);
  const double K = std::tan(kPi * fc * p.dt_s), K2 = K * K, r2 = std::sqrt(2.0);
  const double norm = 1.0 / (1.0 + r2 * K + K2);
  p.hp.b0 = norm;
  p.hp.b1 = -2.0 * norm;
  p.hp.b2 = norm;
  p.hp.a1 = 2.0 * (K2 - 1.0) * norm;
  p.hp.a2 = (1.0 - r2 * K + K2) * norm;
  p.lp_alpha = 1.0 - std::exp(-2.0 * kPi * s.band_hi_hz * p.dt_s);
  p.avg_alpha = 1.0 - std::exp(-p.dt_s / s.window_s);
  p.ln_adapt_max = std::log(std::max(1.0, s.adapt_max));
  return p;
}

void stability_reset(StabilityState& st) { st = StabilityState{}; }

void stability_step(const StabilityParams& p, const StabilityInputs& in, double dt_s, StabilityState& st,
                    StabilityOutputs& out) {
  const StabilitySpec& s = p.spec;
  const double dt = std::isfinite(dt_s) && dt_s > 0.0 ? std::min(dt_s, 1.0) : 0.0;
  if (in.valid && all_finite(in.force_w_n) && all_finite(in.v_P_mps)) {
    const Vec3 fb = band_step(p, in.force_w_n, st.f);
    const Vec3 vb = band_step(p, in.v_P_mps, st.v);
    const double a = p.avg_alpha;
    const double vb2 = vb.squaredNorm();
    st.power_w += a * (fb.dot(vb) - st.power_w);
    st.f2 += a * (fb.squaredNorm() - st.f2);
    st.v2 += a * (vb2 - st.v2);
    st.f2_axis += a * (fb.cwiseProduct(fb) - st.f2_axis);
    ++st.tick;
    track_lobes(fb, st);
    if (st.samples < 1000000) ++st.samples;
  }
  // The first window after a reset is the filters' own start-up: not judged.
  const bool settled = double(st.samples) * p.dt_s >= s.window_s;
  const double index = settled ? std::max(0.0, -st.power_w) / s.threshold_w : 0.0;
  out.index = std::isfinite(index) ? std::min(index, 1e6) : 0.0;
  int axis = 0;
  st.f2_axis.maxCoeff(&axis);
  out.lobes = judge_lobes(p, st, axis, out.oscillating);
  out.detected = out.index >= 1.0 && out.oscillating;
  out.power_w = st.power_w;
  out.f_rms_n = std::sqrt(std::max(0.0, st.f2));
  out.v_rms_mps = std::sqrt(std::max(0.0, st.v2));

  const double ln_max = p.ln_adapt_max;
  if (!s.enabled) {
    st.ln_adapt = 0.0;
    st.ln_floor = 0.0;
  } else if (out.detected) {
    // Raise: adapt doubles every rise_s; what it took is remembered as a floor.
    st.ln_adapt = std::min(ln_max, st.ln_adapt + kLn2 * dt / s.rise_s);
    st.ln_floor = std::max(st.ln_floor, s.floor_keep * st.ln_adapt);
    st.quiet_s = 0.0;
  } else {
    if (out.index < kQuietIndex) st.quiet_s = std::min(st.quiet_s + dt, 1e6);
    if (st.quiet_s >= s.hold_s) {
      // Relax: ln(adapt) towards the floor, the floor towards 0 (adapt 1), both exponentially.
      st.ln_floor -= st.ln_floor * std::min(1.0, dt / s.floor_relax_s);
      st.ln_adapt += (st.ln_floor - st.ln_adapt) * std::min(1.0, dt / s.relax_s);
      if (st.ln_adapt < 1e-9) st.ln_adapt = 0.0;
      if (st.ln_floor < 1e-9) st.ln_floor = 0.0;
    }
  }
  st.ln_adapt = std::min(std::max(st.ln_adapt, 0.0), ln_max);
  out.adapt = st.ln_adapt > 0.0 ? std::exp(st.ln_adapt) : 1.0;
}

}  // namespace control
}  // namespace wtp
