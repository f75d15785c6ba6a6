// Shared helpers of the closed-loop integration tests (tests/integration/):
// the box, the simulated cell and the executive booted in-process on the
// virtual clock through the composition root, exactly as `wtp sim` does, with
// every CycleRecord and program event kept in memory, plus the reference
// kinematics the tests compute on their own (forward kinematics and the
// Jacobian of the joint references, wall depths). Test-only code: it may
// allocate. No main() here (compiled into every test binary).
#pragma once
#include <sys/types.h>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "wtp/app/boot.hpp"
#include "wtp/box/box.hpp"
#include "wtp/sim/c4g_sim.hpp"
#include "wtp/exec/clock.hpp"
#include "wtp/config/config.hpp"
#include "wtp/exec/exec.hpp"
#include "wtp/kin/kin.hpp"
#include "wtp/program/program_file.hpp"
#include "wtp/config/scenario.hpp"
#include "wtp/sim/cell.hpp"

namespace wtp {
namespace testsupport {

/// Loads a configuration file; false with err (all diagnostics) on a problem.
bool load_config_file(const std::string& path, Config& cfg, std::string* err);
/// Loads a configuration from text; `name` stands for its path (relative files resolve from its directory).
bool load_config_text(const std::string& text, const std::string& name, Config& cfg, std::string* err);
/// Loads a scenario file; false with err on a problem.
bool load_scenario_file(const std::string& path, Scenario& sc, std::string* err);
/// Whole file as a string ("" if it cannot be read).
std::string read_text(const std::string& path);
/// `text` with every line that contains `needle` removed, and with the block of
/// more-indented lines under it (a YAML mapping key with its children).
std::string drop_yaml_block(const std::string& text, const std::string& needle);

/// One cycle datagram on the C4G wire as the box saw it (a packet it got) or
/// sent it (a reply), read field by field from the bytes of board/c4g_link.md
/// (not with the box's codec): per axis block, `mode` and the position field
/// (the controller's actual_position in a packet, target_position in a reply),
/// motor gear rotations.
struct C4gWireRecord {
  bool reply = false;        ///< false: a packet from the controller; true: the box's reply
  int64_t t_ns = 0;          ///< arrival at the box / send time (executive clock)
  int32_t seq = 0;           ///< header seq
  uint8_t status = 0;        ///< arm-1 status byte (5 = DRIVE_ON from the controller)
  std::array<int32_t, 6> mode{};       ///< mode of each block
  std::array<double, 6> position{};    ///< position field of each block (float32 on the wire)
  std::array<double, 6> velocity{};    ///< velocity field of each block
};

/// C4G port proxy: records the arrival time (executive clock) of every
/// datagram the box got, and every cycle-sized datagram in both directions.
class C4gArrivalLog final : public C4gPort {
 public:
  explicit C4gArrivalLog(C4gPort& inner) : in_(inner) {}
  int receive(C4gDatagram& out) override;
  bool wait_readable(int64_t deadline_ns) override { return in_.wait_readable(deadline_ns); }
  bool send(const uint8_t* buf, int len, uint32_t a, uint16_t p, int64_t& sent_ns) override;
  uint64_t foreign_dropped() const override { return in_.foreign_dropped(); }
  /// The executive time of the current minor frame (set by the rig).
  void set_now(int64_t t_ns) { now_ns_ = t_ns; }
  /// Arrival times (ns) of the datagrams handed to the box, in order.
  const std::vector<int64_t>& arrivals_ns() const { return arrivals_; }
  /// The cycle packets the box got and the replies it sent (12 + 6 x 36 bytes), in order.
  const std::vector<C4gWireRecord>& wire() const { return wire_; }

 private:
  void note(bool reply, const uint8_t* buf, int len, int64_t t_ns);
  C4gPort& in_;
  int64_t now_ns_ = 0;
  std::vector<int64_t> arrivals_;
  std::vector<C4gWireRecord> wire_;
};

/// CAN port proxy: records every frame the box sent (executive clock) while
/// recording is on, up to the capacity reserved by record().
class CanTxLog final : public CanPort {
 public:
  struct Sent {
    int64_t t_ns;  ///< executive time of the minor frame that sent it
    CanFrame f;    ///< the frame
  };
  explicit CanTxLog(CanPort& inner) : in_(inner) {}
  int receive(CanFrame* out, int max) override { return in_.receive(out, max); }
  bool send(const CanFrame& f) override;
  CanBusStatus status() const override { return in_.status(); }
  /// Starts recording up to max frames (reserved now: no allocation while recording).
  void record(size_t max);
  /// The executive time of the current minor frame (set by the rig).
  void set_now(int64_t t_ns) { now_ns_ = t_ns; }
  /// Frames sent while recording, in order.
  const std::vector<Sent>& sent() const { return sent_; }

 private:
  CanPort& in_;
  int64_t now_ns_ = 0;
  size_t max_ = 0;
  std::vector<Sent> sent_;
};

/// The box against the simulated cell, in-process, on the virtual clock.
class SimRig {
 public:
  SimRig();
  ~SimRig();
  SimRig(const SimRig&) = delete;
  SimRig& operator=(const SimRig&) = delete;

  /// Boot-time set-up as cmd_sim: cfg and sc are copied; prog (optional) is
  /// loaded for playback; exact_reference as `wtp sim` (true). False with err.
  bool init(const Config& cfg, const Scenario& sc, uint64_t seed, const Program* prog, std::string* err,
            bool exact_reference = true);
  /// Runs the whole scenario; on_cycle (optional) is called after every
  /// control cycle's record (t >= 0) with that record.
  void run(const std::function<void(const CycleRecord&)>& on_cycle = {});

