// Hands-off drift tracker of the sensing chain (include/wtp/sense/sense.hpp;
// the rule and its figures: config/sensor.md "Drift").
#include <algorithm>
#include <cmath>

#include "wtp/sense/sense.hpp"

namespace wtp {
namespace sense {

namespace {
// The step a window's mean m (3 values) asks for: m beyond the noise band,
// at most `slew` in norm; a mean within the band asks for nothing.
Vec3 step_of(const Vec3& m, double noise, double slew) {
  const double n = m.norm();
  if (!(n > noise)) return Vec3::Zero();
  return n > slew ? Vec3(m * (slew / n)) : m;
}
}  // namespace

void DriftTracker::configure(const DriftParams& p, double rate_hz) {
  p_ = p;
  dt_s_ = rate_hz > 0.0 ? 1.0 / rate_hz : 1.0 / kCycleRate_hz;
  const double w = std::round(p.window_s / dt_s_);
  window_ = w < 1.0 ? 1 : (w > 1e6 ? 1000000 : static_cast<int>(w));
  // Horizon: a sub-threshold load learned at once must not look like a
  // drift faster than the bound (load / horizon <= rate / 2).
  double h_s = 10.0;
  if (p.rate_force_nps > 0.0) h_s = std::max(h_s, 2.0 * p.load_force_n / p.rate_force_nps);
  if (p.rate_torque_nmps > 0.0) h_s = std::max(h_s, 2.0 * p.load_torque_nm / p.rate_torque_nmps);
  const double win_s = window_ * dt_s_;
  const double hw = std::ceil(h_s / win_s);
  horizon_ = hw < 1.0 ? 1 : (hw > 1e6 ? 1000000 : static_cast<int>(hw));
  restart();
}

void DriftTracker::restart() {
  d_.setZero();
  sum_.setZero();
  mark_.setZero();
  pending_.setZero();
  n_ = 0;
  windows_ = 0;
  loaded_ = false;
  pending_valid_ = false;
  prev_loaded_ = true;  // the first window after a start only settles
}

DriftReport DriftTracker::step(bool track, const Vec6& residual_S) {
  if (!track || !p_.enabled) {
    if (n_ != 0 || windows_ != 0 || loaded_ || !prev_loaded_) {  // frozen: the partial window, the step
      sum_.setZero();                                               // waiting for its confirmation and the
      n_ = 0;                                                       // horizon are dropped
      windows_ = 0;
      loaded_ = false;
      pending_valid_ = false;
      prev_loaded_ = true;  // the first window after a resume only settles
    }
    return DriftReport{};
  }
  if (!all_finite(residual_S)) {  // sensor_nan's business; the window starts again
    sum_.setZero();
    n_ = 0;
    return DriftReport{false, false, loaded_};
  }
  if (n_ == 0 && windows_ == 0) mark_ = d_;  // a new horizon of continuous tracking
  sum_ += residual_S;
  if (++n_ < window_) return DriftReport{false, false, loaded_};
  return close_window();
}

DriftReport DriftTracker::close_window() {
  const Vec6 m = sum_ / static_cast<double>(n_);
  const double win_s = n_ * dt_s_;
  sum_.setZero();
  n_ = 0;
  ++windows_;
  DriftReport r;
  // Evidence: a mean beyond the load threshold is a hand or a lean, not a
  // drift (a drift within the bounds moves a window's mean by rate x window).
  loaded_ = m.head<3>().norm() > p_.load_force_n || m.tail<3>().norm() > p_.load_torque_nm;
  r.loaded = loaded_;
  if (loaded_) {
    pending_valid_ = false;  // the window before a load may hold its onset: not learned
  } else {
    // A window's step is learned once the next window confirms it (not a
    // load either), and only if the window before it was no load (the end
    // of a lean, a resume): a load's edges never reach the correction.
    Vec6 done = Vec6::Zero();
    if (pending_valid_) {
      d_ += pending_;
      done = pending_;
    }
    const Vec6 left = m - done;  // this window's mean with the step just learned
    pending_.head<3>() = step_of(left.head<3>(), p_.noise_force_n, 2.0 * p_.rate_force_nps * win_s);
    pending_.tail<3>() = step_of(left.tail<3>(), p_.noise_torque_nm, 2.0 * p_.rate_torque_nmps * win_s);
    pending_valid_ = !prev_loaded_;
  }
  prev_loaded_ = loaded_;
  const bool total = d_.head<3>().norm() > p_.total_force_n || d_.tail<3>().norm() > p_.total_torque_nm;
  bool rate = false;
  if (windows_ >= horizon_) {
    const double h_s = windows_ * win_s;
    const Vec6 dd = d_ - mark_;
    rate = dd.head<3>().norm() > p_.rate_force_nps * h_s || dd.tail<3>().norm() > p_.rate_torque_nmps * h_s;
    windows_ = 0;  // the next horizon starts at the next cycle
  }
  if (total || rate) {
    restart();  // the learned value is not trusted; a new bias is due after the reset
    r.fault = true;
    r.total = total;
    r.loaded = false;
  }
  return r;
}

}  // namespace sense
}  // namespace wtp
