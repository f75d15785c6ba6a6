// The closed-loop experiments of the stability observer and of the paper's
// variable damping, on the simulated cell with the hand (README, "The hand",
// "Stability observer", "Variable damping with a hand"): one cell of the
// stability map (a stiff grip on a virtual tool of a given mass, observer off
// or on) and one run of the damping experiment (a hand with tremor through
// five targets). Shared by tests/integration/test_stability_loop.cpp and
// build/stability_map (tests/tools/stability_map.cpp). Test-only
// code: it may allocate.
#pragma once
#include <string>
#include <vector>

#include "wtp/config/config.hpp"
#include "wtp/kin/kin.hpp"
#include "wtp/box/runlog.hpp"
#include "wtp/config/scenario.hpp"
#include "wtp/math/types.hpp"

namespace wtp {
namespace lab {

/// The scenarios' start pose: flange down at (0.797, 0, 1.075).
Joints start_joints();
/// P for joints q (world, m) with the configuration's tool frames.
Vec3 grasp_point(const Config& cfg, const Joints& q);
/// TCP for joints q (world, m).
Vec3 tcp_point(const Config& cfg, const Joints& q);
/// Actual joints of a record.
Joints actual_joints(const CycleRecord& r);

// ---------------------------------------------------------------- the map

/// The hand of a map cell: README's example hand (2 kg, 40 N s/m per axis)
/// with grip stiffness K (N/m) on every axis, no tremor.
HandSpec grip_hand(double stiffness_npm);
/// A map cell's scenario: device at center at 0.3 s (the hand grips there),
/// intent 10 mm along +x by 0.8 s, then held to duration_s; sensor noise
/// 0.05 N / 0.002 N m as in the paper's scenarios.
Scenario grip_scenario(const Config& cfg, double stiffness_npm, double duration_s);

/// Oscillation left in a window of records: RMS of the operator force (N)
/// and of P's actual position (mm) about their least-squares lines over the
/// window (a slow drift towards rest is not an oscillation).
struct Residual {
  double force_n = 0.0;
  double pos_mm = 0.0;
};
Residual residual(const Config& cfg, const std::vector<CycleRecord>& rec, double t0_s, double t1_s);

/// Stable: no fault, and the force oscillation of the last second is below
/// kStableForceN or has fallen under kDecayRatio of the second before (a
/// transient still dying out is not an instability).
constexpr double kStableForceN = 0.5;
constexpr double kDecayRatio = 0.8;

/// One cell of the map.
struct CellResult {
  double mass_kg = 0, stiffness_npm = 0;
  bool observer = false;
  bool stable = false;
  bool fault = false;
  std::string fault_name = "none";  ///< first fault latched, "none"
  Residual last{}, before{};        ///< last second, the second before
  double adapt_max = 1, adapt_end = 1, index_max = 0;
  double t_onset_s = -1;   ///< first cycle with the 15 Hz high-passed force above kOnsetN (-1 never)
  double t_detect_s = -1;  ///< first cycle with adapt > 1 (-1 never)
  double band_peak_n = 0;  ///< largest high-passed force magnitude, N
};
constexpr double kOnsetN = 1.0;

/// Runs one cell: the base configuration with virtual_tool.mass = mass_kg
/// and the observer on or off, the grip scenario, the box as deployed.
/// False with err when the set-up fails.
bool run_grip(const Config& base, double mass_kg, double stiffness_npm, bool observer, double duration_s,
              CellResult& out, std::string* err, std::vector<CycleRecord>* records = nullptr);

// ---------------------------------------------------------------- voluntary steps

/// A voluntary step of the operator's force at P (a wrench list, no hand):
/// from rest, the device at center at 0.3 s; a hard push is a step up to
/// force_n at kStepS held kStepHoldS then let go slowly (over kStepEaseS);
/// an abrupt release is the same force reached slowly (over kStepEaseS, ending
/// at kStepS) and let go at once after kStepHoldS. "At once" is one control
/// cycle. Sensor noise as in the map's cells.
enum class StepKind : uint8_t { push = 0, release };
Scenario step_scenario(const Vec3& force_n, StepKind kind, double duration_s);
constexpr double kStepS = 1.0, kStepHoldS = 0.4, kStepEaseS = 0.5;

/// What the observer did during a step run.
struct StepResult {
  double adapt_max = 1;      ///< largest adapt
  double adapt_above_s = 0;  ///< total time with adapt > 1, s
  double index_max = 0;      ///< largest index
  double moved_m = 0;        ///< largest distance of P from its start (the push really moved the tool)
  bool fault = false;
};
/// Runs the step scenario on the base configuration with virtual_tool.mass = mass_kg.
bool run_step(const Config& base, double mass_kg, const Vec3& force_n, StepKind kind, double duration_s,
              StepResult& out, std::string* err);

// ---------------------------------------------------------------- the damping experiment

/// The friction laws compared: constant at d_min, constant at d_max, eq (8) between them.
enum class DampingLaw : uint8_t { d_min = 0, d_max, variable };
const char* to_string(DampingLaw l);
/// The base configuration with that law (variable_damping's d_min / d_max as the constants).
Config damping_config(const Config& base, DampingLaw law);

/// The hand of the damping experiment: README's example hand (2 kg,
/// 800 N/m, 40 N s/m) with a 0.5 N, 9 Hz tremor.
HandSpec tremor_hand();
/// Five targets 0.2 m apart from P's start (+y, +x, -y, -y, -x), each
/// reached in kMoveS by minimum jerk and held for kHoldS; the hand grips at 0.3 s.
Scenario targets_scenario(const Config& cfg, const HandSpec& hand);
constexpr double kMoveS = 2.0, kHoldS = 2.0, kGripS = 0.3;
constexpr int kTargets = 5;

/// What the damping experiment measures.
struct DampingResult {
  DampingLaw law = DampingLaw::variable;
  double hold_jitter_mm = 0;  ///< RMS of the actual TCP about its mean, last second of every hold
  double settle_mean_s = 0;   ///< mean time from a target's t until P stays within 1 mm of it
  double settle_max_s = 0;    ///< the longest of them
  int unsettled = 0;          ///< holds that ended more than 1 mm away
  double effort_ns = 0;       ///< integral of |f| over the five moves (box's operator force estimate), N s
  double peak_speed_mps = 0;  ///< largest TCP speed of the references
  double adapt_max = 1;       ///< largest observer factor (1 = never acted)
  bool fault = false;
};
bool run_damping(const Config& base, DampingLaw law, DampingResult& out, std::string* err,
                 std::vector<CycleRecord>* records = nullptr);

}  // namespace lab
}  // namespace wtp
