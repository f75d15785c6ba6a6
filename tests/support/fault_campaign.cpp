// Fault campaign engine (see fault_campaign.hpp).
//
// Timing model the oracle is derived from (config/scenario.md, board/c4g_link.md and board/can.md and the
// configuration; all times on the executive's clock, t = 0 at the end of the
// simulated C4G's start-up, minor frames of 100 us from -SimCell::kHandshakeNs):
// - control cycles (records) every 2 ms; C4G cycle packets every 2 ms;
//   pendant frames every 10 ms (each carries the scenario at its own time);
//   the sensor is sampled every minor frame.
// - Detectable onset of each fault kind, the moment from which the box has
//   the evidence its configuration asks for:
//   c4g_drop, c4g_late: the first moment at which the c4g.missed_limit-th
//     consecutive packet is overdue, i.e. last arrival (as the box received
//     it) + missed_limit x 2 ms + the link's margin (C4gTimingParams), when
//     the next arrival comes later than that (or never); computed from the
//     arrival times of the cycle packets the box really got that were new
//     (a repeated or older seq is never trusted for timing). The link polls
//     in every minor frame, so this is seen within a minor frame of the onset.
//     The same rule gives c4g_link in a drive-off case's disturbed stream.
//   c4g_drive_off: the arrival of the first new cycle packet that reports the
//     drives off after the injection, unless the link is lost before it (a
//     status is trusted only with the link up).
//   c4g_reorder: no fault (a swapped pair delays one packet by a period).
//   sensor_saturate: the first railed sample (the first minor frame inside
//     the fault window).
//   sensor_stuck: the sensor.stuck.window_s x 10 kHz-th frozen sample.
//   sensor_disconnect: the sensor.missing_limit-th minor frame without a scan.
//   pendant_silence: the last frame before the silence + can.pendant_timeout_ms
//     (only if no frame comes before that).
//   pendant_bad_crc: the first frame with the wrong CRC.
//   slot_overrun: the exec.overrun_limit-th consecutive run of the slot over its
//     budget (only if extra_us exceeds the budget).
//   Each must be latched in a record no later than onset + one cycle (2 ms),
//   never before the injection starts, and a fault that never became
//   detectable must not be reported.
// - After any fault the references are at rest (dq = 0, q constant) once
//   safety.stop_time_s / 2 ms + 1 new cycle packets have arrived after the
//   first faulty record (the stopping ramp advances one cycle per packet
//   answered; without gaps in the stream: stop_time_s + one cycle).
// - The C4G wire (every reply the box sent, read from its bytes with the
//   simulated controller's own map): a reply's reference is at most one
//   cycle's worth from the reply before it, and from the last reply sent half
//   a period or more before it (testsupport::one_cycle_rad: dq_max x 2 ms, and
//   (|dq| + ddq_max x 2 ms) x 2 ms after a reply moving at dq; x 1.05, + 2 urad
//   of float32); the replies to a braked robot are exempt from that and
//   checked instead to be its measured joints (within 1e-5 rad: float32 motor
//   rotations both ways): every reply answering a packet from the first that
//   reports the drives off on, while they are off.
// - Steps of the records' references (dq step, q step) are not judged into
//   the cycle that latches c4g_drive_off or c4g_link: the reference then
//   takes the braked robot's joints, or stays where the controller last had
//   it at rest; no servo follows it (the wire invariant covers what is sent);
//   nor a step onto the measured joints at rest (a braked robot's, also when
//   its drive-off came over a link already lost). Such a reference is no
//   motion either (invariants 6, 7).
// - The stability observer never acts on the campaign's pushes: adapt is
//   exactly 1 in every record (README, "Stability observer").
#include "fault_campaign.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <map>
#include <random>
#include <sstream>

#include "sim_rig.hpp"
#include "wtp/files/files.hpp"
#include "wtp/box/box.hpp"
#include "wtp/link/c4g.hpp"
#include "wtp/kin/kin.hpp"
#include "wtp/sim/cell.hpp"

