// Layer 3: the simulated cell — sensor physics, the C4G controller (its own
// codec and servo dynamics), the enabling device / pendant on a simulated CAN
// bus, and the operator of a scenario. It talks to the box only through the
// port interfaces and the contract's wire formats.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "wtp/box.hpp"
#include "wtp/c4g_sim.hpp"
#include "wtp/can_ports.hpp"
#include "wtp/config.hpp"
#include "wtp/exec.hpp"
#include "wtp/kin.hpp"
#include "wtp/scenario.hpp"
#include "wtp/sensor_sim.hpp"

namespace wtp {

/// The C4G side as the box sees it, with the scenario's link faults
/// (c4g_drop: packets lost; c4g_late: packets delivered delay_us late).
class ScenarioC4gPort final : public C4gPort {
 public:
  ScenarioC4gPort(C4gSimPort& inner, const Scenario& sc, double t_offset_s);
  int receive(uint8_t* buf, int cap, int64_t deadline_ns) override;
  bool send(const uint8_t* buf, int len) override { return inner_.send(buf, len); }
  uint64_t foreign_dropped() const override { return 0; }
  uint64_t dropped() const { return dropped_; }
  uint64_t delayed() const { return delayed_; }

 private:
  struct Held {
    int64_t at_ns = 0;
    int len = 0;
    std::array<uint8_t, 1500> b{};
  };
  C4gSimPort& inner_;
  const Scenario& sc_;
  double t_offset_s_;
  static constexpr int kHeld = 8;
  std::array<Held, kHeld> held_{};
  int held_n_ = 0;
  uint64_t dropped_ = 0, delayed_ = 0;
  uint8_t tmp_[1500] = {};
};

/// Everything outside the box, advanced in lock-step with the executive.
class SimCell {
 public:
  /// Start-up of the simulated controller before t = 0 (CONTRACT section 3):
  /// 9 sync + init + 2 sync packets at 2 ms, then a few cycle packets, so that
  /// at t = 0 the link is up and the box is in drive_off.
  static constexpr int64_t kHandshakeNs = 14 * 2000000;

  /// cfg: the box configuration (sensor calibration, tool) the physics uses;
  /// c4g: the simulated controller's file; sc: the scenario (kept by reference).
  bool init(const Config& cfg, const C4gSimConfig& c4g, const Scenario& sc, uint64_t seed, std::string* err);
  /// The box's ports.
  BoxPorts ports();
  /// Brings the cell to executive time t_ns (before that minor frame's slots
  /// run): operator, sensor sample, pendant frames, injected faults.
  void advance_to(int64_t t_ns, exec::ExecutiveCore* ex);
  /// The first executive time (negative: the handshake runs before t = 0).
  int64_t start_ns() const { return -kHandshakeNs; }
  /// Operator input from outside (wtp run with the pendant tool): when true the
  /// scenario no longer drives the enabling device and buttons.
  void set_external_pendant(bool on) { external_pendant_ = on; }
  /// The pendant side of the simulated bus (frames from / to the box).
  SimCanBus& bus() { return bus_; }
  const C4gSimController& controller() const { return *ctrl_; }
  const ScenarioC4gPort& c4g_port() const { return *port_; }
  uint32_t heartbeats_seen() const { return heartbeats_; }
  uint32_t emcy_seen() const { return emcy_; }
  uint32_t diag_frames_seen() const { return diag_; }

 private:
  void pendant_frame(double t_s);
  void apply_faults(double t_s, exec::ExecutiveCore* ex);

  const Scenario* sc_ = nullptr;
  kin::KinParams kin_{};
  Pose flange_T_S_{};
  Joints q_S_ = Joints::Zero();  // joints of the cached sensor orientation
  Mat3 R_S_ = Mat3::Identity();
  bool have_S_ = false;
  SimSensorPort sensor_;
  std::unique_ptr<C4gSimController> ctrl_;
  std::unique_ptr<C4gSimPort> sim_port_;
  std::unique_ptr<ScenarioC4gPort> port_;
  SimCanBus bus_;
  bool external_pendant_ = false;
  uint8_t counter_ = 0;
  int64_t next_pendant_ns_ = 0;
  std::array<bool, 16> fault_on_{};
  uint32_t heartbeats_ = 0, emcy_ = 0, diag_ = 0;
  uint8_t node_id_ = 0x10;
};

}  // namespace wtp
