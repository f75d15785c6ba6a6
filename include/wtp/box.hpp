// Layer 4: the box — every slot function of the cyclic executive wired to
// the pure modules (sense, control, kin, safety, can, c4g, playback) and to
// the ports. The box never reads a clock: time comes in the SlotTick.
//
// Data flow of one major frame (DESIGN.md): 20 x (adc_sample, ft_filter,
// pendant_rx), then c4g_receive -> wrench -> admittance (walls, friction,
// virtual tool, governor, containment, IK or playback) -> safety (may replace
// the references by a hold or a stopping ramp) -> c4g_send -> record, and
// diag_tx at 50 Hz.
#pragma once
#include <array>
#include <atomic>
#include <cstdint>
#include <string>

#include "wtp/c4g.hpp"
#include "wtp/can.hpp"
#include "wtp/config.hpp"
#include "wtp/control.hpp"
#include "wtp/control_exact.hpp"
#include "wtp/exec.hpp"
#include "wtp/kin.hpp"
#include "wtp/playback.hpp"
#include "wtp/ports.hpp"
#include "wtp/program_file.hpp"
#include "wtp/runlog.hpp"
#include "wtp/safety.hpp"
#include "wtp/sense.hpp"

namespace wtp {

/// The ports the box talks through (all required).
struct BoxPorts {
  SensorPort* sensor = nullptr;
  C4gPort* c4g = nullptr;
  CanPort* can = nullptr;
};

/// Program-file events from the real-time side to the writer thread.
struct ProgramEvent {
  enum Kind : uint8_t { point = 0, path_start, path_sample, path_stop, flush };
  Kind kind = point;
  RecordedPoint pt;
};

/// Where the record slot sends its output (non-blocking pushes; false = full).
struct BoxSinks {
  bool (*record)(void* ctx, const CycleRecord& r) = nullptr;   ///< one row per cycle
  void* record_ctx = nullptr;
  bool (*program)(void* ctx, const ProgramEvent& e) = nullptr; ///< taught points and path samples
  void* program_ctx = nullptr;
};

/// Options that are not configuration.
struct BoxOptions {
  bool exact_reference = false;  ///< integrate the exact nonlinear model beside the filters (sim)
  bool c4g_event_paced = false;  ///< the executive waits for C4G packets (real UDP link)
};

/// Running maxima for the exit summary.
struct BoxSummary {
  uint64_t cycles = 0;
  double max_tcp_speed_mps = 0, max_flange_speed_mps = 0, max_p_speed_mps = 0;
  double max_penetration_m = 0;   ///< deepest TCP/flange point behind a wall
  double max_wall_mu_m = 0;       ///< largest soft-wall penetration of the TCP
  double max_exact_err_m = 0;     ///< filters vs exact model
  FaultMask faults_seen = 0;      ///< every fault that was active at some cycle
  uint32_t fault_entries = 0;     ///< EMCY-worthy fault entries
  uint32_t points_taught = 0, path_samples = 0;
  uint32_t c4g_missed = 0, c4g_late = 0, ring_full = 0;
  std::array<uint32_t, kBoxStateCount> state_cycles{};
};

class Box;
/// The slot table of the box: name, period (minor frames), phase, budget (us), function.
extern const exec::Slot<Box> kBoxSlots[10];
constexpr size_t kBoxSlotCount = 10;

class Box {
 public:
  Box();
  /// Maps the configuration onto every module's parameters and attaches the
  /// ports. q_initial: the joints the robot is expected at (used until the
  /// C4G reports its actual joints). Boot time only (may allocate).
  bool init(const Config& cfg, const BoxPorts& ports, const BoxSinks& sinks, const BoxOptions& opt,
            std::string* err);
  /// Loads the program that `play` plays back (waypoints only).
  bool load_program(const Program& p, std::string* err);
  /// Time (executive clock, ns) that counts as t = 0 of the log; default: the first tick.
  void set_time_origin(int64_t t0_ns) { t0_set_ = true; t0_ns_ = t0_ns; }
  /// The executive (for overrun streaks in the safety inputs).
  void attach_executive(exec::ExecutiveCore* ex) { exec_ = ex; }
  /// Asks for an orderly stop: the robot is brought to a hold, then the C4G
  /// is told to leave open mode. Safe to call from a signal-driven loop.
  void request_shutdown() { shutdown_req_.store(true, std::memory_order_relaxed); }
  /// True once the robot is at rest after request_shutdown() and exit was sent.
  bool shutdown_complete() const { return shutdown_done_; }

  /// Event source of the C4G-paced executive: waits (until deadline_ns,
  /// CLOCK_MONOTONIC) for a datagram and keeps it for c4g_receive.
  bool wait_c4g(int64_t deadline_ns, int64_t& arrival_ns);

  // ---- slot functions (the table calls these)
  static void slot_adc_sample(Box& b, const exec::SlotTick& t);
  static void slot_ft_filter(Box& b, const exec::SlotTick& t);
  static void slot_pendant_rx(Box& b, const exec::SlotTick& t);
  static void slot_c4g_receive(Box& b, const exec::SlotTick& t);
  static void slot_wrench(Box& b, const exec::SlotTick& t);
  static void slot_admittance(Box& b, const exec::SlotTick& t);
  static void slot_safety(Box& b, const exec::SlotTick& t);
  static void slot_c4g_send(Box& b, const exec::SlotTick& t);
  static void slot_record(Box& b, const exec::SlotTick& t);
  static void slot_diag_tx(Box& b, const exec::SlotTick& t);