  const std::vector<CycleRecord>& records() const { return rec_; }
  const std::vector<ProgramEvent>& program_events() const { return prog_ev_; }
  /// Taught points (program events of kind point), in order.
  std::vector<RecordedPoint> taught_points() const;
  /// The program file of taught points: joints and TCP pose, no playback
  /// fields (an old file), created 2026-12-12T10:00:00Z.
  static Program program_of(const std::vector<RecordedPoint>& pts);
  const Config& config() const { return cfg_; }
  const Scenario& scenario() const { return sc_; }
  Box& box() { return st_.box(); }
  SimCell& cell() { return *st_.cell(); }
  exec::ExecutiveCore& executive() { return st_.executive(); }
  const C4gArrivalLog& c4g_arrivals() const { return *c4g_log_; }
  /// The box's CAN transmissions (recorded after can_tx().record(max)).
  CanTxLog& can_tx() { return *can_log_; }

 private:
  static bool on_record(void* ctx, const CycleRecord& r);
  static bool on_program(void* ctx, const ProgramEvent& e);
  static BoxPorts wrap(void* ctx, const BoxPorts& inner);

  Config cfg_;
  C4gSimConfig c4g_;
  Scenario sc_;
  Program prog_;
  Station st_;
  std::unique_ptr<C4gArrivalLog> c4g_log_;
  std::unique_ptr<CanTxLog> can_log_;
  std::vector<CycleRecord> rec_;
  std::vector<ProgramEvent> prog_ev_;
  const std::function<void(const CycleRecord&)>* cb_ = nullptr;
};

/// A cycle datagram of the wire in joints, read with the simulated
/// controller's own motor -> joint map (board/c4g_link.md formulas).
struct C4gWireJoints {
  bool reply = false;     ///< false: a packet from the controller; true: the box's reply
  int64_t t_ns = 0;       ///< arrival at the box / send time (executive clock)
  int32_t seq = 0;        ///< header seq (a reply carries the seq of the packet it answers + 1)
  bool drive_on = false;  ///< packets: status 5 and every block in mode 4
  Joints q = Joints::Zero();   ///< actual joints (packet) or joint reference (reply), rad
  Joints dq = Joints::Zero();  ///< actual / reference joint velocities, rad/s
};
/// The wire of a rig with the simulated controller, in joints (empty without it).
std::vector<C4gWireJoints> wire_joints(SimRig& rig);
/// True when seq a is newer than b in the controller's cyclic numbering 1..0x7FFF.
bool seq_newer(int32_t a, int32_t b);
/// One control cycle's worth of reference motion of joint i (rad) after a
/// reference moving at dq_prev (rad/s): at most dq_max_i T and at most
/// (|dq_prev| + ddq_max_i T) T, T = 2 ms (board/robot.md limits in kp).
double one_cycle_rad(const kin::KinParams& kp, int i, double dq_prev);

/// Frames of the mounted tool w.r.t. the flange (config transforms).
struct ToolFramesT {
  Pose flange_T_P;    ///< grasp point P
  Pose flange_T_tcp;  ///< TCP
};
ToolFramesT tool_frames(const Config& cfg);

/// Positions and speeds of flange, P and TCP from joint references (FK and geometric Jacobian).
struct RefKinematics {
  Vec3 flange = Vec3::Zero(), p = Vec3::Zero(), tcp = Vec3::Zero();   ///< m, world
  Quat tcp_q = Quat::Identity();                                    ///< TCP orientation
  double v_flange = 0, v_p = 0, v_tcp = 0;                           ///< m/s
};
RefKinematics ref_kinematics(const kin::KinParams& kp, const ToolFramesT& tf, const Joints& q, const Joints& dq);

/// Depth (m, >= 0) of point r behind a configured wall: max(0, (p_w - r) . n).
double wall_depth(const WallConfig& w, const Vec3& r);

/// Joint reference / velocity of a record as vectors.
Joints rec_q(const CycleRecord& r);
Joints rec_dq(const CycleRecord& r);
/// True when every floating-point field of the record is finite.
bool record_finite(const CycleRecord& r);

/// Path of the firmware binary: $WTP_BIN or build/wtp.
std::string wtp_binary();
/// Runs argv (no shell), stdout+stderr captured into out; returns the exit
/// status (128 + signal if killed, -1 if it could not start).
int run_process(const std::vector<std::string>& argv, std::string* out);
/// A child process (no shell) with its stdout and stderr read into strings, for
/// the tests that signal, race or time a separate build/wtp. The child starts
/// with every signal at its default and none blocked, whatever the test runner
/// inherited. Killed (SIGKILL) if still running when destroyed.
struct Process {
  pid_t pid = -1;
  std::string out, err;  ///< what it printed so far
  int status = 0;        ///< waitpid status once done
  bool done = false;     ///< it has ended (and was reaped)
  /// Starts argv; false if it could not.
  bool start(const std::vector<std::string>& argv);
  /// Reads what it printed and reaps it when it has ended; true once it has.
  bool poll();
  /// Waits up to timeout_s, then kills it; true if it ended by itself.
  bool wait(double timeout_s);
  /// Its exit status, 128 + signal when killed, -1 while running.
  int code() const;
  ~Process();

 private:
  void drain();
  int out_fd_ = -1, err_fd_ = -1;
};

/// A fresh private directory under $TMPDIR (or /tmp), created; "" on failure.
std::string make_temp_dir(const std::string& tag);
/// Removes a directory tree made by make_temp_dir.
void remove_tree(const std::string& dir);

}  // namespace testsupport
}  // namespace wtp
