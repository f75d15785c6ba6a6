// Layer 3: the simulated cell — sensor physics, the C4G controller (its own
// codec and servo dynamics), the enabling device / pendant on a simulated CAN
// bus, and the operator of a scenario. It talks to the box only through the
// port interfaces of include/wtp/ports/ports.hpp and the wire formats of README.md
// ("C4G open exchange", "CAN"); its one hook into the executive is the narrow
// SlotOverrunInjector of the scenario's `slot_overrun` faults.
//
// On a bench with some real parts (board: {sensor: sim, c4g: udp, ...}) the
// cell simulates only what is not real: with a real controller it wraps that
// controller's port (the scenario's link faults still apply) and its sensor
// takes the robot's joints from what the controller reports on the wire.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "wtp/sim/c4g_sim.hpp"
#include "wtp/ports/can_ports.hpp"
#include "wtp/config/config.hpp"
#include "wtp/sim/hand.hpp"
#include "wtp/kin/kin.hpp"
#include "wtp/ports/ports.hpp"
#include "wtp/config/scenario.hpp"
#include "wtp/sim/sensor.hpp"

namespace wtp {

/// The C4G side as the box sees it, with the scenario's link faults
/// (c4g_drop: packets lost; c4g_late: packets delivered delay_us late;
/// c4g_reorder: packets swapped in pairs, the second delivered first and the
/// first right after it). Wraps the simulated controller's port or a real one.
class ScenarioC4gPort final : public C4gPort {
 public:
  /// origin_ns: executive time of the scenario's t = 0.
  ScenarioC4gPort(C4gPort& inner, const Scenario& sc, int64_t origin_ns);
  /// Executive time of the minor frame about to run (held packets are released by it).
  void set_now_ns(int64_t t_ns) { now_ns_ = t_ns; }
  int receive(C4gDatagram& out) override;
  bool wait_readable(int64_t deadline_ns) override;
  bool send(const uint8_t* buf, int len, uint32_t a, uint16_t p, int64_t& sent_ns) override {
    return inner_.send(buf, len, a, p, sent_ns);
  }
  uint64_t foreign_dropped() const override { return inner_.foreign_dropped(); }
  uint64_t overflow_dropped() const override { return inner_.overflow_dropped(); }
  uint64_t dropped() const { return dropped_; }  ///< packets lost by c4g_drop
  uint64_t delayed() const { return delayed_; }  ///< packets held back by c4g_late
  uint64_t reordered() const { return reordered_; }  ///< packets delivered after their successor (c4g_reorder)

 private:
  static constexpr int kHeld = 8;
  C4gPort& inner_;
  const Scenario& sc_;
  int64_t origin_ns_ = 0, now_ns_ = 0;
  std::array<C4gDatagram, kHeld> held_{};
  int held_n_ = 0;
  uint64_t dropped_ = 0, delayed_ = 0, reordered_ = 0;
  C4gDatagram tmp_{};
  C4gDatagram swap_{};     // c4g_reorder: the packet that follows its successor
  bool swap_have_ = false;
};

/// Which parts of the cell are simulated.
struct SimCellOptions {
  C4gPort* real_c4g = nullptr;    ///< a real controller's port; nullptr: the controller is simulated
  bool simulate_pendant = true;   ///< false: pendant frames come from outside (scripts/pendant.py)
  int64_t origin_ns = 0;          ///< executive time of the scenario's t = 0 (real controller only)
};

/// Robot joints for the sensor physics: fills q (rad), false when unknown yet.
using JointSource = bool (*)(void* ctx, Joints& q);

/// Everything outside the box, advanced in lock-step with the executive.
class SimCell {
 public:
  /// Start-up of the simulated controller before t = 0 (README, "Scenario
  /// files"): 9 sync + init + 2 sync packets at 2 ms, then a few cycle
  /// packets, so that at t = 0 the link is up and the box is in drive_off.
  static constexpr int64_t kHandshakeNs = 14 * 2000000;

