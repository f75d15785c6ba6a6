// 500 Hz part of the sensing chain: calibration, gravity compensation of the
// real tool, operator wrench at P (config/keys.md "Wrench conventions"),
// smooth deadband, auto bias and sensor health.
#include <Eigen/LU>
#include <cmath>

#include "wtp/sense/sense.hpp"

namespace wtp {
namespace sense {

Vec6 sensor_wrench_model(const Vec3& f_h_world_n, const Vec3& tau_h_world_nm, const Mat3& R_S,
                         const ToolParams& tool) {
  const Vec3 w = tool.mass_kg * gravity_world();  // tool weight, world
  const Vec3 f_hS = R_S.transpose() * f_h_world_n;
  const Vec3 w_S = R_S.transpose() * w;
  Vec6 out;
  out.head<3>() = f_hS + w_S;                                    // f_S = R_S^T (f_h + w)
  out.tail<3>() = tool.r_SP_S_m.cross(f_hS) + R_S.transpose() * tau_h_world_nm +
                  tool.com_S_m.cross(w_S);                       // tau_S
  return out;
}

double smooth_deadband(double x, double d) {
  if (!(d > 0.0)) return x;
  const double ax = std::fabs(x);
  const double y = ax / d;
  double g;
  if (y < 1e-3) {
    // x - d tanh(x/d) = d (y^3/3 - 2 y^5/15 + ...): avoids cancellation.
    const double y2 = y * y;
    g = d * y * y2 * (1.0 / 3.0 - (2.0 / 15.0) * y2);
  } else {
    g = ax - d * std::tanh(y);
  }
  return x < 0.0 ? -g : g;
}

Vec3 smooth_deadband(const Vec3& v, double d) {
  if (!(d > 0.0)) return v;
  const double n = v.norm();
  if (!(n > 0.0)) return Vec3::Zero();
  return v * (smooth_deadband(n, d) / n);
}

void wrench_step(const WrenchInputs& in, const WrenchParams& p, WrenchOutputs& out) {
  const Vec6 wS = p.C * (in.volts - in.bias_v) - in.drift_S;  // [f_S; tau_S] = C (V - bias) - drift
  const Vec3 f_S = wS.head<3>();
  const Vec3 tau_S = wS.tail<3>();
  const Vec3 w_S = in.R_S.transpose() * (p.tool.mass_kg * gravity_world());
  // Invert f_S = R_S^T (f_h + w) and
  // tau_S = S_r_SP x R_S^T f_h + R_S^T tau_h + c x R_S^T w.
  const Vec3 f_hS = f_S - w_S;                                              // R_S^T f_h
  const Vec3 tau_hS = tau_S - p.tool.r_SP_S_m.cross(f_hS) - p.tool.com_S_m.cross(w_S);  // R_S^T tau_h
  const Vec3 f_h = in.R_S * f_hS;
  const Vec3 tau_h = in.R_S * tau_hS;
  const Vec3 f_db = smooth_deadband(f_h, p.deadband_force_n);
  const Vec3 t_db = smooth_deadband(tau_h, p.deadband_torque_nm);
  const Mat3 R_P = in.R_S * p.tool.R_SP;  // P's orientation in the world

  out.wrench_S = wS;
  out.f_h_raw_n = f_h;
  out.tau_h_raw_nm = tau_h;
  out.f_h_n = f_db;
  out.tau_h_nm = t_db;
  out.f_h_P_n = R_P.transpose() * f_db;
  out.tau_h_P_nm = R_P.transpose() * t_db;
  out.finite = all_finite(wS) && all_finite(f_h) && all_finite(tau_h) && all_finite(f_db) &&
               all_finite(t_db) && all_finite(out.f_h_P_n) && all_finite(out.tau_h_P_nm);
  if (!out.finite) {
    const bool ws_ok = all_finite(wS);
    out = WrenchOutputs{};
    out.finite = false;
    if (ws_ok) out.wrench_S = wS;  // keep the raw S wrench for the range check when only R_S was bad
  }
}

Vec6 load_residual(const Vec6& wrench_S, const Mat3& R_S, const ToolParams& tool) {
  return wrench_S - sensor_wrench_model(Vec3::Zero(), Vec3::Zero(), R_S, tool);
}

bool invert_calibration(const Mat6& C, Mat6& C_inv, double min_rcond) {
  if (!all_finite(C)) return false;
  Eigen::FullPivLU<Mat6> lu(C);
  if (!lu.isInvertible()) return false;
  if (lu.rcond() < min_rcond) return false;
  const Mat6 inv = lu.inverse();
  if (!all_finite(inv)) return false;
  C_inv = inv;
  return true;
}

int bias_window_cycles(double window_s, double rate_hz) {
  if (!(window_s > 0.0) || !(rate_hz > 0.0)) return 1;
  const double n = std::round(window_s * rate_hz);
  if (n < 1.0) return 1;
  if (n > 1e6) return 1000000;
  return static_cast<int>(n);
}

void BiasEstimator::start(int window_cycles) {
  window_ = window_cycles < 1 ? 1 : window_cycles;
  sum_.setZero();
  count_ = 0;
  running_ = true;
}

bool BiasEstimator::step(const Vec6& volts, const Mat3& R_S, const Mat6& C_inv, const ToolParams& tool) {
  if (!running_) return false;
  if (!all_finite(volts)) return false;  // skipped; health reports sensor_nan
  sum_ += volts;
  ++count_;
  if (count_ < window_) return false;
  // bias = mean(V) - C^-1 [f_S; tau_S](tool weight only, R_S at bias time)
  const Vec6 tool_S = sensor_wrench_model(Vec3::Zero(), Vec3::Zero(), R_S, tool);
  const Vec6 b = sum_ / static_cast<double>(count_) - C_inv * tool_S;
  running_ = false;
  if (!all_finite(b)) return false;  // keep the previous bias
  bias_ = b;
  valid_ = true;
  return true;
}

void BiasEstimator::set_explicit(const Vec6& bias_v) {
  running_ = false;
  count_ = 0;
  sum_.setZero();
  if (!all_finite(bias_v)) return;
  bias_ = bias_v;
  valid_ = true;
}

FaultMask sensor_health(const HealthInputs& in, const HealthParams& p) {
  FaultMask m = 0;
  const bool volts_ok = all_finite(in.volts);
  const bool ws_ok = all_finite(in.wrench_S);
  if (!volts_ok || !ws_ok || !in.wrench_finite) m |= fault_bit(Fault::sensor_nan);
  if (ws_ok) {
    for (int i = 0; i < 6; ++i)
      if (std::fabs(in.wrench_S[i]) > p.limits[i]) { m |= fault_bit(Fault::sensor_range); break; }
  }
  if (in.adc.rail_mask) m |= fault_bit(Fault::sensor_saturated);
  if (in.adc.stuck_mask) m |= fault_bit(Fault::sensor_stuck);
  const int lim = p.missing_limit < 1 ? 1 : p.missing_limit;
  if (in.adc.read_errors || in.adc.overflows || (in.adc.empty_run >= lim || in.adc.max_empty_run >= lim)) m |= fault_bit(Fault::sensor_read);
  return m;
}

void BiasWindow::configure(int window_cycles, bool auto_bias, const Vec6& explicit_v) {
  cycles_ = window_cycles >= 1 ? window_cycles : 1;
  est_ = BiasEstimator{};
  open_ = false;
  done_ = false;
  if (!auto_bias) est_.set_explicit(explicit_v);
}

void BiasWindow::step(bool take_bias, const Vec6& volts, const Mat3& R_S, const Mat6& C_inv, const ToolParams& tool) {
  if (take_bias) {
    if (!open_) {
      est_.start(cycles_);
      open_ = true;
      done_ = false;
    }
    if (est_.running() && est_.step(volts, R_S, C_inv, tool)) done_ = true;
  } else {
    // Window closed by the supervisor before the estimate completed: finish on this sample.
    if (open_ && est_.running() && est_.step(volts, R_S, C_inv, tool)) done_ = true;
    if (!est_.running()) open_ = false;
  }
}

bool BiasWindow::set_bias(const Vec6& bias_v) {
  if (open_ || !all_finite(bias_v)) return false;
  est_.set_explicit(bias_v);
  return true;
}

}  // namespace sense
}  // namespace wtp