namespace wtp {
namespace campaign {
namespace {

constexpr int64_t kMs = 1000000;
constexpr int64_t kCycleNs = 2 * kMs;
constexpr int64_t kPendantNs = 10 * kMs;

/// Portable uniform numbers from mt19937_64 (the std distributions are implementation-defined).
struct Rng {
  explicit Rng(uint64_t s) : g(s) {}
  double u() { return double(g() >> 11) * (1.0 / 9007199254740992.0); }
  double u(double a, double b) { return a + (b - a) * u(); }
  int i(int n) { return int(g() % uint64_t(n)); }
  int range(int a, int b) { return a + i(b - a + 1); }  // inclusive
  std::mt19937_64 g;
};

uint64_t mix(uint64_t a, uint64_t b) {
  uint64_t x = a * 0x9E3779B97F4A7C15ull ^ (b + 0x632BE59BD9B4E019ull + (a << 6) + (a >> 2));
  x ^= x >> 31;
  x *= 0xBF58476D1CE4E5B9ull;
  x ^= x >> 27;
  return x;
}

Fault expected_fault(FaultKind k) {
  switch (k) {
    case FaultKind::c4g_drop:
    case FaultKind::c4g_late: return Fault::c4g_link;
    case FaultKind::sensor_stuck: return Fault::sensor_stuck;
    case FaultKind::sensor_saturate: return Fault::sensor_saturated;
    case FaultKind::sensor_disconnect: return Fault::sensor_read;
    case FaultKind::pendant_silence: return Fault::pendant_lost;
    case FaultKind::pendant_bad_crc: return Fault::pendant_invalid;
    case FaultKind::slot_overrun: return Fault::overrun;
    case FaultKind::c4g_reorder: return Fault::none;
    case FaultKind::c4g_drive_off: return Fault::c4g_drive_off;
    case FaultKind::sensor_drift: return Fault::sensor_drift;
  }
  return Fault::none;
}

bool is_sensor_kind(FaultKind k) {
  return k == FaultKind::sensor_stuck || k == FaultKind::sensor_saturate || k == FaultKind::sensor_disconnect;
}

/// A random operator wrench within the sensor's range: the S-frame wrench of
/// config/keys.md stays at most 90 % of sensor.limits for any orientation
/// (|f_S,i| <= |f_h| + m g, |tau_S,i| <= |S_r_SP| |f_h| + |tau_h| + |c| m g).
/// In playback the hand stays below 90 % of program.contact_force / _torque
/// (more is a collision: the contact stop, tests/integration/test_playback.cpp).
OperatorKey random_key(const Config& cfg, Rng& r, double t, bool playback) {
  const double mg = cfg.tool.mass * 9.81;
  const double fmax_axis = 0.9 * cfg.sensor.limits.force.minCoeff() - mg;
  double tlim = 0.9 * cfg.sensor.limits.torque.minCoeff() - cfg.tool.com.norm() * mg;
  if (playback) tlim = std::min(tlim, 0.9 * cfg.program.contact_torque);
  const double lever = cfg.tool.grasp.xyz.norm();
  double fcap = std::max(0.0, std::min(fmax_axis, lever > 0 ? tlim / lever : fmax_axis));
  if (playback) fcap = std::min(fcap, 0.9 * cfg.program.contact_force);
  OperatorKey k;
  k.t = t;
  Vec3 d(r.u(-1, 1), r.u(-1, 1), r.u(-1, 1));
  if (d.norm() < 1e-6) d = Vec3::UnitX();
  const double fmag = r.u() * fcap;
  k.force = d.normalized() * fmag;
  Vec3 e(r.u(-1, 1), r.u(-1, 1), r.u(-1, 1));
  if (e.norm() < 1e-6) e = Vec3::UnitZ();
  const double tcap = std::max(0.0, tlim - lever * fmag);
  k.torque = e.normalized() * (r.u() * tcap);
  return k;
}

/// The disturbed C4G stream around a drive-off at t: packets 1-5 ms late for
/// 4-60 ms, or 1-4 losses of one or two packets each within 30 ms of it, or
/// packets swapped in pairs for 4-80 ms; each starting up to 20 ms before t.
/// Added to the scenario's faults in time order.
void add_link_disturbance(Link link, double t, Rng& r, std::vector<FaultInjection>& faults) {
  std::vector<FaultInjection> add;
  FaultInjection d;
  switch (link) {
    case Link::none: return;
    case Link::late:
      d.kind = FaultKind::c4g_late;
      d.delay_us = r.range(1000, 5000);
      d.t = t - r.u(0.0, 0.02);
      d.duration = r.u(0.004, 0.06);
      add.push_back(d);
      break;
    case Link::lost:
      for (int n = r.range(1, 4), k = 0; k < n; ++k) {
        d.kind = FaultKind::c4g_drop;
        d.t = t + r.u(-0.03, 0.03);
        d.duration = r.u(0.0005, 0.0045);  // one or two packets of the 2 ms stream
        add.push_back(d);
      }
      break;
    case Link::reordered:
      d.kind = FaultKind::c4g_reorder;
      d.t = t - r.u(0.0, 0.02);
      d.duration = r.u(0.004, 0.08);
      add.push_back(d);
      break;
  }
  faults.insert(faults.end(), add.begin(), add.end());
  std::sort(faults.begin(), faults.end(), [](const FaultInjection& a, const FaultInjection& b) { return a.t < b.t; });
  for (size_t i = 1; i < faults.size(); ++i)  // scenario lists need strictly increasing times
    if (!(faults[i].t > faults[i - 1].t)) faults[i].t = faults[i - 1].t + 1e-6;
}

}  // namespace

const char* to_string(Target t) {
  static const char* const n[] = {"ready", "guiding", "stopping", "playback", "identify", "fault"};
  return unsigned(t) < unsigned(kTargetCount) ? n[unsigned(t)] : "?";
}

// A zero drift takes minutes to matter, the campaign's cases seconds: the
// drift has its own closed-loop tests (tests/integration/test_drift.cpp).
bool cell_runs(FaultKind k, Target t) {
  if (k == FaultKind::sensor_drift) return false;
  return t != Target::fault || k == FaultKind::c4g_drive_off;
}

const char* to_string(Link l) {
  static const char* const n[] = {"none", "late", "lost", "reordered"};
  return unsigned(l) < unsigned(kLinkCount) ? n[unsigned(l)] : "?";
}

bool parse_link(const std::string& s, Link& out) {
  for (int i = 0; i < kLinkCount; ++i)
    if (s == to_string(Link(i))) {
      out = Link(i);
      return true;
    }
  return false;
}

std::string case_name(const Case& c) {
  std::string n = wtp::to_string(c.kind);
  if (c.link != Link::none) n += std::string("+") + to_string(c.link);
  return n + "/" + to_string(c.target);
}

bool campaign_config(const std::string& path, Config& cfg, std::string* err) {
  if (!testsupport::load_config_file(path, cfg, err)) return false;
  cfg.sensor.stuck.enabled = true;  // sensor_stuck needs the detector (config/scenario.md fault kinds)
  return true;
}

Case make_case(const Config& cfg, FaultKind kind, Target target, uint64_t seed, Link link) {
  Case c;
  c.kind = kind;
  c.target = target;
  c.link = link;
  c.seed = seed;
  Rng r(mix(seed, uint64_t(kind) * 16 + uint64_t(target) + 256 * uint64_t(link)));
  Scenario& s = c.sc;
  s.initial_joints << 0, 0.0622, -2.0853, 0, 0.9941, 0;  // flange (0.80, 0, 0.70) pointing down
  s.noise.force = 0.05;
  s.noise.torque = 0.002;
  s.drive_on_at = 0.0;
  s.source = std::string("campaign_") + wtp::to_string(kind) + (link != Link::none ? std::string("_") + to_string(link) : "") +
             "_" + to_string(target) + "_" + std::to_string(seed);

  // ---- the fault itself
  FaultInjection f;
  f.kind = kind;
  const double win_s = double(std::max(1L, std::lround(cfg.sensor.stuck.window_s * 1e4))) * 1e-4;
  const double miss_s = double(cfg.sensor.missing_limit) * 1e-4;
  switch (kind) {
    case FaultKind::c4g_drop: f.duration = r.u(0.002, 0.03); break;
    case FaultKind::c4g_late:
      f.delay_us = r.range(300, 12000);
      f.duration = r.u(0.004, 0.05);
      break;
    case FaultKind::sensor_stuck:
      f.channel = r.i(6);
      f.duration = r.u() < 0.3 ? r.u(0.05, std::max(0.06, win_s - 0.03)) : r.u(win_s + 0.03, win_s + 0.4);
      break;
    case FaultKind::sensor_saturate:
      f.channel = r.i(6);
      f.duration = r.u(0.001, 0.04);
      break;
    case FaultKind::sensor_disconnect:
      f.duration = r.u() < 0.3 ? r.u(0.0005, std::max(0.0006, miss_s - 0.001)) : r.u(miss_s + 0.001, 0.04);
      break;
    case FaultKind::pendant_silence: f.duration = r.u(0.01, 0.12); break;
    case FaultKind::pendant_bad_crc: f.duration = r.u(0.001, 0.04); break;
    case FaultKind::slot_overrun: {
      const int si = r.i(int(kBoxSlotCount));
      f.slot = kBoxSlots[si].spec.name;
      const int b = int(kBoxSlots[si].spec.budget_us);
      f.extra_us = r.u() < 0.25 ? r.range(1, b - 1) : r.range(b + 1, std::min(80, 3 * b));
      f.duration = r.u(0.001, 0.1);
      break;
    }
    case FaultKind::c4g_reorder: f.duration = r.u(0.004, 0.1); break;
    case FaultKind::c4g_drive_off: f.duration = r.u(0.02, 0.4); break;  // then on again (the robot held)
    case FaultKind::sensor_drift:  // not run (cell_runs); a drift beyond the rate bound if it were
      f.duration = r.u(1.0, 2.0);
      f.rate << 1.0, 0, 0, 0, 0, 0;
      break;
  }

  // ---- the timeline that puts the box in the targeted state at f.t
  double wrench_from = 0.3;
  bool hands_off = false;
  s.enabling.push_back({0.0, Enable::released});
  switch (target) {
    case Target::ready: f.t = r.u(0.3, 1.5); break;
    case Target::guiding:
      s.enabling.push_back({0.2, Enable::center});
      f.t = r.u(0.4, 2.0);
      break;
    case Target::stopping: {
      s.enabling.push_back({0.2, Enable::center});
      const double tr = r.u(0.6, 1.6);  // release: stopping starts at the next frame, lasts stop_time_s
      s.enabling.push_back({tr, Enable::released});
      f.t = tr + r.u(0.015, 0.9 * cfg.safety.stop_time_s);
      break;
    }
    case Target::playback: {
      s.enabling.push_back({0.2, Enable::center});
      s.pendant.push_back({0.4, Button::play});
      wrench_from = 0.7;
      f.t = r.u(0.65, 1.5);
      // Three points near the start, inside the joint limits and clear of the walls.
      const kin::KinParams kp;
      const testsupport::ToolFramesT tf = testsupport::tool_frames(cfg);
      const double span[6] = {0.15, 0.08, 0.08, 0.3, 0.2, 0.3};
      for (int k = 0; k < 3; ++k) {
        ProgramPoint p;
        for (int j = 0; j < 6; ++j) p.joints[j] = s.initial_joints[j] + r.u(-span[j], span[j]);
        p.t_s = 1.0 + k;
        const Pose T = kin::fk(kp, p.joints, tf.flange_T_tcp);
        p.tcp = T.p;
        p.quat = Quat(T.R).normalized();
        c.prog.points.push_back(p);
      }
      c.prog.created = "2026-12-12T10:00:00Z";
      break;
    }
    case Target::identify:
      // A tool identification from guiding (stopping first, in state identify
      // from about 0.5 s): pose 1 measured until about 2 s, then the first
      // move; hands off (an operator wrench would end it early as unsteady).
      s.enabling.push_back({0.2, Enable::center});
      s.pendant.push_back({0.4, Button::identify});
      hands_off = true;
      f.t = r.u(0.65, 3.0);
      break;
    case Target::fault: {
      // Guiding, then one channel at the rail for 5 ms (sensor_saturated):
      // the box stops and is in state fault when the fault of this case comes.
      s.enabling.push_back({0.2, Enable::center});
      FaultInjection pre;
      pre.kind = FaultKind::sensor_saturate;
      pre.channel = r.i(6);
      pre.t = r.u(0.4, 1.2);
      pre.duration = 0.005;
      s.faults.push_back(pre);
      f.t = pre.t + cfg.safety.stop_time_s + r.u(0.03, 0.6);
      break;
    }
  }
  s.duration = f.t + f.duration + 0.35;
  s.faults.push_back(f);
  add_link_disturbance(link, f.t, r, s.faults);
  c.main = f;
  for (const FaultInjection& g : s.faults)  // as written (a time nudged to keep the list increasing)
    if (g.kind == f.kind && std::fabs(g.t - f.t) < 1e-5) c.main = g;
  if (hands_off) wrench_from = s.duration;

  // ---- the operator: zero through the bias, then random keys
  s.operator_keys.push_back(OperatorKey{});
  OperatorKey z;
  z.t = wrench_from - 0.05;
  s.operator_keys.push_back(z);
  double t = wrench_from;
  while (t < s.duration) {
    s.operator_keys.push_back(random_key(cfg, r, t, target == Target::playback));
    t += r.u(0.15, 0.5);
  }
  return c;
}

std::string scenario_yaml(const Scenario& sc) {
  std::ostringstream o;
  o.precision(17);
  auto v3 = [&o](const Vec3& v) { o << "[" << v[0] << ", " << v[1] << ", " << v[2] << "]"; };
  o << "# " << sc.source << "\n";
  o << "duration: " << sc.duration << "\n";
  o << "initial_joints: [";
  for (int i = 0; i < 6; ++i) o << (i ? ", " : "") << sc.initial_joints[i];
  o << "]\n";
  o << "noise: {force: " << sc.noise.force << ", torque: " << sc.noise.torque << "}\n";
  o << "drive_on_at: " << sc.drive_on_at << "\n";
  if (sc.true_tool.given) {
    o << "true_tool: {mass: " << sc.true_tool.mass << ", com: ";
    v3(sc.true_tool.com);
    o << "}\n";
  }
  if (!sc.operator_keys.empty()) {
    o << "operator:\n";
    for (const OperatorKey& k : sc.operator_keys) {
      o << "  - {t: " << k.t << ", force: ";
      v3(k.force);
      o << ", torque: ";
      v3(k.torque);
      o << "}\n";
    }
  }
  if (!sc.enabling.empty()) {
    o << "enabling:\n";
    for (const EnableKey& k : sc.enabling) o << "  - {t: " << k.t << ", position: " << wtp::to_string(k.position) << "}\n";
  }
  if (!sc.pendant.empty()) {
    o << "pendant:\n";
    for (const PendantPress& p : sc.pendant) o << "  - {t: " << p.t << ", button: " << wtp::to_string(p.button) << "}\n";
  }
  if (!sc.faults.empty()) {
    o << "faults:\n";
    for (const FaultInjection& f : sc.faults) {
      o << "  - {t: " << f.t << ", kind: " << wtp::to_string(f.kind) << ", duration: " << f.duration;
      if (f.kind == FaultKind::c4g_late) o << ", delay_us: " << f.delay_us;
      if (f.kind == FaultKind::sensor_stuck || f.kind == FaultKind::sensor_saturate) o << ", channel: " << f.channel;
      if (f.kind == FaultKind::slot_overrun) o << ", slot: " << f.slot << ", extra_us: " << f.extra_us;
      if (f.kind == FaultKind::sensor_drift) {
        o << ", rate: [";
        for (int i = 0; i < 6; ++i) o << (i ? ", " : "") << f.rate[i];
        o << "]";
      }
      o << "}\n";
    }
  }
  return o.str();
}

// ------------------------------------------------------------ the oracle

namespace {

struct Onset {
  bool expected = false;
  int64_t onset_ns = 0;  ///< detectable onset (executive time)
};

int64_t start_ns() { return -SimCell::kHandshakeNs; }
BoxState target_state(Target t) {
  switch (t) {
    case Target::ready: return BoxState::ready;
    case Target::guiding: return BoxState::guiding;
    case Target::stopping: return BoxState::stopping;
    case Target::playback: return BoxState::playback;
    case Target::identify: return BoxState::identify;
    case Target::fault: return BoxState::fault;
  }
  return BoxState::boot;
}
double sec(int64_t ns) { return double(ns) * 1e-9; }

/// Minor frames inside the fault window: first one and count.
void active_minors(const FaultInjection& f, int64_t& first, int64_t& count) {
  first = -1;
  count = 0;
  const int64_t m0 = std::max<int64_t>(0, (int64_t(std::floor(f.t * 1e9)) - start_ns()) / exec::kMinorNs - 2);
  for (int64_t m = m0;; ++m) {
    const int64_t t = start_ns() + m * exec::kMinorNs;
    if (sec(t) >= f.t + f.duration + 1e-3) break;
    if (fault_active(f, sec(t))) {
      if (first < 0) first = t;
      ++count;
    }
  }
}

/// Pendant frame k: executive time, and the scenario time it carries.
int64_t frame_ns(int64_t k) { return start_ns() + k * kPendantNs; }
double frame_s(int64_t k) { return std::max(0.0, sec(frame_ns(k))); }

/// With the frames inside f's window not valid (silent or bad CRC): pendant_lost becomes
/// detectable at the last valid frame + can.pendant_timeout_ms, if no accepted frame comes first.
Onset pendant_gap(const Config& cfg, const FaultInjection& f, int64_t end_ns) {
  Onset o;
  int64_t k1 = -1;
  for (int64_t k = 0; frame_ns(k) < end_ns; ++k)
    if (fault_active(f, frame_s(k))) {
      k1 = k;
      break;
    }
  if (k1 <= 0) return o;
  int64_t k2 = k1;
  while (frame_ns(k2) < end_ns + kPendantNs && fault_active(f, frame_s(k2))) ++k2;
  // The alive counter (board/can.md) advances with every frame sent: after n bad-CRC
  // frames the next good one steps by n + 1 and is refused when that exceeds 3 (it only
  // resynchronises the counter); silent frames are not sent and do not advance it.
  if (f.kind == FaultKind::pendant_bad_crc && k2 - k1 + 1 > 3) ++k2;
  const int64_t last_valid = frame_ns(k1 - 1);
  o.onset_ns = last_valid + int64_t(cfg.can.pendant_timeout_ms) * kMs;
  o.expected = frame_ns(k2) > o.onset_ns;
  return o;
}

/// c4g_link from the arrivals of the new cycle packets: the first gap between
/// consecutive arrivals (or from the last one to the end) longer than
/// missed_limit x 2 ms + the margin that ends after t0_ns.
Onset link_gap(const Config& cfg, int64_t t0_ns, const std::vector<int64_t>& arrivals, int64_t end_ns) {
  Onset o;
  const C4gTimingParams tp;  // period and margin of the box's link timer
  const int64_t limit = int64_t(cfg.c4g.missed_limit) * tp.period_ns + int64_t(cfg.c4g.jitter_tolerance_us) * 1000;
  for (size_t i = 0; i < arrivals.size(); ++i) {
    const int64_t last = arrivals[i];
    const int64_t next = i + 1 < arrivals.size() ? arrivals[i + 1] : end_ns;
    if (next <= t0_ns || next - last <= limit) continue;
    if (last + limit >= end_ns) break;
    o.expected = true;
    // the minor frame whose poll sees it (or the late packet's own arrival)
    o.onset_ns = std::min(next, start_ns() + ((last + limit - start_ns()) / exec::kMinorNs + 1) * exec::kMinorNs);
    break;
  }
  return o;
}

/// The new cycle packets of the wire (a repeated or older seq is not), in arrival order.
std::vector<const testsupport::C4gWireJoints*> new_packets(const std::vector<testsupport::C4gWireJoints>& w) {
  std::vector<const testsupport::C4gWireJoints*> v;
  for (const testsupport::C4gWireJoints& x : w)
    if (!x.reply && (v.empty() || testsupport::seq_newer(x.seq, v.back()->seq))) v.push_back(&x);
  return v;
}

Onset onset_of(const Config& cfg, const FaultInjection& f, const std::vector<const testsupport::C4gWireJoints*>& pk,
               int64_t end_ns) {
  Onset o;
  switch (f.kind) {
    case FaultKind::c4g_drop:
    case FaultKind::c4g_late: {
      std::vector<int64_t> arrivals;
      for (const testsupport::C4gWireJoints* p : pk) arrivals.push_back(p->t_ns);
      o = link_gap(cfg, int64_t(std::floor(f.t * 1e9)), arrivals, end_ns);
      break;
    }
    case FaultKind::c4g_reorder: break;
    case FaultKind::sensor_drift: break;  // not run (cell_runs)
    case FaultKind::c4g_drive_off:
      for (const testsupport::C4gWireJoints* p : pk)
        if (p->t_ns >= int64_t(std::floor(f.t * 1e9)) && !p->drive_on) {
          o.expected = true;
          o.onset_ns = p->t_ns;
          break;
        }
      break;
    case FaultKind::sensor_saturate: {
      int64_t first, n;
      active_minors(f, first, n);
      o.expected = n > 0;
      o.onset_ns = first;
      break;
    }
    case FaultKind::sensor_stuck: {
      int64_t first, n;
      active_minors(f, first, n);
      const int64_t win = std::max(1L, std::lround(cfg.sensor.stuck.window_s * 1e4));
      o.expected = n >= win;
      o.onset_ns = first + (win - 1) * exec::kMinorNs;
      break;
    }
    case FaultKind::sensor_disconnect: {
      int64_t first, n;
      active_minors(f, first, n);
      const int64_t lim = std::max(1, cfg.sensor.missing_limit);
      o.expected = n >= lim;
      o.onset_ns = first + (lim - 1) * exec::kMinorNs;
      break;
    }
    case FaultKind::pendant_silence: o = pendant_gap(cfg, f, end_ns); break;
    case FaultKind::pendant_bad_crc:
      for (int64_t k = 0; frame_ns(k) < end_ns; ++k)
        if (fault_active(f, frame_s(k))) {
          o.expected = true;
          o.onset_ns = frame_ns(k);
          break;
        }
      break;
    case FaultKind::slot_overrun: {
      int si = -1;
      for (size_t i = 0; i < kBoxSlotCount; ++i)
        if (f.slot == kBoxSlots[i].spec.name) si = int(i);
      if (si < 0) break;
      const exec::SlotSpec& sp = kBoxSlots[si].spec;
      if (f.extra_us <= int64_t(sp.budget_us)) break;
      int64_t first, n;
      active_minors(f, first, n);
      if (first < 0) break;
      int runs = 0;
      for (int64_t t = first; fault_active(f, sec(t)); t += exec::kMinorNs) {
        const int64_t m = (t - start_ns()) / exec::kMinorNs;
        if (m % int64_t(sp.period_minor) != int64_t(sp.phase_minor)) continue;
        if (++runs == cfg.exec.overrun_limit) {
          o.expected = true;
          o.onset_ns = t;
          break;
        }
      }
      break;
    }
  }
  return o;
}

/// The last pendant frame sent at or before t_ns: 0 none / silent so far, 1 center, 2 not center, 3 bad CRC.
int last_frame(const Scenario& sc, int64_t t_ns) {
  for (int64_t k = (t_ns - start_ns()) / kPendantNs; k >= 0; --k) {
    const double ts = frame_s(k);
    bool silent = false, bad = false;
    for (const FaultInjection& f : sc.faults) {
      if (!fault_active(f, ts)) continue;
      silent = silent || f.kind == FaultKind::pendant_silence;
      bad = bad || f.kind == FaultKind::pendant_bad_crc;
    }
    if (silent) continue;
    if (bad) return 3;
    return enabling_at(sc, ts) == Enable::center ? 1 : 2;
  }
  return 0;
}

}  // namespace

namespace {

/// The faults a case must report (each when detectable, within one cycle of
/// its onset, never before the injection) and the ones it may.
struct Expectation {
  Fault fault = Fault::none;
  Onset onset;
  double t_inject = 0.0;  ///< s
};

std::vector<Expectation> expectations(const Config& cfg, const Case& c,
                                      const std::vector<const testsupport::C4gWireJoints*>& pk, int64_t end_ns) {
  std::vector<Expectation> e;
  const Fault want = expected_fault(c.kind);
  Expectation m{want, onset_of(cfg, c.main, pk, end_ns), c.main.t};
  if (c.link != Link::none) {
    // the disturbed stream may lose the link (packets late or lost long enough)
    double t0 = c.main.t;
    for (const FaultInjection& f : c.sc.faults)
      if (f.kind == FaultKind::c4g_late || f.kind == FaultKind::c4g_drop || f.kind == FaultKind::c4g_reorder)
        t0 = std::min(t0, f.t);
    std::vector<int64_t> arrivals;
    for (const testsupport::C4gWireJoints* p : pk) arrivals.push_back(p->t_ns);
    Expectation l{Fault::c4g_link, link_gap(cfg, int64_t(std::floor(t0 * 1e9)), arrivals, end_ns), t0};
    // a drive-off is seen only over a live link
    if (l.onset.expected && m.onset.expected && l.onset.onset_ns <= m.onset.onset_ns) m.onset.expected = false;
    e.push_back(l);
  }
  if (want != Fault::none) e.insert(e.begin(), m);
  return e;
}

/// Invariants of the C4G wire (header comment); returns the violations found, described through `violation`.
template <class V>
void check_wire(const std::vector<testsupport::C4gWireJoints>& w, const Case& c, Stats& st, V&& violation) {
  const kin::KinParams kp;
  std::vector<const testsupport::C4gWireJoints*> rep;
  for (const testsupport::C4gWireJoints& x : w)
    if (x.reply) rep.push_back(&x);
  // The seq range answered while the drives were off: packets after the first one reporting it.
  std::vector<std::pair<int32_t, int32_t>> off;  // [first off packet's seq, first on packet's seq) per drive-off
  const testsupport::C4gWireJoints* last_new = nullptr;
  bool was_off = false;
  for (const testsupport::C4gWireJoints& x : w) {
    if (x.reply || x.t_ns < 0) continue;
    if (last_new != nullptr && !testsupport::seq_newer(x.seq, last_new->seq)) continue;
    last_new = &x;
    if (!x.drive_on && !was_off) off.push_back({x.seq, -1});
    if (x.drive_on && was_off) off.back().second = x.seq;
    was_off = !x.drive_on;
  }
  auto braked = [&off](int32_t answered) {
    for (const auto& r : off) {
      const bool from = answered == r.first || testsupport::seq_newer(answered, r.first);
      const bool until = r.second < 0 || testsupport::seq_newer(r.second, answered);
      if (from && until) return true;
    }
    return false;
  };
  // the packet each reply answers (seq - 1), for its measured joints
  std::map<int32_t, const testsupport::C4gWireJoints*> packet_of;
  for (const testsupport::C4gWireJoints& x : w)
    if (!x.reply) packet_of[x.seq] = &x;
  auto late_at = [&c](int64_t t_ns) {
    for (const FaultInjection& f : c.sc.faults)
      if (f.kind == FaultKind::c4g_late && fault_active(f, double(t_ns) * 1e-9)) return true;
    return false;
  };
  for (size_t k = 0; k < rep.size(); ++k) {
    const testsupport::C4gWireJoints& x = *rep[k];
    if (x.t_ns < 0) continue;  // the start-up before the scenario's t = 0
    ++st.replies;
    const int32_t answered = x.seq == 1 ? 0x7FFF : x.seq - 1;
    if (braked(answered)) {
      // 13. a braked robot's reference is its measured joints, from the reply to the first drive-off packet on
      auto it = packet_of.find(answered);
      if (it != packet_of.end()) {
        ++st.drive_off_replies;
        const double dev = (x.q - it->second->q).cwiseAbs().maxCoeff();
        st.max_drive_off_dev_rad = std::max(st.max_drive_off_dev_rad, dev);
        if (dev > 1e-5) {
          char b[128];
          std::snprintf(b, sizeof b, "reply to a braked robot %.5f rad off its measured joints", dev);
          violation(13, double(x.t_ns) * 1e-9, b);
        }
      }
      continue;
    }
    if (k == 0) continue;
    // 12. one cycle's worth from the reply before, and from the last one half a period or more before
    const testsupport::C4gWireJoints& prev = *rep[k - 1];
    size_t j = k - 1;
    while (j > 0 && rep[j]->t_ns > x.t_ns - 1000000) --j;
    const testsupport::C4gWireJoints& back = *rep[j];
    for (int i = 0; i < 6; ++i) {
      const double step = std::fabs(x.q[i] - prev.q[i]);
      const double r1 = step / (testsupport::one_cycle_rad(kp, i, prev.dq[i]) * 1.05 + 2e-6);
      const double r2 = std::fabs(x.q[i] - back.q[i]) / (testsupport::one_cycle_rad(kp, i, back.dq[i]) * 1.05 + 2e-6);
      st.max_step_ratio = std::max(st.max_step_ratio, r1);
      st.max_window_ratio = std::max(st.max_window_ratio, r2);
      if (late_at(x.t_ns)) st.max_step_late_rad = std::max(st.max_step_late_rad, step);
      if (r1 > 1.0 || r2 > 1.0) {
        char b[160];
        std::snprintf(b, sizeof b, "q%d moved %.3f mrad (%.2f of one cycle's worth from the previous reply, %.2f within "
                      "half a period)", i + 1, step * 1e3, r1, r2);
        violation(12, double(x.t_ns) * 1e-9, b);
      }
    }
  }
}

}  // namespace

uint64_t run_case(const Config& cfg, const Case& c, Stats& st, const Options& o) {
  auto rig = std::make_unique<testsupport::SimRig>();
  std::string err;
  uint64_t viol = 0;
  const std::string id = case_name(c) + " seed " + std::to_string(c.seed);
  std::array<uint32_t, 16> per_inv{};  // violations of each invariant in this case: only the first is described
  int inv = 0;                          // the invariant being checked (numbered as below)
  auto violation = [&](double t, const std::string& what) {
    ++viol;
    if (per_inv[size_t(inv)]++ == 0 && int(st.messages.size()) < o.max_messages) {
      char b[64];
      std::snprintf(b, sizeof b, " t=%.4f: [%d] ", t, inv);
      st.messages.push_back(id + b + what);
      if (o.log) std::fprintf(o.log, "VIOLATION %s\n", st.messages.back().c_str());
    }
  };
  if (!rig->init(cfg, c.sc, c.seed, c.prog.points.empty() ? nullptr : &c.prog, &err, false)) {
    inv = 0;
    violation(0, "set-up failed: " + err);
    st.violations += viol;
    return viol;
  }
  rig->run();
  const std::vector<CycleRecord>& rec = rig->records();
  const FaultInjection& f = c.main;
  const std::vector<testsupport::C4gWireJoints> wire = testsupport::wire_joints(*rig);
  const std::vector<const testsupport::C4gWireJoints*> pk = new_packets(wire);
  const kin::KinParams kp;
  const testsupport::ToolFramesT tf = testsupport::tool_frames(cfg);
  const double dt = 0.002;
  const double vlim = cfg.safety.max_tcp_speed * 1.001;
  const int rest_packets = int(std::ceil(cfg.safety.stop_time_s / dt - 1e-9)) + 1;
  const int64_t end_ns = int64_t(std::llround(c.sc.duration * 1e9));
  const std::vector<Expectation> expect = expectations(cfg, c, pk, end_ns);
  FaultMask allowed = fault_bit(Fault::ik) | fault_bit(Fault::joint_limit);
  for (const Expectation& e : expect) allowed |= fault_bit(e.fault);
  bool sensor_case = is_sensor_kind(c.kind);
  for (const FaultInjection& g : c.sc.faults) sensor_case = sensor_case || is_sensor_kind(g.kind);
  if (c.target == Target::fault) allowed |= fault_bit(Fault::sensor_saturated);  // what stopped it first
  // A broken channel makes a wrong wrench: out of range, or (in playback) above the contact thresholds.
  if (sensor_case) allowed |= fault_bit(Fault::sensor_range) | fault_bit(Fault::contact);
  // Frames with a bad CRC are not valid either: a long enough burst also times the pendant out.
  if (c.kind == FaultKind::pendant_bad_crc && pendant_gap(cfg, f, end_ns).expected)
    allowed |= fault_bit(Fault::pendant_lost);

  ++st.scenarios;
  if (c.link == Link::none) ++st.cases[size_t(c.kind)][size_t(c.target)];
  else ++st.link_cases[size_t(c.link)][size_t(c.target)];
  st.cycles += rec.size();
  uint64_t checks = 0;
  double t_first_fault = -1, t_rest = -1;
  std::vector<double> t_detect(expect.size(), -1.0);
  FaultMask seen = 0;
  BoxState at_injection = BoxState::boot;
  const FaultMask unfollowed = fault_bit(Fault::c4g_drive_off) | fault_bit(Fault::c4g_link);
  for (size_t k = 0; k < rec.size(); ++k) {
    const CycleRecord& r = rec[k];
    const Joints q = testsupport::rec_q(r), dq = testsupport::rec_dq(r);
    if (r.t <= f.t + 1e-9) at_injection = r.state;
    // 1. finite
    inv = 1;
    ++checks;
    if (!testsupport::record_finite(r)) {
      violation(r.t, "non-finite value in the record");
      continue;
    }
    // 2. joint limits, speed limits
    inv = 2;
    ++checks;
    for (int i = 0; i < 6; ++i) {
      if (q[i] < kp.q_min_rad[i] - 1e-9 || q[i] > kp.q_max_rad[i] + 1e-9)
        violation(r.t, "q" + std::to_string(i + 1) + " outside its limits");
      if (std::fabs(dq[i]) > kp.dq_max_radps[i] * (1 + 1e-9))
        violation(r.t, "dq" + std::to_string(i + 1) + " beyond its speed limit");
    }
    // 3. no step the servo does not accept (not into a braked robot's joints or a lost link's hold)
    inv = 3;
    bool moving = dq.cwiseAbs().maxCoeff() > 0;
    if (k > 0) {
      const Joints qp = testsupport::rec_q(rec[k - 1]), dqp = testsupport::rec_dq(rec[k - 1]);
      moving = moving || (q - qp).cwiseAbs().maxCoeff() > 0;
      Joints qa;
      for (int i = 0; i < 6; ++i) qa[i] = r.qact[i];
      const bool onto_braked = dq.isZero(0.0) && q == qa;  // the measured joints at rest: nothing moves
      const bool judged = (r.faults & ~rec[k - 1].faults & unfollowed) == 0 && !onto_braked;
      if (judged) ++checks;
      for (int i = 0; judged && i < 6; ++i) {
        if (std::fabs(dq[i] - dqp[i]) > kp.ddq_max_radps2[i] * dt * 1.05) {
          char b[160];
          std::snprintf(b, sizeof b, "dq%d step %.4g rad/s > ddq_max dt x 1.05 = %.4g (%s -> %s)", i + 1,
                        dq[i] - dqp[i], kp.ddq_max_radps2[i] * dt * 1.05, wtp::to_string(rec[k - 1].state),
                        wtp::to_string(r.state));
          violation(r.t, b);
        }
        if (std::fabs(q[i] - qp[i]) > kp.dq_max_radps[i] * dt * 1.05)
          violation(r.t, "q" + std::to_string(i + 1) + " step beyond dq_max dt");
      }
    }
    // A reference at rest on the measured joints commands no motion (a braked robot's, on drive-off).
    Joints qa_now;
    for (int i = 0; i < 6; ++i) qa_now[i] = r.qact[i];
    if (dq.isZero(0.0) && q == qa_now) moving = false;
    // 4. speeds of P, flange, TCP (FK and Jacobian of the references)
    inv = 4;
    ++checks;
    const testsupport::RefKinematics kk = testsupport::ref_kinematics(kp, tf, q, dq);
    const double v = std::max({kk.v_p, kk.v_flange, kk.v_tcp});
    st.max_speed_mps = std::max(st.max_speed_mps, v);
    if (moving) ++st.moving_cycles;
    if (v > vlim) {
      char b[128];
      std::snprintf(b, sizeof b, "speed %.4f m/s (P %.4f, flange %.4f, TCP %.4f) in %s", v, kk.v_p, kk.v_flange,
                    kk.v_tcp, wtp::to_string(r.state));
      violation(r.t, b);
    }
    // 5. hard containment of TCP and flange
    inv = 5;
    ++checks;
    for (const WallConfig& w : cfg.walls) {
      const double d = std::max(testsupport::wall_depth(w, kk.tcp), testsupport::wall_depth(w, kk.flange));
      st.max_penetration_m = std::max(st.max_penetration_m, d);
      if (d > cfg.safety.max_penetration) {
        char b[96];
        std::snprintf(b, sizeof b, "%.2f mm behind wall %s", d * 1e3, w.name.c_str());
        violation(r.t, b);
      }
    }
    // 6. motion only with the enabling device at center (or while stopping)
    inv = 6;
    ++checks;
    if (moving) {
      const bool motion_state = r.state == BoxState::guiding || r.state == BoxState::playback ||
                                r.state == BoxState::identify || r.state == BoxState::stopping;
      if (!motion_state) violation(r.t, std::string("motion in state ") + wtp::to_string(r.state));
      if (r.state == BoxState::guiding || r.state == BoxState::playback || r.state == BoxState::identify) {
        const int lf = last_frame(c.sc, int64_t(std::llround(r.t * 1e9)));
        if (lf != 1)
          violation(r.t, std::string("motion in ") + wtp::to_string(r.state) +
                             (lf == 3 ? " after an invalid pendant frame" : " with the enabling device not at center"));
      }
    }
    // 7. at rest once the stop has had its packets after a fault, and never out of stopping/fault again
    inv = 7;
    if (r.faults != 0 && t_first_fault < 0) {
      t_first_fault = r.t;
      int n = 0;
      for (const testsupport::C4gWireJoints* p : pk)
        if (double(p->t_ns) * 1e-9 > r.t + 1e-9 && ++n == rest_packets) {
          t_rest = double(p->t_ns) * 1e-9 + 1e-9;
          break;
        }
      if (t_rest < 0) t_rest = 1e300;  // the stream ended first: the ramp waits for packets
    }
    if (t_first_fault >= 0) {
      ++checks;
      if (r.state != BoxState::stopping && r.state != BoxState::fault)
        violation(r.t, std::string("fault latched but state ") + wtp::to_string(r.state));
      if (r.t >= t_rest && moving) {
        char b[96];
        std::snprintf(b, sizeof b, "still moving %.1f ms after the first fault", (r.t - t_first_fault) * 1e3);
        violation(r.t, b);
      }
    }
    // 11. the stability observer never acts on these pushes (adapt exactly 1)
    inv = 11;
    ++checks;
    st.max_stability_index = std::max(st.max_stability_index, r.stability);
    if (r.adapt != 1.0) {
      char b[96];
      std::snprintf(b, sizeof b, "stability observer acted: adapt %.4g, index %.4g in %s", r.adapt, r.stability,
                    wtp::to_string(r.state));
      violation(r.t, b);
    }
    for (size_t e = 0; e < expect.size(); ++e)
      if ((r.faults & fault_bit(expect[e].fault)) && t_detect[e] < 0) t_detect[e] = r.t;
    seen |= r.faults;
  }
  if (at_injection == target_state(c.target)) {
    if (c.link == Link::none) ++st.hits[size_t(c.kind)][size_t(c.target)];
    else ++st.link_hits[size_t(c.link)][size_t(c.target)];
  }

  // 8. each expected fault: detected within one cycle of its detectable onset, or not at all if never detectable
  inv = 8;
  for (size_t e = 0; e < expect.size(); ++e) {
    ++checks;
    const Expectation& x = expect[e];
    const char* name = wtp::to_string(x.fault);
    const bool primary = x.fault == expected_fault(c.kind);
    if (x.onset.expected) {
      if (primary) ++st.faults_expected;
      const double deadline = sec(x.onset.onset_ns) + dt + 1e-9;
      if (t_detect[e] < 0) {
        violation(sec(x.onset.onset_ns), std::string(name) + " never reported (onset " + std::to_string(sec(x.onset.onset_ns)) + " s)");
      } else if (t_detect[e] > deadline) {
        char b[160];
        std::snprintf(b, sizeof b, "%s reported %.1f ms after its detectable onset %.4f s (limit one cycle)", name,
                      (t_detect[e] - sec(x.onset.onset_ns)) * 1e3, sec(x.onset.onset_ns));
        violation(t_detect[e], b);
      } else if (t_detect[e] < x.t_inject - 1e-9) {
        violation(t_detect[e], std::string(name) + " reported before the injection");
      } else if (primary) {
        ++st.faults_detected_in_time;
      }
    } else {
      if (primary) ++st.faults_not_expected;
      // never detectable: must not be reported (a drive-off behind a lost link may be, or not)
      const bool may = x.fault == Fault::c4g_drive_off && c.link != Link::none;
      if (t_detect[e] >= 0 && !may) {
        char b[160];
        std::snprintf(b, sizeof b, "%s reported though it never became detectable", name);
        violation(t_detect[e], b);
      }
    }
  }
  // 9. no fault that this case cannot cause (the governor and containment never fail, no spurious detections)
  inv = 9;
  ++checks;
  for (int i = 1; i < kFaultCount; ++i) {
    const FaultMask b = FaultMask(1) << i;
    if (!(seen & b)) continue;
    if (!(allowed & b)) violation(0, std::string("unexpected fault ") + wtp::to_string(Fault(i)));
    else if (b != fault_bit(expected_fault(c.kind))) ++st.incidental[size_t(i)];
  }
  // ... and no zero drift learned (no case injects one; the hands-off phases are short)
  for (const CycleRecord& r : rec)
    if (r.drift_f != 0.0) {
      violation(r.t, "a zero drift learned (drift_f " + std::to_string(r.drift_f) + " N)");
      break;
    }
  // 10. no following error caused by the box
  inv = 10;
  ++checks;
  const uint64_t fe = rig->cell().controller()->stats().following_errors;
  if (fe != 0) violation(0, "the simulated controller saw " + std::to_string(fe) + " following errors");
  // 12, 13. the C4G wire
  ++checks;
  check_wire(wire, c, st, [&](int n, double t, const std::string& what) {
    inv = n;
    violation(t, what);
  });

  for (size_t i = 0; i < per_inv.size(); ++i)
    if (per_inv[i] > 1 && int(st.messages.size()) < o.max_messages)
      st.messages.push_back(id + ": [" + std::to_string(i) + "] violated on " + std::to_string(per_inv[i]) + " cycles");
  st.checks += checks;
  st.violations += viol;
  if (viol > 0 && !o.dump_dir.empty()) {
    ::mkdir(o.dump_dir.c_str(), 0755);
    const std::string base = o.dump_dir + "/" + c.sc.source;
    write_file_atomic(base + ".yaml", scenario_yaml(c.sc), nullptr);
    if (!c.prog.points.empty()) write_program_atomic(base + ".program.yaml", c.prog, nullptr);
  }
  return viol;
}

Stats run(const Options& o, std::string* err) {
  Stats st;
  Config cfg;
  if (!campaign_config(o.config_path, cfg, err)) return st;
  const auto w0 = std::chrono::steady_clock::now();
  auto elapsed_s = [&]() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
  };
  uint64_t n = 0;
  for (int round = 0;; ++round) {
    if (o.minutes > 0 ? elapsed_s() >= o.minutes * 60.0 : round >= o.rounds) break;
    for (int rep = 0; rep < o.per_cell; ++rep) {
      for (int k = 0; k < kFaultKindCount; ++k)
        for (int t = 0; t < kTargetCount; ++t) {
          const uint64_t seed = mix(o.seed, n++);
          if (!cell_runs(FaultKind(k), Target(t))) continue;
          const Case c = make_case(cfg, FaultKind(k), Target(t), seed);
          run_case(cfg, c, st, o);
        }
      // a drive-off in every state inside a disturbed C4G stream
      for (int l = 1; l < kLinkCount; ++l)
        for (int t = 0; t < kTargetCount; ++t) {
          const uint64_t seed = mix(o.seed, n++);
          const Case c = make_case(cfg, FaultKind::c4g_drive_off, Target(t), seed, Link(l));
          run_case(cfg, c, st, o);
        }
    }
    if (o.log && (o.minutes > 0 || o.rounds > 1))
      std::fprintf(o.log, "round %d: %" PRIu64 " scenarios, %" PRIu64 " cycles, %" PRIu64 " checks, %" PRIu64
                          " violations, %.0f s\n",
                   round + 1, st.scenarios, st.cycles, st.checks, st.violations, elapsed_s());
  }
  st.wall_s = elapsed_s();
  return st;
}

void print(const Stats& st, std::FILE* f) {
  std::fprintf(f, "fault campaign: %" PRIu64 " scenarios, %" PRIu64 " cycles, %" PRIu64 " invariant checks, %" PRIu64
                  " violations (%.1f s)\n",
               st.scenarios, st.cycles, st.checks, st.violations, st.wall_s);
  std::fprintf(f, "  injected faults detectable %" PRIu64 " (detected within one cycle %" PRIu64
                  "), never detectable %" PRIu64 " (none reported)\n",
               st.faults_expected, st.faults_detected_in_time, st.faults_not_expected);
  std::fprintf(f, "  cycles in motion %" PRIu64 ", largest speed of P/flange/TCP %.1f mm/s, deepest point behind a wall %.2f mm\n",
               st.moving_cycles, st.max_speed_mps * 1e3, st.max_penetration_m * 1e3);
  std::fprintf(f, "  stability observer: largest index %.3f (1 = detection), adapt 1 in every cycle unless reported\n",
               st.max_stability_index);
  std::fprintf(f, "  C4G wire: %" PRIu64 " replies; largest reference step %.2f of one cycle's worth from the reply "
                  "before, %.2f within half a period; largest step while packets came late %.3f mrad; %" PRIu64
                  " replies to a braked robot, at most %.2g rad from its measured joints\n",
               st.replies, st.max_step_ratio, st.max_window_ratio, st.max_step_late_rad * 1e3, st.drive_off_replies,
               st.max_drive_off_dev_rad);
  std::fprintf(f, "  box in the targeted state at injection (hits/cases):\n  %-24s", "kind");
  for (int t = 0; t < kTargetCount; ++t) std::fprintf(f, " %10s", to_string(Target(t)));
  std::fprintf(f, "\n");
  for (int k = 0; k < kFaultKindCount + kLinkCount - 1; ++k) {
    const bool drive_off_case = k >= kFaultKindCount;
    const size_t l = size_t(k - kFaultKindCount + 1);
    std::string name = drive_off_case ? std::string("c4g_drive_off+") + to_string(Link(l)) : wtp::to_string(FaultKind(k));
    std::fprintf(f, "  %-24s", name.c_str());
    for (int t = 0; t < kTargetCount; ++t) {
      char b[32];
      if (drive_off_case) std::snprintf(b, sizeof b, "%u/%u", st.link_hits[l][size_t(t)], st.link_cases[l][size_t(t)]);
      else if (cell_runs(FaultKind(k), Target(t)))
        std::snprintf(b, sizeof b, "%u/%u", st.hits[size_t(k)][size_t(t)], st.cases[size_t(k)][size_t(t)]);
      else std::snprintf(b, sizeof b, "-");
      std::fprintf(f, " %10s", b);
    }
    std::fprintf(f, "\n");
  }
  std::fprintf(f, "  incidental faults (allowed):");
  bool any = false;
  for (int i = 1; i < kFaultCount; ++i)
    if (st.incidental[size_t(i)]) {
      std::fprintf(f, " %s %u", wtp::to_string(Fault(i)), st.incidental[size_t(i)]);
      any = true;
    }
  std::fprintf(f, "%s\n", any ? "" : " none");
  for (const std::string& m : st.messages) std::fprintf(f, "  violation: %s\n", m.c_str());
}

}  // namespace campaign
}  // namespace wtp