  /// cfg: the box configuration (sensor calibration, tool) the physics uses;
  /// c4g: the simulated controller's parameters; sc: the scenario (kept by reference).
  bool init(const Config& cfg, const C4gSimConfig& c4g, const Scenario& sc, uint64_t seed,
            const SimCellOptions& opt, std::string* err);
  /// The box's ports (sensor, C4G with the scenario's faults, the box side of the simulated bus).
  BoxPorts ports();
  /// Brings the cell to executive time t_ns (before that minor frame's slots
  /// run): operator, sensor sample, pendant frames, injected faults.
  void advance_to(int64_t t_ns);
  /// The first executive time (negative with a simulated controller: the
  /// handshake runs before t = 0; the origin with a real one).
  int64_t start_ns() const { return real_c4g_ ? origin_ns_ : -kHandshakeNs; }
  /// Where `slot_overrun` faults go (nullptr: they are not injected).
  void set_overrun_injector(SlotOverrunInjector* inj) { injector_ = inj; }
  /// Replaces where the sensor physics takes the robot's joints from
  /// (default: the simulated controller's servo output, or what a real
  /// controller reports on the wire).
  void set_joint_source(JointSource fn, void* ctx) {
    joints_fn_ = fn;
    joints_ctx_ = ctx;
  }
  /// The pendant side of the simulated bus (frames from / to the box).
  SimCanBus& bus() { return bus_; }
  /// The simulated controller (nullptr with a real one).
  const C4gSimController* controller() const { return ctrl_.get(); }
  const ScenarioC4gPort& c4g_port() const { return *port_; }
  /// The operator's hand of a `model: hand` scenario (its last force, intent, grip).
  const HandSim& hand() const { return hand_; }
  /// The surfaces' normal reaction on the TCP at the last advance, N (>= 0; 0 without surfaces).
  double contact_normal_n() const { return contact_normal_n_; }
  uint32_t heartbeats_seen() const { return heartbeats_; }
  uint32_t emcy_seen() const { return emcy_; }
  uint32_t diag_frames_seen() const { return diag_; }

 private:
  static bool default_joints(void* ctx, Joints& q);
  void pendant_frame(double t_s);
  void apply_faults(double t_s);
  Vec3 hand_step(double t_s, const Joints& q);
  Vec6 contact_step(double t_s, const Joints& q);

  const Scenario* sc_ = nullptr;
  kin::KinParams kin_{};
  Pose flange_T_S_{};
  Joints q_S_ = Joints::Zero();  // joints of the cached sensor orientation
  Mat3 R_S_ = Mat3::Identity();
  bool have_S_ = false;
  SimSensorPort sensor_;
  std::unique_ptr<C4gSimController> ctrl_;
  std::unique_ptr<C4gSimPort> sim_port_;
  C4gPort* real_c4g_ = nullptr;
  C4gWireTap tap_;
  std::unique_ptr<C4gTapPort> tap_port_;
  std::unique_ptr<ScenarioC4gPort> port_;
  SimCanBus bus_;
  bool simulate_pendant_ = true;
  int64_t origin_ns_ = 0;
  uint8_t counter_ = 0;
  int64_t next_pendant_ns_ = 0;
  std::array<bool, 16> fault_on_{};
  SlotOverrunInjector* injector_ = nullptr;
  JointSource joints_fn_ = nullptr;
  void* joints_ctx_ = nullptr;
  Joints q_init_ = Joints::Zero();
  // the closed-loop hand (scenario `operator: {model: hand}`)
  HandSim hand_;
  Pose flange_T_P_{};
  Mat6 J_prev_ = Mat6::Zero();
  double t_hand_prev_ = 0.0;
  bool have_J_prev_ = false;
  Joints q_hand_prev_ = Joints::Zero();
  // the scenario's surfaces: the TCP in the flange, its last contact
  Pose flange_T_tcp_{};
  Joints q_contact_prev_ = Joints::Zero();
  double t_contact_prev_ = 0.0;
  bool have_contact_prev_ = false;
  double contact_normal_n_ = 0.0;
  uint32_t heartbeats_ = 0, emcy_ = 0, diag_ = 0;
  uint8_t node_id_ = 0x10;
};

}  // namespace wtp