  // ---- read-only views (tests, summary, the simulated cell)
  BoxState state() const { return safety_out_.state; }
  Fault fault() const { return safety_out_.fault; }
  const SafetyOutputs& safety_outputs() const { return safety_out_; }
  const BoxSummary& summary() const { return sum_; }
  const C4gLink& link() const { return link_; }
  const Joints& q_cmd() const { return q_cmd_; }
  const Joints& dq_cmd() const { return dq_cmd_; }
  const CycleRecord& last_record() const { return rec_; }
  const sense::WrenchOutputs& wrench() const { return wrench_out_; }
  const sense::FtFilterState& filter() const { return filt_; }
  const control::AdmittanceOutputs& admittance() const { return adm_out_; }
  const PendantCounters& pendant_counters() const { return pendant_.counters(); }
  int program_points() const { return playback_.point_count(); }
  const kin::KinParams& kin_params() const { return ik_params_.kin; }
  /// Flange -> TCP transform of the mounted tool.
  const Pose& flange_T_tcp() const { return flange_T_tcp_; }

 private:
  static void reply_now(Box& b, int64_t t_ns);  // encode and send the reply to the latest cycle packet
  void compute_reference_kinematics();
  void recorder_step(double t_s, uint8_t edges);
  double time_s(int64_t t_ns);
  void fill_diag(DiagSnapshot& d) const;

  // configuration-derived parameters
  BoxPorts ports_{};
  BoxSinks sinks_{};
  BoxOptions opt_{};
  AdcFormat fmt_{};
  sense::AdcParams adc_params_{};
  sense::WrenchParams wrench_params_{};
  sense::HealthParams health_params_{};
  Mat6 C_inv_ = Mat6::Identity();
  int bias_cycles_ = 50;
  bool bias_auto_ = true;
  control::AdmittanceParams adm_params_{};
  control::WallSet walls_{};
  control::ExactToolParams exact_params_{};
  kin::IkParams ik_params_{};
  SafetyParams safety_params_{};
  PlaybackParams playback_params_{};
  double record_period_s_ = 0.02;
  Pose flange_T_S_{}, flange_T_P_{}, flange_T_tcp_{};
  std::array<Vec3, control::kMaxMonitored> monitored_flange_{};  ///< monitored points in the flange frame
  int monitored_count_ = 0;
  double max_pen_cfg_ = 0.02;
  Joints q_min_ = Joints::Zero(), q_max_ = Joints::Zero(), dq_max_ = Joints::Zero();

  // state of the slots
  std::array<RawScan, sense::kMaxScansPerSlot> scans_{};
  int n_scans_ = 0;
  SensorStatus scan_status_ = SensorStatus::ok;
  sense::AdcState adc_{};
  sense::FtFilterState filt_{};
  sense::BiasEstimator bias_{};
  bool bias_window_open_ = false, bias_done_ = false;
  sense::WrenchOutputs wrench_out_{};
  FaultMask sensor_faults_ = 0;
  PendantMonitor pendant_;
  PendantReading pendant_reading_{};
  C4gLink link_;
  uint8_t rx_buf_[c4g::kMaxPacketBytes] = {};
  uint8_t tx_buf_[c4g::kMaxPacketBytes] = {};
  uint8_t pending_buf_[c4g::kMaxPacketBytes] = {};
  int pending_len_ = 0;
  int64_t pending_arrival_ns_ = 0;
  int64_t last_rx_ns_ = 0;
  bool reply_due_ = false;
  control::AdmittanceState adm_{};
  control::AdmittanceOutputs adm_out_{};
  control::VirtualToolExact exact_;
  bool exact_active_ = false;
  kin::IkState ik_{};
  kin::IkOutputs ik_out_{};
  Playback playback_;
  bool playback_started_ = false, playback_done_ = false;
  int playback_segment_ = -1;
  SafetyState safety_{};
  SafetyOutputs safety_out_{};
  Joints q_cand_ = Joints::Zero(), dq_cand_ = Joints::Zero();  ///< this cycle's motion references
  Joints q_cmd_ = Joints::Zero(), dq_cmd_ = Joints::Zero();    ///< references being sent
  bool have_cmd_ = false;
  bool non_finite_ = false, ik_failed_ = false, joint_limit_ = false;
  // reference kinematics (FK of q_cmd)
  Pose ref_flange_{}, ref_tcp_{}, ref_P_{};
  Vec3 ref_v_flange_ = Vec3::Zero(), ref_w_ = Vec3::Zero(), ref_v_tcp_ = Vec3::Zero(), ref_v_P_ = Vec3::Zero();
  double ref_max_point_speed_ = 0, ref_max_depth_ = 0, cand_max_point_speed_ = 0, cand_max_depth_ = 0;
  // forward kinematics of this cycle's candidate (reused by the record slot when it is sent)
  Pose cand_flange_{};
  Vec6 cand_twist_ = Vec6::Zero();
  Joints cand_q_ = Joints::Zero(), cand_dq_ = Joints::Zero();
  bool cand_valid_ = false;
  // recorder
  bool recording_ = false;
  double next_path_s_ = 0;
  uint32_t points_ = 0;
  // diagnostics
  DiagScheduler diag_;
  uint8_t node_id_ = 0x10;
  FaultMask emcy_pending_ = 0;
  std::array<uint16_t, kFaultCount> emcy_detail_{};
  bool emcy_reset_ = false;
  // misc
  exec::ExecutiveCore* exec_ = nullptr;
  bool t0_set_ = false;
  int64_t t0_ns_ = 0;
  std::atomic<bool> shutdown_req_{false};
  bool shutdown_stop_sent_ = false, shutdown_done_ = false;
  int shutdown_cycles_ = 0;
  CycleRecord rec_{};
  BoxSummary sum_{};
};

}  // namespace wtp
