// The configuration's key table and its rules (include/wtp/config/keys.hpp): every key of
// config/cell.yaml once, in the order the loader reads them.
//
// Adding a key: its field in include/wtp/config/config.hpp, one row below (in the
// place of its section where it is read), then `build/wtp_keys
// config/keys.md` and its line in config/cell.yaml (commented out when it is
// optional); a rule tying it to other keys goes into rule_table().
#include "wtp/config/keys.hpp"

#include <cmath>
#include <cstdio>
#include <map>
#include <ostream>

#include "wtp/can/canopen_ids.hpp"
#include "wtp/control/control.hpp"

namespace wtp {
namespace keys {

const std::vector<std::string> kSensorBoards{"sim", "comedi"};
const std::vector<std::string> kC4gBoards{"sim", "udp"};
const std::vector<std::string> kCanBoards{"sim", "socketcan", "udp"};
const std::vector<std::string> kBoards{"sim", "cell"};

// ------------------------------------------------------------------ builders

namespace {
Key make(std::string path, Type t) {
  Key k;
  k.path = std::move(path);
  k.type = t;
  return k;
}
}  // namespace

Key Key::section(std::string path) {
  Key k = make(std::move(path), Type::section);
  k.need = Need::optional;
  return k;
}
Key Key::boolean(std::string path) { return make(std::move(path), Type::boolean); }
Key Key::integer(std::string path, int64_t lo, int64_t hi) {
  Key k = make(std::move(path), Type::integer);
  k.ilo = lo;
  k.ihi = hi;
  return k;
}
Key Key::number(std::string path, const Range& r) {
  Key k = make(std::move(path), Type::number);
  k.range = r;
  return k;
}
Key Key::string(std::string path) { return make(std::move(path), Type::string); }
Key Key::ipv4(std::string path) { return make(std::move(path), Type::ipv4); }
Key Key::choice(std::string path, std::vector<std::string> names) {
  Key k = make(std::move(path), Type::choice);
  k.names = std::move(names);
  return k;
}
Key Key::vector(std::string path, int len, const Range& r) {
  Key k = make(std::move(path), Type::vector);
  k.len = len;
  k.range = r;
  return k;
}
Key Key::pose(std::string path) { return make(std::move(path), Type::pose); }
Key Key::list(std::string path, std::string type_text, Reader read) {
  Key k = make(std::move(path), Type::list);
  k.type_text = std::move(type_text);
  k.read = read;
  return k;
}
Key Key::custom(std::string path, std::string type_text, Reader read) {
  Key k = make(std::move(path), Type::custom);
  k.type_text = std::move(type_text);
  k.read = read;
  return k;
}

Key& Key::def(bool b) {
  need = Need::defaulted;
  dflt = Value{};
  dflt.i = b ? 1 : 0;
  return *this;
}
Key& Key::def(int v) { return def(double(v)); }
Key& Key::def(double v) {
  need = Need::defaulted;
  dflt = Value{};
  if (type == Type::integer) dflt.i = int64_t(v);
  else dflt.x.assign(1, v);
  return *this;
}
Key& Key::def(const char* text) {
  need = Need::defaulted;
  dflt = Value{};
  dflt.s = text;
  dflt = canonical(*this, dflt);
  return *this;
}
Key& Key::def(std::initializer_list<double> v) {
  need = Need::defaulted;
  dflt = Value{};
  dflt.x.assign(v.begin(), v.end());
  return *this;
}
Key& Key::def_value(Value v, std::string text) {
  need = Need::defaulted;
  dflt = std::move(v);
  def_text = std::move(text);
  return *this;
}
Key& Key::def_of(std::string other) {
  need = Need::defaulted;
  def_key = std::move(other);
  return *this;
}

std::string Key::leaf() const {
  const std::size_t p = path.rfind('.');
  return p == std::string::npos ? path : path.substr(p + 1);
}

std::string Key::parent() const {
  const std::size_t p = path.rfind('.');
  return p == std::string::npos ? std::string() : path.substr(0, p);
}

Range pose_xyz_range() { return Range::closed(-10.0, 10.0); }
Range pose_rpy_range() { return Range::closed(-2.0 * kPi, 2.0 * kPi); }

Value canonical(const Key& k, Value v) {
  if (k.type != Type::choice) return v;
  if (!v.s.empty()) {
    for (std::size_t i = 0; i < k.names.size(); ++i)
      if (k.names[i] == v.s) v.i = int64_t(i);
  } else if (v.i >= 0 && size_t(v.i) < k.names.size()) {
    v.s = k.names[size_t(v.i)];
  }
  return v;
}

// ------------------------------------------------- accessors of their own

namespace {

Access channels_at() {
  Access a;
  a.root = Root::config;
  a.field = Field::vector;
  a.len = 6;
  a.get = [](const void* r, Value& v) {
    const auto& c = static_cast<const Config*>(r)->sensor.comedi.channels;
    v.x.assign(c.begin(), c.end());
  };
  a.set = [](void* r, const Value& v) {
    auto& c = static_cast<Config*>(r)->sensor.comedi.channels;
    for (std::size_t k = 0; k < c.size() && k < v.x.size(); ++k) c[k] = int(v.x[k]);
  };
  return a;
}

Access matrix_at() {
  Access a;
  a.root = Root::config;
  a.field = Field::vector;
  a.len = 36;
  a.get = [](const void* r, Value& v) {
    const Mat6& m = static_cast<const Config*>(r)->sensor.calibration.matrix;
    v.x.clear();
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) v.x.push_back(m(i, j));
  };
  a.set = [](void* r, const Value& v) {
    Mat6& m = static_cast<Config*>(r)->sensor.calibration.matrix;
    for (std::size_t k = 0; k < 36 && k < v.x.size(); ++k) m(int(k / 6), int(k % 6)) = v.x[k];
  };
  return a;
}

Value matrix_value(const Mat6& m) {
  Value v;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) v.x.push_back(m(i, j));
  return v;
}

// sensor.bias: `auto` in s, or the 6 volts in x.
Access bias_at() {
  Access a;
  a.root = Root::config;
  a.field = Field::other;
  a.get = [](const void* r, Value& v) {
    const SensorConfig& s = static_cast<const Config*>(r)->sensor;
    if (s.bias_auto) v.s = "auto";
    else v.x.assign(s.bias_v.data(), s.bias_v.data() + 6);
  };
  a.set = [](void* r, const Value& v) {
    SensorConfig& s = static_cast<Config*>(r)->sensor;
    s.bias_auto = v.s == "auto";
    for (std::size_t k = 0; k < 6 && k < v.x.size(); ++k) s.bias_v[int(k)] = v.x[k];
  };
  return a;
}

Access points_at() {
  Access a;
  a.root = Root::config;
  a.field = Field::other;
  a.get = [](const void* r, Value& v) {
    v.x.clear();
    for (const Vec3& p : static_cast<const Config*>(r)->tool.monitored_points) v.x.insert(v.x.end(), {p.x(), p.y(), p.z()});
  };
  a.set = [](void* r, const Value& v) {
    auto& pts = static_cast<Config*>(r)->tool.monitored_points;
    pts.clear();
    for (std::size_t k = 0; k + 2 < v.x.size(); k += 3) pts.emplace_back(v.x[k], v.x[k + 1], v.x[k + 2]);
  };
  return a;
}

// virtual_tool.stability.band_hz: the two edges of control::StabilitySpec.
Access band_at() {
  Access a;
  a.root = Root::config;
  a.field = Field::vector;
  a.len = 2;
  a.get = [](const void* r, Value& v) {
    const control::StabilitySpec& s = static_cast<const Config*>(r)->virtual_tool.stability;
    v.x = {s.band_lo_hz, s.band_hi_hz};
  };
  a.set = [](void* r, const Value& v) {
    control::StabilitySpec& s = static_cast<Config*>(r)->virtual_tool.stability;
    if (v.x.size() == 2) {
      s.band_lo_hz = v.x[0];
      s.band_hi_hz = v.x[1];
    }
  };
  return a;
}

// guidance.modes[].free: the six flags as 0 / 1.
Access free_at() {
  Access a;
  a.root = Root::mode;
  a.field = Field::vector;
  a.len = 6;
  a.get = [](const void* r, Value& v) {
    const auto& f = static_cast<const GuidanceModeConfig*>(r)->free;
    v.x.clear();
    for (bool b : f) v.x.push_back(b ? 1.0 : 0.0);
  };
  a.set = [](void* r, const Value& v) {
    auto& f = static_cast<GuidanceModeConfig*>(r)->free;
    for (std::size_t k = 0; k < f.size() && k < v.x.size(); ++k) f[k] = v.x[k] != 0.0;
  };
  return a;
}

std::string names_text(const std::vector<std::string>& n, const char* sep) {
  std::string s;
  for (std::size_t i = 0; i < n.size(); ++i) s += (i ? sep : "") + n[i];
  return s;
}

// ------------------------------------------------------------------ the table

using T = std::vector<Key>;

void ports(T& t) {
  t.push_back(Key::custom("board", "sim | cell | {sensor: " + names_text(kSensorBoards, "|") + ", c4g: " +
                                       names_text(kC4gBoards, "|") + ", can: " + names_text(kCanBoards, "|") + "}",
                          readers::board)
                  .required()
                  .means("which implementation drives each port: sim = every port simulated in-process (the "
                         "simulated cell), cell = comedi, udp and socketcan (the real box), or one per port (all "
                         "three keys) for a bench with some real parts")
                  .at<&Config::board, &BoardConfig::name>());
  t.push_back(Key::section("rt").means(
      "real-time set-up of the executive thread (ignored when every port is simulated)"));
  t.push_back(Key::boolean("rt.enforce").def(true).means(
      "a missing real-time right (mlockall, SCHED_FIFO, affinity, cpu_dma_latency) is an error; false = report "
      "it and carry on").at<&Config::rt, &RtConfig::enforce>());
  t.push_back(Key::integer("rt.priority", 1, 98).def(80).means("SCHED_FIFO priority of the executive")
                  .at<&Config::rt, &RtConfig::priority>());
  t.push_back(Key::integer("rt.cpu", -1, 1023).def(1).means("CPU the executive is pinned to, -1 = no affinity")
                  .at<&Config::rt, &RtConfig::cpu>());
  t.push_back(Key::boolean("rt.lock_memory").def(true).means("mlockall(MCL_CURRENT | MCL_FUTURE) and prefault")
                  .at<&Config::rt, &RtConfig::lock_memory>());
  t.push_back(Key::boolean("rt.dma_latency").def(true).means("hold /dev/cpu_dma_latency at 0")
                  .at<&Config::rt, &RtConfig::dma_latency>());
  t.push_back(Key::section("exec").means("the executive (slot table: 100 us minor frame, 2 ms major frame)")
                  .read_on("board/cli.md"));
  t.push_back(Key::integer("exec.overrun_limit", 1, 1000000).def(3).means(
      "consecutive budget overruns of one slot -> fault `overrun`").at<&Config::exec, &ExecConfig::overrun_limit>());
  t.push_back(Key::choice("exec.overrun_fault", {"auto", "always", "never"}).def("auto").means(
      "whether those overruns are the fault: auto = where the real-time set-up is complete (PREEMPT_RT kernel, "
      "rt.cpu isolated, every rt knob applied) and on the virtual clock (wtp sim); elsewhere they are counted "
      "and reported, never a fault").at<&Config::exec, &ExecConfig::overrun_fault>());
  t.push_back(Key::string("exec.watchdog").def("").means(
      "hardware watchdog device kicked every major frame, \"\" = none; on the box /dev/watchdog")
                  .at<&Config::exec, &ExecConfig::watchdog>());
  t.push_back(Key::choice("exec.pacing", {"minor", "major"}).def("minor").means(
      "minor = every 100 us minor frame on the clock; major = minor frames 1..19 run right after the C4G packet "
      "(needs c4g: udp; for emulated targets that cannot wake every 100 us, never on the box)")
                  .at<&Config::exec, &ExecConfig::major_pacing>());
}

void links(T& t) {
  t.push_back(Key::section("c4g").required()
                  .means("C4G open exchange over UDP (the C4G sends every 2 ms and is the clock master)")
                  .read_on("board/c4g_link.md"));
  t.push_back(Key::ipv4("c4g.bind").required().means("UDP address the box listens on")
                  .at<&Config::c4g, &C4gConfig::bind>());
  t.push_back(Key::integer("c4g.port", 1, 65535).required().means("UDP port the box listens on")
                  .at<&Config::c4g, &C4gConfig::port>());
  t.push_back(Key::ipv4("c4g.peer").required().means("the only source address accepted")
                  .at<&Config::c4g, &C4gConfig::peer>());
  t.push_back(Key::number("c4g.velocity_scale", Range::open_closed(0.0, 100.0)).def(1.0)
                  .means("factor applied to the velocity field of the reply")
                  .at<&Config::c4g, &C4gConfig::velocity_scale>());
  t.push_back(Key::integer("c4g.missed_limit", 1, 1000).def(3)
                  .means("consecutive missed C4G packets -> fault `c4g_link`")
                  .at<&Config::c4g, &C4gConfig::missed_limit>());
  t.push_back(Key::integer("c4g.jitter_tolerance_us", 100, 1900).def(1000).in("us").means(
      "a packet up to this late still gets its own control cycle (the major frame waits for it); later counts "
      "as missed").at<&Config::c4g, &C4gConfig::jitter_tolerance_us>());
  t.push_back(Key::integer("c4g.restart_after_ms", 10, 60000).def(200).in("ms").means(
      "a new start-up of the controller is accepted after its cycle stream was silent this long (before that "
      "it is ignored)").at<&Config::c4g, &C4gConfig::restart_after_ms>());
  t.push_back(Key::choice("c4g.stall_fault", {"auto", "always", "never"}).def("auto").means(
      "whether a host stall is the fault `c4g_link`. A stall: missed_limit packets missed in a row, then the "
      "stream goes on in sequence (nothing lost, only late). always = the fault at missed_limit; never = "
      "counted and reported (wtp check, start-up lines, exit summary), the fault only with a packet lost or "
      "restart_after_ms of silence; auto = always where the real-time set-up is complete (as "
      "exec.overrun_fault) and on the virtual clock (wtp sim), else never (board/c4g_link.md, \"A bench PC\")")
                  .at<&Config::c4g, &C4gConfig::stall_fault>());
  t.push_back(Key::custom("c4g.sim", "path", readers::c4g_sim).optional().means(
      "the simulated controller's file, read with board c4g: sim (then it must exist), relative to the "
      "config's directory; absent = the built-in defaults, which are config/c4g_sim.yaml's values")
                  .at<&Config::c4g, &C4gConfig::sim>());
  t.push_back(Key::section("can").required()
                  .means("CAN bus to the enabling device / pendant and for diagnostics; the box is a CANopen "
                         "CiA 301 slave")
                  .read_on("board/can.md"));
  t.push_back(Key::string("can.interface").required().non_empty().means("SocketCAN interface")
                  .at<&Config::can, &CanConfig::interface>());
  t.push_back(Key::integer("can.node_id", 1, 127).required().means("CANopen node id of the box (hex allowed)")
                  .at<&Config::can, &CanConfig::node_id>());
  t.push_back(Key::integer("can.udp_port", 1, 65535).def(11898).means("UDP port of the `udp` CAN port (bench)")
                  .at<&Config::can, &CanConfig::udp_port>());
  t.push_back(Key::integer("can.heartbeat_ms", 10, 1000).def(100).in("ms").means("CANopen heartbeat period")
                  .at<&Config::can, &CanConfig::heartbeat_ms>());
  t.push_back(Key::integer("can.diag_period_ms", 20, 100).def(50).in("ms").means("diagnostics frame period")
                  .at<&Config::can, &CanConfig::diag_period_ms>());
  t.push_back(Key::integer("can.pendant_timeout_ms", 10, 1000).def(50).in("ms")
                  .means("no valid pendant frame this long -> `pendant_lost`")
                  .at<&Config::can, &CanConfig::pendant_timeout_ms>());
  t.push_back(Key::integer("can.channel_disagree_ms", 0, 1000).def(20).in("ms")
                  .means("the two enabling channels may disagree this long")
                  .at<&Config::can, &CanConfig::channel_disagree_ms>());
  t.push_back(Key::boolean("can.auto_start").def(true)
                  .means("operational right after boot-up; false = pre-operational until NMT start")
                  .at<&Config::can, &CanConfig::auto_start>());
  t.push_back(Key::integer("can.sdo_timeout_ms", 10, 60000).def(1000).in("ms")
                  .means("a segmented SDO transfer idle this long is aborted")
                  .at<&Config::can, &CanConfig::sdo_timeout_ms>());
  t.push_back(Key::integer("can.torque_cob_id", 0, 0x7FF).def(0).show_hex()
                  .means("COB-ID of TPDO5 WTP_OpTorque, 0 = not sent").at<&Config::can, &CanConfig::torque_cob_id>());
  t.push_back(Key::integer("can.slot_cob_id", 0, 0x7FF).def(0).show_hex()
                  .means("COB-ID of TPDO6 WTP_Slot, 0 = not sent").at<&Config::can, &CanConfig::slot_cob_id>());
  t.push_back(Key::integer("can.bus_cob_id", 0, 0x7FF).def(0).show_hex()
                  .means("COB-ID of TPDO7 WTP_CanBus, 0 = not sent").at<&Config::can, &CanConfig::bus_cob_id>());
  t.push_back(Key::integer("can.tool_cob_id", 0, 0x7FF).def(0).show_hex()
                  .means("COB-ID of TPDO8 WTP_Tool (tool identification outcome), 0 = not sent")
                  .at<&Config::can, &CanConfig::tool_cob_id>());
}

// sensor.drift: the hands-off drift tracker (config/sensor.md "Drift").
void drift(T& t) {
  using D = DriftConfig;
  using S = SensorConfig;
  t.push_back(Key::section("sensor.drift").means("hands-off zero drift tracking -> fault `sensor_drift`")
                  .read_on("config/sensor.md"));
  t.push_back(Key::boolean("sensor.drift.enabled").def(true).means("track the drift while released and at rest")
                  .at<&Config::sensor, &S::drift, &D::enabled>());
  t.push_back(Key::number("sensor.drift.window", Range::closed(0.05, 10.0)).def(0.5).in("s")
                  .means("averaging window of the residual").at<&Config::sensor, &S::drift, &D::window>());
  t.push_back(Key::number("sensor.drift.rate_force", Range::open_closed(0.0, 10.0)).def(0.1).in("N/s")
                  .means("force rate bound (fault above; the tracker slews at twice it)")
                  .at<&Config::sensor, &S::drift, &D::rate_force>());
  t.push_back(Key::number("sensor.drift.rate_torque", Range::open_closed(0.0, 1.0)).def(0.01).in("N m/s")
                  .means("torque rate bound (fault above; the tracker slews at twice it)")
                  .at<&Config::sensor, &S::drift, &D::rate_torque>());
  t.push_back(Key::number("sensor.drift.total_force", Range::open_closed(0.0, 130.0)).def(10.0).in("N")
                  .means("force total bound (fault above)").at<&Config::sensor, &S::drift, &D::total_force>());
  t.push_back(Key::number("sensor.drift.total_torque", Range::open_closed(0.0, 10.0)).def(1.0).in("N m")
                  .means("torque total bound (fault above)").at<&Config::sensor, &S::drift, &D::total_torque>());
  t.push_back(Key::number("sensor.drift.load_force", Range::open_closed(0.0, 130.0)).def(1.0).in("N")
                  .means("window mean above it is a load (a hand, a lean): not learned, tracking frozen")
                  .at<&Config::sensor, &S::drift, &D::load_force>());
  t.push_back(Key::number("sensor.drift.load_torque", Range::open_closed(0.0, 10.0)).def(0.1).in("N m")
                  .means("window mean above it is a load: not learned, tracking frozen")
                  .at<&Config::sensor, &S::drift, &D::load_torque>());
  t.push_back(Key::number("sensor.drift.noise_force", Range::closed(0.0, 10.0)).def(0.05).in("N")
                  .means("window mean within it is noise: not learned")
                  .at<&Config::sensor, &S::drift, &D::noise_force>());
  t.push_back(Key::number("sensor.drift.noise_torque", Range::closed(0.0, 1.0)).def(0.005).in("N m")
                  .means("window mean within it is noise: not learned")
                  .at<&Config::sensor, &S::drift, &D::noise_torque>());
}

void sensor(T& t) {
  using S = SensorConfig;
  t.push_back(Key::section("sensor").required().means("the ATI SI-130-10 force/torque sensor on the flange"));
  t.push_back(Key::section("sensor.comedi").means("Comedi acquisition (10 kHz streaming command)"));
  t.push_back(Key::string("sensor.comedi.device").non_empty().def("/dev/comedi0").means("Comedi device node")
                  .at<&Config::sensor, &S::comedi, &ComediConfig::device>());
  t.push_back(Key::integer("sensor.comedi.subdevice", 0, 255).def(0).means("analog input subdevice")
                  .at<&Config::sensor, &S::comedi, &ComediConfig::subdevice>());
  t.push_back(Key::custom("sensor.comedi.channels", "6 distinct ints", readers::channels).ints(0, 255)
                  .def({0, 1, 2, 3, 4, 5}).means("channels of the gauges G0..G5").at(channels_at()));
  t.push_back(Key::integer("sensor.comedi.range", 0, 255).def(0).means("Comedi range index (must be the +-10 V range)")
                  .at<&Config::sensor, &S::comedi, &ComediConfig::range>());
  t.push_back(Key::choice("sensor.comedi.aref", {"ground", "common", "diff", "other"}).def("diff")
                  .means("analog reference").at<&Config::sensor, &S::comedi, &ComediConfig::aref>());
  t.push_back(Key::integer("sensor.comedi.buffer_scans", 16, 1048576).def(4096)
                  .means("streaming buffer size, in 6-channel scans")
                  .at<&Config::sensor, &S::comedi, &ComediConfig::buffer_scans>());
  t.push_back(Key::section("sensor.calibration").means("volts -> (N, N m) in S").after(readers::calibration));
  t.push_back(Key::custom("sensor.calibration.matrix", "6x6 floats", readers::calibration_matrix)
                  .def_value(matrix_value(default_calibration_matrix()), "the FT8578 UserAxis rows")
                  .means("volts (G0..G5) -> [Fx, Fy, Fz] N, [Tx, Ty, Tz] N m in S; must be invertible (2-norm "
                         "condition number <= " + fmt_num(kMaxCalibrationCondition) + ")")
                  .at(matrix_at()));
  t.push_back(Key::string("sensor.calibration.serial").def("").means("sensor serial, informational")
                  .at<&Config::sensor, &S::calibration, &CalibrationConfig::serial>());
  t.push_back(Key::custom("sensor.bias", "auto | 6 floats", readers::bias).within(Range::closed(-10.0, 10.0)).in("V")
                  .def_value(Value{0, {}, "auto"}, "auto")
                  .means("gauge offsets; auto = taken hands-off at boot (and on the pendant's `bias`)").at(bias_at()));
  t.push_back(Key::number("sensor.bias_window_s", Range::closed(0.001, 2.0)).def(0.1).in("s")
                  .means("averaging window of the auto bias").at<&Config::sensor, &S::bias_window_s>());
  t.push_back(Key::section("sensor.deadband").required()
                  .means("smooth deadband on the operator wrench (0 = off)"));
  t.push_back(Key::number("sensor.deadband.force", Range::ge(0.0)).required().in("N")
                  .means("force deadband").at<&Config::sensor, &S::deadband, &DeadbandConfig::force>());
  t.push_back(Key::number("sensor.deadband.torque", Range::ge(0.0)).required().in("N m")
                  .means("torque deadband").at<&Config::sensor, &S::deadband, &DeadbandConfig::torque>());
  t.push_back(Key::section("sensor.limits").means("measuring range per axis; beyond it -> fault `sensor_range`"));
  t.push_back(Key::vector("sensor.limits.force", 3, Range::gt(0.0)).def({130, 130, 400}).in("N")
                  .means("|Fx|, |Fy|, |Fz|").at<&Config::sensor, &S::limits, &SensorLimitsConfig::force>());
  t.push_back(Key::vector("sensor.limits.torque", 3, Range::gt(0.0)).def({10, 10, 10}).in("N m")
                  .means("|Tx|, |Ty|, |Tz|").at<&Config::sensor, &S::limits, &SensorLimitsConfig::torque>());
  t.push_back(Key::number("sensor.saturation_v", Range::open_closed(0.0, 10.0)).def(9.9).in("V")
                  .means("|V| at or above which a channel counts as saturated -> `sensor_saturated`")
                  .at<&Config::sensor, &S::saturation_v>());
  t.push_back(Key::section("sensor.stuck").means("stuck-channel detection -> fault `sensor_stuck`"));
  t.push_back(Key::boolean("sensor.stuck.enabled").def(false).means("detection on")
                  .at<&Config::sensor, &S::stuck, &StuckConfig::enabled>());
  t.push_back(Key::number("sensor.stuck.window_s", Range::open_closed(0.0, 60.0)).def(0.5).in("s")
                  .means("time a channel must stay constant").at<&Config::sensor, &S::stuck, &StuckConfig::window_s>());
  t.push_back(Key::integer("sensor.stuck.tolerance_counts", 0, 65535).def(0)
                  .means("ADC counts of change still counted as constant")
                  .at<&Config::sensor, &S::stuck, &StuckConfig::tolerance_counts>());
  t.push_back(Key::integer("sensor.missing_limit", 1, 1000000).def(50)
                  .means("consecutive 10 kHz slots without a scan -> `sensor_read`")
                  .at<&Config::sensor, &S::missing_limit>());
  drift(t);
}

void tools(T& t) {
  t.push_back(Key::section("robot").required().means("the robot").read_on("board/robot.md"));
  t.push_back(Key::choice("robot.model", {"comau_smart_six"}).def("comau_smart_six")
                  .means("COMAU Smart SiX 6-1.4, the only model").at<&Config::robot, &RobotConfig::model>());
  t.push_back(Key::pose("robot.flange_to_sensor").required().means("S w.r.t. the flange")
                  .at<&Config::robot, &RobotConfig::flange_to_sensor>());
  t.push_back(Key::section("tool").required().means("the real tool and handle mounted on the sensor"));
  t.push_back(Key::number("tool.mass", Range::closed(0.0, 100.0)).required().in("kg")
                  .means("its weight is compensated").at<&Config::tool, &ToolConfig::mass>());
  t.push_back(Key::vector("tool.com", 3, Range::closed(-10.0, 10.0)).required().in("m")
                  .means("its centre of mass, in S").at<&Config::tool, &ToolConfig::com>());
  t.push_back(Key::pose("tool.grasp").required().means("P (the grasp point) w.r.t. S")
                  .at<&Config::tool, &ToolConfig::grasp>());
  t.push_back(Key::pose("tool.tcp").required().means("the TCP w.r.t. P").at<&Config::tool, &ToolConfig::tcp>());
  t.push_back(Key::list("tool.monitored_points", "list of at most " + std::to_string(kMaxMonitoredPoints) + " [x, y, z]",
                        readers::monitored_points)
                  .within(Range::closed(-10.0, 10.0)).in("m").def_value(Value{}, "[]")
                  .means("extra points of the tool, in P, kept under the speed limit and inside the walls")
                  .at(points_at()));
}

void virtual_tool(T& t) {
  using V = VirtualToolConfig;
  t.push_back(Key::section("virtual_tool").required()
                  .means("the virtual tool the operator feels (admittance, eqs 2-9)").after(readers::virtual_tool));
  t.push_back(Key::number("virtual_tool.mass", Range::open_closed(0.0, 10000.0)).required().in("kg")
                  .means("m").at<&Config::virtual_tool, &V::mass>());
  t.push_back(Key::vector("virtual_tool.inertia", 3, Range::open_closed(0.0, 10000.0)).required().in("kg m^2")
                  .means("diagonal of P_I_B").at<&Config::virtual_tool, &V::inertia>());
  t.push_back(Key::vector("virtual_tool.com", 3, Range::closed(-10.0, 10.0)).required().in("m")
                  .means("P_r_B,P, its centre of mass w.r.t. P").at<&Config::virtual_tool, &V::com>());
  t.push_back(Key::boolean("virtual_tool.gravity").required().means("true = the operator feels its weight (m g)")
                  .at<&Config::virtual_tool, &V::gravity>());
  t.push_back(Key::section("virtual_tool.damping").required().means("constant damping"));
  t.push_back(Key::number("virtual_tool.damping.translational", Range::gt(0.0)).required().in("N s/m")
                  .means("D_t (used when variable_damping is absent)")
                  .at<&Config::virtual_tool, &V::damping, &DampingConfig::translational>());
  t.push_back(Key::number("virtual_tool.damping.rotational", Range::gt(0.0)).required().in("N m s/rad")
                  .means("D_r").at<&Config::virtual_tool, &V::damping, &DampingConfig::rotational>());
  using VD = VariableDampingConfig;
  t.push_back(Key::section("virtual_tool.variable_damping")
                  .means("eq (8): the friction falls from d_max at low speed to d_min")
                  .at<&Config::virtual_tool, &V::variable_damping, &VD::enabled>());
  t.push_back(Key::number("virtual_tool.variable_damping.d_min", Range::gt(0.0)).required().in("N s/m")
                  .means("D_min").at<&Config::virtual_tool, &V::variable_damping, &VD::d_min>());
  t.push_back(Key::number("virtual_tool.variable_damping.d_max", Range::gt(0.0)).required().in("N s/m")
                  .means("D_max").at<&Config::virtual_tool, &V::variable_damping, &VD::d_max>());
  t.push_back(Key::number("virtual_tool.variable_damping.v_min", Range::gt(0.0)).required().in("m/s")
                  .means("v_min").at<&Config::virtual_tool, &V::variable_damping, &VD::v_min>());
  t.push_back(Key::number("virtual_tool.variable_damping.v_max", Range::gt(0.0)).required().in("m/s")
                  .means("v_max").at<&Config::virtual_tool, &V::variable_damping, &VD::v_max>());
  t.push_back(Key::choice("virtual_tool.variable_damping.fit", {"v_max", "v_min"}).def("v_max")
                  .means("v_max: D(v_max) = 1.01 d_min; v_min: D(v_min) = 0.99 d_max")
                  .at<&Config::virtual_tool, &V::variable_damping, &VD::fit>());
  using SL = SpeedLimitConfig;
  t.push_back(Key::section("virtual_tool.speed_limit").means("eq (9): the friction rises to d_safe around v_safe")
                  .at<&Config::virtual_tool, &V::speed_limit, &SL::enabled>());
  t.push_back(Key::number("virtual_tool.speed_limit.v_safe", Range::open_closed(0.0, 10.0)).required().in("m/s")
                  .means("centre of the rise (b3)").at<&Config::virtual_tool, &V::speed_limit, &SL::v_safe>());
  t.push_back(Key::number("virtual_tool.speed_limit.d_safe", Range::gt(0.0)).required().in("N s/m")
                  .means("D_safe (b1)").at<&Config::virtual_tool, &V::speed_limit, &SL::d_safe>());
  t.push_back(Key::number("virtual_tool.speed_limit.dv_safe", Range::open_closed(0.0, 10.0)).required().in("m/s")
                  .means("width of the rise (b2 = 2 / dv_safe)")
                  .at<&Config::virtual_tool, &V::speed_limit, &SL::dv_safe>());
}

void stability(T& t) {
  using V = VirtualToolConfig;
  using SS = control::StabilitySpec;
  t.push_back(Key::section("virtual_tool.stability").means(
      "the stability observer: absent = on with these defaults (README, \"Stability observer\")"));
  t.push_back(Key::boolean("virtual_tool.stability.enabled").def(true)
                  .means("false = adapt stays 1 (the index is still computed and logged)")
                  .at<&Config::virtual_tool, &V::stability, &SS::enabled>());
  t.push_back(Key::vector("virtual_tool.stability.band_hz", 2, Range::open_closed(0.0, 100.0)).def({15, 60}).in("Hz")
                  .means("the band, low < high (2nd-order high-pass, 1st-order low-pass)").at(band_at()));
  t.push_back(Key::number("virtual_tool.stability.window_s", Range::closed(0.02, 5.0)).def(0.1).in("s")
                  .means("averaging time of the band power").at<&Config::virtual_tool, &V::stability, &SS::window_s>());
  t.push_back(Key::number("virtual_tool.stability.threshold_w", Range::open_closed(0.0, 1000.0)).def(0.04).in("W")
                  .means("generated band power at which the index reaches 1")
                  .at<&Config::virtual_tool, &V::stability, &SS::threshold_w>());
  t.push_back(Key::number("virtual_tool.stability.rise_s", Range::closed(0.005, 10.0)).def(0.1).in("s")
                  .means("adapt doubles every rise_s while the index is >= 1")
                  .at<&Config::virtual_tool, &V::stability, &SS::rise_s>());
  t.push_back(Key::number("virtual_tool.stability.adapt_max", Range::open_closed(1.0, 1000.0)).def(20.0)
                  .means("largest factor").at<&Config::virtual_tool, &V::stability, &SS::adapt_max>());
  t.push_back(Key::number("virtual_tool.stability.hold_s", Range::closed(0.0, 60.0)).def(1.0).in("s")
                  .means("quiet time (index < 0.5) before adapt relaxes")
                  .at<&Config::virtual_tool, &V::stability, &SS::hold_s>());
  t.push_back(Key::number("virtual_tool.stability.relax_s", Range::closed(0.01, 600.0)).def(2.0).in("s")
                  .means("time constant of ln(adapt) back towards its floor")
                  .at<&Config::virtual_tool, &V::stability, &SS::relax_s>());
  t.push_back(Key::number("virtual_tool.stability.floor_keep", Range::closed(0.0, 1.0)).def(0.8)
                  .means("share of ln(adapt) kept as a floor after a detection")
                  .at<&Config::virtual_tool, &V::stability, &SS::floor_keep>());
  t.push_back(Key::number("virtual_tool.stability.floor_relax_s", Range::closed(0.01, 3600.0)).def(20.0).in("s")
                  .means("time constant of the floor back to 1")
                  .at<&Config::virtual_tool, &V::stability, &SS::floor_relax_s>());
}

void edges(T& t) {
  using SF = SafetyConfig;
  using E = EdgesConfig;
  t.push_back(Key::section("safety.edges").means(
      "the edges of guiding: zones in front of the arm's reach, its singularities and every joint limit where the "
      "tool meets a soft wall; absent = these defaults (board/robot.md, \"Edges\")"));
  t.push_back(Key::number("safety.edges.joint_deg", Range::open_closed(0.0, 45.0)).def(10.0).in("deg")
                  .means("zone before each joint's stop line (1 deg inside safety.joint_margin_deg)")
                  .at<&Config::safety, &SF::edges, &E::joint_deg>());
  t.push_back(Key::number("safety.edges.reach_m", Range::open_closed(0.0, 0.3)).def(0.025).in("m")
                  .means("zone before the reach stop line (the wrist centre 0.02 m short of full stretch)")
                  .at<&Config::safety, &SF::edges, &E::reach_m>());
  t.push_back(Key::number("safety.edges.shoulder_m", Range::open_closed(0.0, 0.5)).def(0.10).in("m")
                  .means("zone before the shoulder stop line (the wrist centre 0.15 m from axis 1)")
                  .at<&Config::safety, &SF::edges, &E::shoulder_m>());
  t.push_back(Key::number("safety.edges.wrist_deg", Range::open_closed(0.0, 45.0)).def(10.0).in("deg")
                  .means("zone before the wrist stop line (|J5| = 10 deg)")
                  .at<&Config::safety, &SF::edges, &E::wrist_deg>());
  t.push_back(Key::number("safety.edges.stiffness", Range::open_closed(0.0, 20000.0)).def(2000.0).in("N/m")
                  .means("spring of the zones at P: the resisting force grows by this per metre of depth")
                  .at<&Config::safety, &SF::edges, &E::stiffness>());
  t.push_back(Key::number("safety.edges.damping", Range::closed(0.0, 5000.0)).def(600.0).in("N s/m")
                  .means("damper of the zones at P, against motion into an edge only")
                  .at<&Config::safety, &SF::edges, &E::damping>());
}

void walls_safety(T& t) {
  t.push_back(Key::list("walls", "list of at most " + std::to_string(control::kMaxWalls) + " walls", readers::walls)
                  .optional().means("soft walls acting on the TCP; absent = none"));
  t.push_back(Key::string("walls[].name").required().non_empty().means("its name, unique")
                  .at<&WallConfig::name>());
  t.push_back(Key::vector("walls[].point", 3, Range::closed(-100.0, 100.0)).required().in("m")
                  .means("a point on the plane, world").at<&WallConfig::point>());
  t.push_back(Key::vector("walls[].normal", 3, Range::any()).required()
                  .means("not zero, pointing into the allowed region; normalised on load").at<&WallConfig::normal>());
  t.push_back(Key::number("walls[].stiffness", Range::gt(0.0)).required().in("N/m").means("K")
                  .at<&WallConfig::stiffness>());
  t.push_back(Key::number("walls[].damping", Range::ge(0.0)).required().in("N s/m").means("D")
                  .at<&WallConfig::damping>());
  t.push_back(Key::number("walls[].max_force", Range::gt(0.0)).required().in("N").means("largest wall force")
                  .at<&WallConfig::max_force>());
  using SF = SafetyConfig;
  t.push_back(Key::section("safety").required().means("hard limits enforced by the safety slot"));
  t.push_back(Key::number("safety.max_tcp_speed", Range::open_closed(0.0, 0.25)).required().in("m/s")
                  .means("hard speed limit at P, the flange, the TCP and the monitored points")
                  .at<&Config::safety, &SF::max_tcp_speed>());
  t.push_back(Key::number("safety.max_penetration", Range::open_closed(0.0, 1.0)).required().in("m")
                  .means("hard containment behind every wall (TCP, flange)")
                  .at<&Config::safety, &SF::max_penetration>());
  t.push_back(Key::number("safety.stop_time_s", Range::closed(0.01, 0.5)).def(0.1).in("s")
                  .means("time allowed to bring the robot to a hold").at<&Config::safety, &SF::stop_time_s>());
  t.push_back(Key::vector("safety.max_joint_decel", 6, Range::open_closed(0.0, 1000.0)).def({20, 20, 20, 35, 45, 45})
                  .in("rad/s^2").means("joint deceleration of a hold").at<&Config::safety, &SF::max_joint_decel>());
  t.push_back(Key::number("safety.joint_margin_deg", Range::closed(0.0, 90.0)).def(2.0).in("deg")
                  .means("slow-down zone before each joint limit").at<&Config::safety, &SF::joint_margin_deg>());
  edges(t);
}

void guidance(T& t) {
  using M = GuidanceModeConfig;
  t.push_back(Key::section("guidance").means("guidance modes; absent = one mode `free`, every axis free "
                                             "(README, \"Guidance modes\")"));
  t.back().read = readers::guidance;
  t.push_back(Key::list("guidance.modes", "list of 1 to " + std::to_string(kMaxGuidanceModes) + " modes", nullptr)
                  .required().means("the first is active at boot; the pendant's `mode` button selects the next"));
  t.push_back(Key::string("guidance.modes[].name").required().non_empty()
                  .means("1.." + std::to_string(kMaxGuidanceNameChars) +
                         " letters, digits, _ and -, unique; the log's column `mode`")
                  .at<&M::name>());
  t.push_back(Key::custom("guidance.modes[].free", "6 flags", readers::mode_free).ints(0, 1).def({1, 1, 1, 1, 1, 1})
                  .means("[x, y, z, rx, ry, rz]: 1 free, 0 locked, at least one free; translations of P and "
                         "rotations about axes through P")
                  .at(free_at()));
  t.push_back(Key::choice("guidance.modes[].frame", {"world", "tool"}).def("world")
                  .means("the axes of the flags; tool = the TCP's axes at mode entry").at<&M::tool_frame>());
  t.push_back(Key::number("guidance.modes[].scale", Range::open_closed(0.0, 1.0)).def(1.0)
                  .means("factor on the operator's wrench (fine positioning)").at<&M::scale>());
  t.push_back(Key::number("guidance.modes[].max_speed", Range::gt(0.0)).def_of("safety.max_tcp_speed").in("m/s")
                  .means("speed limit of P, the flange, the TCP and the monitored points in this mode")
                  .at<&M::max_speed>());
  t.push_back(Key::choice("guidance.modes[].space", {"cartesian", "joint"}).def("cartesian")
                  .means("cartesian: `free` flags the axes of P; joint: `free` flags the joints J1..J6, each free joint "
                         "a virtual inertia with damping on tau = J^T w, the others locked (config/guidance.md)")
                  .at<&M::joint_space>());
  t.push_back(Key::vector("guidance.modes[].joint_inertia", 6, Range::open_closed(0.0, 1000.0))
                  .def({8, 8, 6, 0.3, 0.3, 0.2}).in("kg m^2")
                  .means("space joint: virtual inertia of each joint J1..J6").at<&M::joint_inertia>());
  t.push_back(Key::vector("guidance.modes[].joint_damping", 6, Range::open_closed(0.0, 10000.0))
                  .def({60, 60, 40, 3, 3, 2}).in("N m s/rad")
                  .means("space joint: virtual damping of each joint J1..J6").at<&M::joint_damping>());
}

void program_log(T& t) {
  using P = ProgramConfig;
  t.push_back(Key::section("program").means("teaching and playback").read_on("config/program.md"));
  t.push_back(Key::number("program.record_rate_hz", Range::closed(1.0, 500.0)).def(50.0).in("Hz")
                  .means("rate of the continuous path recording").at<&Config::program, &P::record_rate_hz>());
  t.push_back(Key::number("program.playback_speed", Range::closed(0.01, 1.0)).def(0.5)
                  .means("fraction of the joint / TCP speed limits used by playback")
                  .at<&Config::program, &P::playback_speed>());
  t.push_back(Key::number("program.playback_tolerance_m", Range::closed(1e-5, 0.001)).def(0.001).in("m")
                  .means("the TCP must pass each fine point within this")
                  .at<&Config::program, &P::playback_tolerance_m>());
  t.push_back(Key::number("program.blend", Range::closed(0.0, 1.0)).def(0.0).in("m")
                  .means("fly-by radius of points without `blend`: 0 = stop on each point, else at least "
                         "0.001 m (radii below playback_tolerance_m count as 0)")
                  .at<&Config::program, &P::blend>());
  t.push_back(Key::choice("program.move", {"joint", "linear"}).def("joint")
                  .means("motion towards points without `move` (taught points too)")
                  .at<&Config::program, &P::move_linear>());
  t.push_back(Key::number("program.path_tolerance", Range::closed(0.0001, 0.05)).def(0.002).in("m")
                  .means("significant points of a continuous recording: their playback passes within this of "
                         "every recorded sample")
                  .at<&Config::program, &P::path_tolerance>());
  t.push_back(Key::number("program.contact_force", Range::closed(5.0, 1000.0)).def(40.0).in("N")
                  .means("operator force at P that stops playback (fault `contact`)")
                  .at<&Config::program, &P::contact_force>());
  t.push_back(Key::number("program.contact_torque", Range::closed(0.5, 100.0)).def(4.0).in("N m")
                  .means("operator torque at P that stops playback (fault `contact`)")
                  .at<&Config::program, &P::contact_torque>());
  t.push_back(Key::number("program.force_search", Range::closed(0.001, 0.1)).def(0.02).in("m")
                  .means("force points: how far the TCP may advance along its z axis beyond the taught pose "
                         "without contact (then fault `contact_lost`)")
                  .at<&Config::program, &P::force_search>());
  t.push_back(Key::section("log").means("the run log of `wtp run`").read_on("config/log.md"));
  t.push_back(Key::integer("log.max_bytes", 1000000, INT64_MAX).def(100000000).in("bytes")
                  .means("size cap of one log file").at<&Config::log, &LogConfig::max_bytes>());
  t.push_back(Key::integer("log.keep", 1, 1000).def(5).means("rotated log files kept")
                  .at<&Config::log, &LogConfig::keep>());
}

std::vector<Key> build_table() {
  T t;
  ports(t);
  links(t);
  sensor(t);
  tools(t);
  virtual_tool(t);
  stability(t);
  walls_safety(t);
  guidance(t);
  program_log(t);
  return t;
}

// ------------------------------------------------------------------ rules

const char* const kCobKeys[] = {"can.torque_cob_id", "can.slot_cob_id", "can.bus_cob_id", "can.tool_cob_id"};

int64_t int_of(const Reading& r, const std::string& path) {
  Value v;
  const Key* k = find_key(path);
  k->access.get(&r.cfg, v);
  return v.i;
}

constexpr std::size_t kMaxInterfaceChars = 15;  // IFNAMSIZ - 1

void interface_length(Reading& r, const std::string& at) {
  if (r.got(at) == Got::ok && r.cfg.can.interface.size() > kMaxInterfaceChars) {
    r.error(at, "interface name longer than " + std::to_string(kMaxInterfaceChars) + " characters", r.cfg.can.interface);
    r.fail(at);
  }
}

// TPDO5..8: 0 (not sent) or an id of no other CANopen service of the node, distinct.
void cob_ids(Reading& r, const std::string& at) {
  if (r.got(at) != Got::ok) return;
  const int64_t v = int_of(r, at);
  const canopen::CobIdCheck c = v == 0 ? canopen::CobIdCheck::ok : canopen::check_tpdo_cob_id(uint32_t(v), r.cfg.can.node_id);
  bool repeated = false;
  for (const char* k : kCobKeys) {
    if (at == k) break;
    repeated |= v != 0 && r.got(k) == Got::ok && int_of(r, k) == v;
  }
  if (c != canopen::CobIdCheck::ok) {
    r.error(at, std::string("COB-ID is ") + canopen::to_string(c));
    r.fail(at);
  } else if (repeated) {
    r.error(at, "COB-ID already used by another can.*_cob_id");
    r.fail(at);
  }
}

// A deadband as large as the measuring range hides every wrench.
void deadband_in_range(Reading& r, const std::string&) {
  if (!r.section_ok("sensor.limits")) return;
  const SensorConfig& x = r.cfg.sensor;
  const double fmin = x.limits.force.minCoeff(), tmin = x.limits.torque.minCoeff();
  if (r.node("sensor.deadband.force") && x.deadband.force >= fmin)
    r.error("sensor.deadband.force", "must be < the smallest sensor.limits.force = " + fmt_num(fmin));
  if (r.node("sensor.deadband.torque") && x.deadband.torque >= tmin)
    r.error("sensor.deadband.torque", "must be < the smallest sensor.limits.torque = " + fmt_num(tmin));
}

const char* const kVd = "virtual_tool.variable_damping";

void d_ratio(Reading& r, const std::string& at) {
  const std::string dmin = std::string(kVd) + ".d_min", dmax = std::string(kVd) + ".d_max";
  if (r.got(dmin) != Got::ok || r.got(dmax) != Got::ok) return;
  if (control::friction_d_ratio_ok(r.cfg.virtual_tool.friction_spec())) return;
  const double k = control::kFrictionMinDMaxOverDMin, d = r.cfg.virtual_tool.variable_damping.d_min;
  r.error(dmax, "must be > " + fmt_num(k) + " * d_min = " + fmt_num(k * d) + " so that a2 > 0");
  r.fail(at);
}

void v_order(Reading& r, const std::string& at) {
  const std::string vmin = std::string(kVd) + ".v_min", vmax = std::string(kVd) + ".v_max";
  if (r.got(vmin) != Got::ok || r.got(vmax) != Got::ok) return;
  if (control::friction_v_order_ok(r.cfg.virtual_tool.friction_spec())) return;
  r.error(vmax, "must be > v_min = " + fmt_num(r.cfg.virtual_tool.variable_damping.v_min));
  r.fail(at);
}

void d_safe_above(Reading& r, const std::string& at) {
  const VirtualToolConfig& x = r.cfg.virtual_tool;
  const bool vd = x.variable_damping.enabled;
  if (r.got("virtual_tool.speed_limit.d_safe") != Got::ok) return;
  if (!r.section_ok(vd ? kVd : "virtual_tool.damping")) return;
  if (control::friction_d_safe_ok(x.friction_spec())) return;
  r.error("virtual_tool.speed_limit.d_safe", vd ? "must be > variable_damping.d_max = " + fmt_num(x.variable_damping.d_max)
                                                : "must be > damping.translational = " + fmt_num(x.damping.translational));
  r.fail(at);
}

void band_order(Reading& r, const std::string& at) {
  const control::StabilitySpec& s = r.cfg.virtual_tool.stability;
  if (r.got(at) == Got::ok && !(s.band_hi_hz > s.band_lo_hz)) {
    r.error(at, "the upper edge must be above the lower one");
    r.fail(at);
  }
}

void wall_names(Reading& r, const std::string& at) {
  if (r.got("walls[].name") != Got::ok) return;
  const WallConfig& w = *static_cast<const WallConfig*>(r.item);
  for (std::size_t j = 0; j < r.cfg.walls.size(); ++j)
    if (r.cfg.walls[j].name == w.name) {
      r.error("walls[].name", "duplicate wall name, also " + index_path("walls", j) + ".name");
      r.fail(at);
      return;
    }
}

void wall_normal(Reading& r, const std::string& at) {
  if (r.got("walls[].normal") != Got::ok) return;
  if (!(static_cast<const WallConfig*>(r.item)->normal.norm() > 1e-9)) {
    r.error("walls[].normal", "normal must not be zero");
    r.fail(at);
  }
}

bool mode_name_ok(const std::string& s) {
  if (s.empty() || s.size() > kMaxGuidanceNameChars) return false;
  for (char ch : s)
    if (!((ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') || ch == '_' || ch == '-'))
      return false;
  return true;
}

void mode_names(Reading& r, const std::string& at) {
  if (r.got(at) != Got::ok) return;
  const GuidanceModeConfig& m = *static_cast<const GuidanceModeConfig*>(r.item);
  if (!mode_name_ok(m.name)) {
    r.error(at, "expected 1 to " + std::to_string(kMaxGuidanceNameChars) +
                    " characters of letters, digits, '_' and '-'");
    r.fail(at);
    return;
  }
  for (std::size_t j = 0; j < r.cfg.guidance.modes.size(); ++j)
    if (r.cfg.guidance.modes[j].name == m.name) {
      r.error(at, "duplicate mode name, also " + index_path("guidance.modes", j) + ".name");
      r.fail(at);
      return;
    }
}

void mode_speed(Reading& r, const std::string& at) {
  const double vmax = r.cfg.safety.max_tcp_speed;
  if (r.got(at) != Got::ok || r.got("safety.max_tcp_speed") != Got::ok) return;
  if (!(static_cast<const GuidanceModeConfig*>(r.item)->max_speed <= vmax)) {
    r.error(at, "must be <= safety.max_tcp_speed = " + fmt_num(vmax));
    r.fail(at);
  }
}

// A joint-space mode's flags are joints: a tool frame means nothing there (checked once `space`,
// which the table reads after `frame`, is known; reported at `frame`).
void mode_joint_frame(Reading& r, const std::string& at) {
  const std::string frame = at.substr(0, at.size() - std::string("space").size()) + "frame";
  if (r.got(at) != Got::ok || r.got(frame) != Got::ok) return;
  const auto* m = static_cast<const GuidanceModeConfig*>(r.item);
  if (m->joint_space && m->tool_frame) {
    r.error(frame, "`frame: tool` has no meaning with `space: joint` (its flags are the joints J1..J6)");
    r.fail(frame);
  }
}

// The box's two UDP ports (the C4G exchange, the CAN-in-UDP bench port) are
// both bound on the host: one port cannot be both.
void udp_ports_differ(Reading& r, const std::string&) {
  if (r.got("c4g.port") != Got::ok || (r.node("can.udp_port") && r.got("can.udp_port") != Got::ok)) return;
  if (r.cfg.can.udp_port != r.cfg.c4g.port) return;
  const std::string got = std::to_string(r.cfg.can.udp_port);
  if (r.node("can.udp_port"))
    r.error("can.udp_port", "the CAN-in-UDP port must differ from c4g.port (both are UDP ports of the box)", got);
  else
    r.error("c4g.port", "must differ from can.udp_port (its default " + got + "; both are UDP ports of the box)", got);
}

// A fly-by radius is 0 or at least a millimetre (a smaller one is a typing error, never a blend).
void blend_radius(Reading& r, const std::string& at) {
  if (r.got(at) != Got::ok) return;
  const double b = r.cfg.program.blend;
  if (b != 0.0 && b < 0.001) {
    r.error(at, "must be 0 (no blend) or at least 0.001 m");
    r.fail(at);
  }
}

std::vector<Rule> build_rules() {
  const std::string k = fmt_num(control::kFrictionMinDMaxOverDMin);
  return {
      {{"can.interface"},
       "`can.interface` has at most " + std::to_string(kMaxInterfaceChars) + " characters (a Linux interface name)",
       interface_length},
      {{kCobKeys[0], kCobKeys[1], kCobKeys[2], kCobKeys[3]},
       "each of `can.torque_cob_id`, `can.slot_cob_id`, `can.bus_cob_id`, `can.tool_cob_id` is 0 or an id of no "
       "other CANopen service: 0x182..0x57F or 0x680..0x6DF, not 0x181 (the pendant), not one of the node's own "
       "PDO ids 0x180/0x200/.../0x500 + `can.node_id`; the ones not 0 are distinct",
       cob_ids},
      {{"sensor"},
       "`sensor.deadband.force` < the smallest `sensor.limits.force`, `sensor.deadband.torque` < the smallest "
       "`sensor.limits.torque` (a deadband as large as the range hides every wrench)",
       deadband_in_range},
      {{kVd}, "`virtual_tool.variable_damping.d_max` > " + k + " `d_min`, so that a2 > 0 with either fit", d_ratio},
      {{kVd}, "`virtual_tool.variable_damping.v_max` > `v_min`", v_order},
      {{"virtual_tool.speed_limit"},
       "`virtual_tool.speed_limit.d_safe` > `virtual_tool.variable_damping.d_max`, or > "
       "`virtual_tool.damping.translational` without variable damping",
       d_safe_above},
      {{"virtual_tool.stability.band_hz"}, "`virtual_tool.stability.band_hz`: the upper edge above the lower one",
       band_order},
      {{"walls[]"}, "`walls[].name`: no two walls share a name", wall_names},
      {{"walls[]"}, "`walls[].normal` is not zero", wall_normal},
      {{"guidance.modes[].name"},
       "`guidance.modes[].name`: 1 to " + std::to_string(kMaxGuidanceNameChars) +
           " letters, digits, `_` and `-`; no two modes share a name",
       mode_names},
      {{"guidance.modes[].max_speed"}, "`guidance.modes[].max_speed` <= `safety.max_tcp_speed`", mode_speed},
      {{"guidance.modes[].space"}, "`guidance.modes[].frame` is `world` in a mode with `space: joint`", mode_joint_frame},
      {{"can"}, "`can.udp_port` differs from `c4g.port` (both are UDP ports of the box)", udp_ports_differ},
      {{"program.blend"}, "`program.blend` is 0 (no blend) or at least 0.001 m", blend_radius},
  };
}

}  // namespace

// ------------------------------------------------------------------ lookup

const std::vector<Key>& key_table() {
  static const std::vector<Key> t = build_table();
  return t;
}

const std::vector<Rule>& rule_table() {
  static const std::vector<Rule> r = build_rules();
  return r;
}

int key_index(const std::string& path) {
  static const std::map<std::string, int> idx = [] {
    std::map<std::string, int> m;
    const std::vector<Key>& t = key_table();
    for (std::size_t i = 0; i < t.size(); ++i) m.emplace(t[i].path, int(i));
    return m;
  }();
  const auto it = idx.find(path);
  return it == idx.end() ? -1 : it->second;
}

const Key* find_key(const std::string& path) {
  const int i = key_index(path);
  return i < 0 ? nullptr : &key_table()[size_t(i)];
}

// ------------------------------------------------------------------ text

namespace {

std::string int_text(const Key& k, int64_t v) {
  if (!k.hex || v == 0) return std::to_string(v);
  char b[24];
  std::snprintf(b, sizeof b, "0x%llX", static_cast<unsigned long long>(v));
  return b;
}

std::string ints_text(const Key& k) {
  const bool lo = k.ilo != INT64_MIN, hi = k.ihi != INT64_MAX;
  if (lo && hi) return int_text(k, k.ilo) + ".." + int_text(k, k.ihi);
  if (lo) return ">= " + int_text(k, k.ilo);
  if (hi) return "<= " + int_text(k, k.ihi);
  return "";
}

std::string reals_text(const Range& r) {
  if (r.lo_set && r.hi_set) {
    if (r.lo_incl && r.hi_incl) return fmt_num(r.lo) + ".." + fmt_num(r.hi);
    return std::string(r.lo_incl ? "[" : "(") + fmt_num(r.lo) + ", " + fmt_num(r.hi) + (r.hi_incl ? "]" : ")");
  }
  if (r.lo_set) return std::string(r.lo_incl ? ">= " : "> ") + fmt_num(r.lo);
  if (r.hi_set) return std::string(r.hi_incl ? "<= " : "< ") + fmt_num(r.hi);
  return "";
}

std::string numbers_text(const std::vector<double>& x) {
  std::string s = "[";
  for (std::size_t i = 0; i < x.size(); ++i) s += (i ? ", " : "") + fmt_num(x[i]);
  return s + "]";
}

}  // namespace

std::string type_text(const Key& k) {
  switch (k.type) {
    case Type::section: return "";
    case Type::boolean: return "bool";
    case Type::integer: return "int";
    case Type::number: return "float";
    case Type::string: return "string";
    case Type::ipv4: return "IPv4";
    case Type::choice: return names_text(k.names, " | ");
    case Type::vector: return std::to_string(k.len) + " floats";
    case Type::pose: return "pose";
    case Type::list:
    case Type::custom: return k.type_text;
  }
  return "";
}

std::string range_text(const Key& k) {
  switch (k.type) {
    case Type::integer: return ints_text(k);
    case Type::number:
    case Type::vector: return reals_text(k.range);
    case Type::list:
    case Type::custom: return k.ilo != INT64_MIN || k.ihi != INT64_MAX ? ints_text(k) : reals_text(k.range);
    default: return "";
  }
}

std::string default_text(const Key& k) {
  if (k.need != Need::defaulted) return "";
  if (!k.def_text.empty()) return k.def_text;
  if (!k.def_key.empty()) return k.def_key;
  switch (k.type) {
    case Type::boolean: return k.dflt.i ? "true" : "false";
    case Type::integer: return int_text(k, k.dflt.i);
    case Type::number: return k.dflt.x.empty() ? "" : fmt_num(k.dflt.x[0]);
    case Type::string: return k.dflt.s.empty() ? "\"\"" : k.dflt.s;
    case Type::choice: return canonical(k, k.dflt).s;
    default: return k.dflt.s.empty() ? numbers_text(k.dflt.x) : k.dflt.s;
  }
}

std::string comment_head(const Key& k) {
  std::string h;
  for (const std::string& part : {type_text(k), range_text(k), k.unit})
    if (!part.empty()) h += (h.empty() ? "" : " ") + part;
  const std::string need = k.need == Need::required ? "required" : k.need == Need::optional ? "optional" : default_text(k);
  return h + (h.empty() ? "(" : " (") + need + ")";
}

const char* const kBeginMark = "<!-- key reference: written by build/wtp_keys from src/config/keys.cpp -->";
const char* const kEndMark = "<!-- end of the key reference -->";

namespace {

std::string cell(std::string s) {
  std::string o;
  for (char c : s) o += c == '|' ? std::string("\\|") : std::string(1, c);
  return o;
}

std::string sentence(std::string s) {
  if (!s.empty() && s[0] >= 'a' && s[0] <= 'z') s[0] = char(s[0] - 'a' + 'A');
  return s + ".";
}

// A repository path as a link from config/keys.md.
std::string link_from_config(const std::string& path) {
  return path.compare(0, 7, "config/") == 0 ? path.substr(7) : "../" + path;
}

bool under(const Key& k, const Key& top) {
  const std::string& p = top.path;
  return k.path.compare(0, p.size() + 1, p + ".") == 0 || k.path.compare(0, p.size() + 2, p + "[]") == 0;
}

// One top-level key: a heading with its need, its meaning, and a table of it and every key below it.
void write_group(std::ostream& os, const Key& top) {
  const std::string need = top.need == Need::required ? "required" : "optional";
  os << "\n### `" << top.path << "` (" << need << ")\n\n";
  if (top.type == Type::section) os << sentence(top.doc) << (top.see.empty() ? "" : " ");
  if (!top.see.empty()) os << "See [" << top.see << "](" << link_from_config(top.see) << ").";
  if (top.type == Type::section || !top.see.empty()) os << "\n\n";
  os << "| key | type | range | unit | default | meaning |\n|---|---|---|---|---|---|\n";
  for (const Key& k : key_table()) {
    if (!(under(k, top) || (&k == &top && top.type != Type::section))) continue;
    const std::string def =
        k.need == Need::required ? "required" : k.need == Need::optional ? "optional" : default_text(k);
    os << "| `" << k.path << "` | " << cell(k.type == Type::section ? "section" : type_text(k)) << " | "
       << cell(range_text(k)) << " | " << cell(k.unit) << " | " << cell(def) << " | " << cell(k.doc) << " |\n";
  }
}

}  // namespace

void write_reference(std::ostream& os) {
  os << kBeginMark << "\n";
  os << "\n## Keys\n\n"
        "Every key with its type, range, unit, default and meaning, in the order the loader reads them. "
        "`required`: must be written (inside its section, when the section is given); `optional`: may be "
        "left out, and its absence has the meaning given; otherwise the key may be left out and takes its "
        "default.\n\n"
        "Types: `bool` is true or false; `int` an integer (decimal, `0x` hex, `0o` octal or an integral "
        "exponent such as `100e6`); `float` a finite number; `N floats` a sequence of N numbers; `IPv4` a "
        "dotted-decimal address; `a | b` one of the names; `pose` a mapping `{xyz: [x, y, z], rpy: [roll, "
        "pitch, yaw]}`, both required, xyz in m each in " +
            reals_text(pose_xyz_range()) + ", rpy in rad each in " + fmt_num(pose_rpy_range().lo / kPi) + " pi.." +
            fmt_num(pose_rpy_range().hi / kPi) +
            " pi (R = Rz(yaw) Ry(pitch) Rx(roll)); `section` a mapping of the keys below it. Ranges: `a..b` "
            "from a to b, `(a, b]` above a up to b, `> a`, `>= a`; the range of a sequence holds for each of "
            "its numbers. A list item's keys are written `list[].key`.\n";
  for (const Key& k : key_table())
    if (k.parent().empty()) write_group(os, k);
  os << "\n### Rules across keys\n\nChecked on load beyond each key's type and range; each is reported at the "
        "key named first.\n\n";
  for (const Rule& r : rule_table()) os << "- " << r.text << "\n";
  os << "\n" << kEndMark << "\n";
}

}  // namespace keys
}  // namespace wtp
