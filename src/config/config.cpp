// Config loader: reads the keys of the key table (include/wtp/config/keys.hpp) with their types
// and ranges, the keys of a syntax of their own, the rules across keys, and
// the derived values (wall normals, friction coefficients eqs 8-9,
// calibration inverse).
#include "wtp/config/config.hpp"


#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>
#include <cstdio>
#include <map>
#include <ostream>

#include "wtp/config/keys.hpp"

namespace wtp {

const char* to_string(SensorBoard b) { return b == SensorBoard::comedi ? "comedi" : "sim"; }
const char* to_string(C4gBoard b) { return b == C4gBoard::udp ? "udp" : "sim"; }
const char* to_string(CanBoard b) {
  return b == CanBoard::socketcan ? "socketcan" : b == CanBoard::udp ? "udp" : "sim";
}
const char* to_string(Aref a) {
  static const char* const n[] = {"ground", "common", "diff", "other"};
  unsigned i = static_cast<unsigned>(a);
  return i < 4 ? n[i] : "?";
}
const char* to_string(FrictionFit f) { return f == FrictionFit::v_min ? "v_min" : "v_max"; }

Mat6 default_calibration_matrix() {
  // The ATI SI-130-10 calibration FT8578 (tests/data/FT8578-SI-130-10.cal),
  // its UserAxis rows (Fx Fy Fz Tx Ty Tz), volts -> N, N m.
  Mat6 C;
  C << -0.11562, -0.06102, 0.15054, -13.80428, -0.09449, 14.03035,  //
      0.09238, 16.01054, 0.02446, -8.05074, 0.15012, -8.06005,      //
      24.71959, -0.33527, 25.07417, -0.55206, 24.86714, -0.78715,   //
      0.00230, 0.19585, -0.72004, -0.07826, 0.72169, -0.12478,      //
      0.83393, -0.01320, -0.41312, 0.17997, -0.41133, -0.15503,     //
      -0.00314, -0.42802, 0.00102, -0.43048, 0.00629, -0.43589;
  return C;
}

CalibrationConfig::CalibrationConfig() : matrix(default_calibration_matrix()), matrix_inv(Mat6::Identity()) {}

control::FrictionSpec VirtualToolConfig::friction_spec() const {
  control::FrictionSpec fs;
  fs.damping_translational_nspm = damping.translational;
  fs.has_variable = variable_damping.enabled;
  fs.d_min_nspm = variable_damping.d_min;
  fs.d_max_nspm = variable_damping.d_max;
  fs.v_min_mps = variable_damping.v_min;
  fs.v_max_mps = variable_damping.v_max;
  fs.fit = variable_damping.fit;
  fs.has_speed_limit = speed_limit.enabled;
  fs.v_safe_mps = speed_limit.v_safe;
  fs.d_safe_nspm = speed_limit.d_safe;
  fs.dv_safe_mps = speed_limit.dv_safe;
  return fs;
}

std::string config_hash(const std::string& bytes) {
  uint64_t h = 0xcbf29ce484222325ull;  // FNV-1a 64 offset basis
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ull;  // FNV prime
  }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

namespace {

// Dotted-decimal IPv4 as inet_pton(AF_INET) reads it: four parts 0..255,
// digits only, no leading zero.
bool is_ipv4(const std::string& s) {
  int parts = 0;
  size_t i = 0;
  while (i <= s.size()) {
    size_t j = i;
    int v = 0;
    while (j < s.size() && s[j] >= '0' && s[j] <= '9' && j - i < 4) v = v * 10 + (s[j++] - '0');
    const size_t n = j - i;
    if (n == 0 || n > 3 || v > 255 || (n > 1 && s[i] == '0')) return false;
    ++parts;
    if (j == s.size()) break;
    if (s[j] != '.' || parts == 4) return false;
    i = j + 1;
  }
  return parts == 4;
}

std::string dir_of(const std::string& path) {
  std::size_t p = path.find_last_of('/');
  if (p == std::string::npos) return "";
  return path.substr(0, p + 1);
}

}  // namespace

// ------------------------------------------------------------------ the loader

namespace keys {

namespace {

// Looked up once: the rows under each mapping, the rules checked at each path,
// each row's name in its mapping.
struct Index {
  std::map<std::string, std::vector<int>> children;
  std::map<std::string, std::vector<int>> rules;
  std::vector<std::string> leaf;
};

const Index& index() {
  static const Index x = [] {
    Index i;
    const std::vector<Key>& t = key_table();
    for (std::size_t r = 0; r < t.size(); ++r) {
      i.children[t[r].parent()].push_back(int(r));
      i.leaf.push_back(t[r].leaf());
    }
    const std::vector<Rule>& rules = rule_table();
    for (std::size_t r = 0; r < rules.size(); ++r)
      for (const std::string& at : rules[r].at) i.rules[at].push_back(int(r));
    return i;
  }();
  return x;
}

const std::vector<int>& children_of(const std::string& prefix) {
  static const std::vector<int> none;
  const auto it = index().children.find(prefix);
  return it == index().children.end() ? none : it->second;
}

Req req_of(const Key& k) { return k.need == Need::required ? Req::required : Req::optional; }

}  // namespace

Reading::Reading(Config& c, Diagnostics& d, std::string n)
    : cfg(c), diag(d), name(std::move(n)), state_(key_table().size()) {}

void Reading::document(const Node& root) {
  if (root.is_null()) {
    diag.error(root.mark, "(document)", "empty configuration", "nothing");
    return;
  }
  MapReader top(&root, "", diag);
  if (!top.ok()) return;
  read_map(top, "");
}

void Reading::read_map(MapReader& m, const std::string& prefix) {
  reset_under(prefix);
  for (int row : children_of(prefix)) {
    read_key(m, row);
    const Key& k = key_table()[size_t(row)];
    if (k.type != Type::section) check_rules(k.path);  // a section's rules: at its end
  }
  m.finish();
  section_end(m, prefix);
}

void Reading::reset_under(const std::string& prefix) {
  for (int row : children_of(prefix)) state_[size_t(row)] = State{};
}

void Reading::section_end(MapReader& m, const std::string& prefix) {
  check_rules(prefix);
  const Key* s = find_key(prefix);
  if (s && s->then) s->then(*this, m, *s);
}

void Reading::check_rules(const std::string& at) {
  const auto it = index().rules.find(at);
  if (it == index().rules.end()) return;
  for (int r : it->second) rule_table()[size_t(r)].check(*this, at);
}

void* Reading::root_of(const Key& k) { return k.access.root == Root::config ? static_cast<void*>(&cfg) : item; }

// One key of mapping `m`: a section, a key with a reader of its own, or a
// value read by its type; a valid value is stored in its field.
bool Reading::read_key(MapReader& m, int row) {
  const Key& k = key_table()[size_t(row)];
  State& st = state_[size_t(row)];
  const char* leaf = index().leaf[size_t(row)].c_str();
  st = State{};
  st.shown = m.child(leaf);
  if (k.read) {
    const bool ok = k.read(*this, m, k);
    st.node = m.find(leaf);
    st.got = !ok ? Got::bad : st.node ? Got::ok : Got::absent;
    return ok;
  }
  if (k.type == Type::section) return read_section(m, row);
  Value v;
  bool ok = false;
  if (k.type == Type::pose) {
    ok = read_pose(m, k, v);
    st.node = m.find(leaf);
  } else {
    st.node = m.get(leaf, req_of(k));
    if (!st.node) {
      st.got = k.need == Need::required ? Got::bad : Got::absent;
      return k.need != Need::required;
    }
    ok = read_value(m, k, *st.node, st.shown, v);
  }
  if (!ok) {
    st.got = Got::bad;
    return false;
  }
  if (st.node && !st.node->is_null()) {
    void* root = root_of(k);
    if (root && k.access.set) k.access.set(root, v);
    st.got = Got::ok;
  }
  return true;
}

bool Reading::read_value(MapReader&, const Key& k, const Node& n, const std::string& path, Value& v) {
  switch (k.type) {
    case Type::boolean: {
      bool b = false;
      if (!read_bool(n, path, diag, b)) return false;
      v.i = b ? 1 : 0;
      return true;
    }
    case Type::integer:
      return read_int(n, path, diag, v.i, k.ilo, k.ihi);
    case Type::number:
      v.x.assign(1, 0.0);
      return read_double(n, path, diag, v.x[0], k.range);
    case Type::string:
      return read_string(n, path, diag, v.s, k.allow_empty);
    case Type::ipv4:
      if (!read_string(n, path, diag, v.s, false)) return false;
      if (!is_ipv4(v.s)) {
        diag.error(n.mark, path, "expected an IPv4 address like 192.168.0.2", n.describe());
        return false;
      }
      return true;
    case Type::choice: {
      int i = 0;
      if (!read_choice(n, path, diag, k.names, i)) return false;
      v.i = i;
      v.s = k.names[size_t(i)];
      return true;
    }
    case Type::vector:
      v.x.assign(size_t(k.len), 0.0);
      return read_doubles(n, path, diag, v.x.data(), k.len, k.range);
    default:
      return false;
  }
}

// A pose: a mapping {xyz, rpy}, both required.
bool Reading::read_pose(MapReader& m, const Key& k, Value& v) {
  const std::string leaf = k.leaf();
  const Node* n = m.get(leaf.c_str(), req_of(k));
  MapReader p(n, m.child(leaf.c_str()), diag, m.mark());
  if (!n && k.need == Need::required) p.disable();
  if (!p.ok()) return false;
  if (!p.present() && k.need != Need::required) return true;
  Vec3 xyz = Vec3::Zero(), rpy = Vec3::Zero();
  const bool a = p.vec<3>("xyz", xyz, pose_xyz_range(), Req::required);
  const bool b = p.vec<3>("rpy", rpy, pose_rpy_range(), Req::required);
  p.finish();
  v.x = {xyz.x(), xyz.y(), xyz.z(), rpy.x(), rpy.y(), rpy.z()};
  return a && b;
}

// A section: absent and optional, its keys keep their defaults; given (as a
// mapping, or empty where required), its keys are read.
bool Reading::read_section(MapReader& m, int row) {
  const Key& k = key_table()[size_t(row)];
  State& st = state_[size_t(row)];
  const char* leaf = index().leaf[size_t(row)].c_str();
  st.node = m.get(leaf, req_of(k));
  MapReader sub(st.node, st.shown, diag, m.mark());
  if (!st.node && k.need == Need::required) sub.disable();  // already reported as missing
  if (!sub.ok()) {
    st.got = Got::bad;
    return false;
  }
  if (!sub.present() && k.need != Need::required) {
    st.got = Got::absent;
    section_end(sub, k.path);
    return true;
  }
  st.got = Got::ok;
  if (sub.present() && k.access.set) {
    Value on;
    on.i = 1;
    k.access.set(&cfg, on);
  }
  read_map(sub, k.path);
  return true;
}

Got Reading::got(const std::string& path) const {
  const int row = key_index(path);
  return row < 0 ? Got::absent : state_[size_t(row)].got;
}

bool Reading::section_ok(const std::string& path) const {
  const int row = key_index(path);
  if (row < 0) return false;
  const State& st = state_[size_t(row)];
  if (st.got == Got::bad || !st.rules_ok) return false;
  if (st.got == Got::absent) return key_table()[size_t(row)].need != Need::required;
  for (int c : children_of(path)) {
    const State& cs = state_[size_t(c)];
    if (cs.got == Got::bad || !cs.rules_ok) return false;
    if (key_table()[size_t(c)].type == Type::section && !section_ok(key_table()[size_t(c)].path)) return false;
  }
  return true;
}

const Node* Reading::node(const std::string& path) const {
  const int row = key_index(path);
  return row < 0 ? nullptr : state_[size_t(row)].node;
}

std::string Reading::shown(const std::string& path) const {
  const int row = key_index(path);
  return row < 0 || state_[size_t(row)].shown.empty() ? path : state_[size_t(row)].shown;
}

void Reading::error(const std::string& path, const std::string& what, const std::string& got_text) {
  const Node* n = node(path);
  diag.error(n ? n->mark : Mark{}, shown(path), what, got_text);
}

void Reading::error(const std::string& path, const std::string& what) {
  const Node* n = node(path);
  error(path, what, n ? n->describe() : std::string("nothing"));
}

void Reading::fail(const std::string& path) {
  const int row = key_index(path);
  if (row >= 0) state_[size_t(row)].rules_ok = false;
}

// ------------------------------------------------- keys with a syntax of their own

namespace readers {

// `board`: sim | cell | {sensor, c4g, can}.
bool board(Reading& r, MapReader& m, const Key& k) {
  const std::string leaf = k.leaf(), p = m.child(leaf.c_str());
  const Node* n = m.get(leaf.c_str(), Req::required);
  if (!n) return false;
  BoardConfig& b = r.cfg.board;
  if (n->is_scalar()) {
    int i = 0;
    if (!read_choice(*n, p, r.diag, kBoards, i)) return false;
    if (i == 0) {
      b = BoardConfig{};
    } else {
      b.name = "cell";
      b.sensor = SensorBoard::comedi;
      b.c4g = C4gBoard::udp;
      b.can = CanBoard::socketcan;
    }
    return true;
  }
  MapReader br(n, p, r.diag);
  if (!br.ok()) return false;
  int s = 0, c = 0, can = 0;
  const bool ok_s = br.choice("sensor", kSensorBoards, s, Req::required);
  const bool ok_c = br.choice("c4g", kC4gBoards, c, Req::required);
  const bool ok_can = br.choice("can", kCanBoards, can, Req::required);
  br.finish();
  b.sensor = static_cast<SensorBoard>(s);
  b.c4g = static_cast<C4gBoard>(c);
  b.can = static_cast<CanBoard>(can);
  b.name = (b.all_sim()) ? "sim"
           : (b.sensor == SensorBoard::comedi && b.c4g == C4gBoard::udp && b.can == CanBoard::socketcan) ? "cell"
                                                                                                        : "custom";
  return ok_s && ok_c && ok_can;
}

// `c4g.sim`: resolved against the config file's directory here, its existence
// checked where files are read (wtp/files/files.hpp load_config).
bool c4g_sim(Reading& r, MapReader& m, const Key& k) {
  C4gConfig& x = r.cfg.c4g;
  const std::string leaf = k.leaf();
  if (!m.str(leaf.c_str(), x.sim, Req::optional, false)) return false;
  if (!x.sim.empty()) {
    x.sim_path = x.sim[0] == '/' ? x.sim : dir_of(r.name) + x.sim;
    x.sim_mark = m.mark_of(leaf.c_str());
  }
  return true;
}

bool channels(Reading& r, MapReader& m, const Key& k) {
  const std::string leaf = k.leaf();
  const Node* n = m.get(leaf.c_str());
  if (!n) return true;
  const std::string p = m.child(leaf.c_str());
  if (!n->is_sequence() || n->items.size() != 6) {
    r.diag.error(n->mark, p, "expected a sequence of 6 channel numbers", n->describe());
    return false;
  }
  std::array<int, 6> ch{};
  bool ok = true;
  for (std::size_t i = 0; i < 6; ++i) {
    int64_t v = 0;
    if (!read_int(n->items[i], index_path(p, i), r.diag, v, k.ilo, k.ihi)) {
      ok = false;
      continue;
    }
    ch[i] = static_cast<int>(v);
    for (std::size_t j = 0; j < i; ++j)
      if (ch[j] == ch[i]) {
        r.diag.error(n->items[i].mark, index_path(p, i), "channels must be distinct, same as " + index_path(leaf, j),
                     n->items[i].describe());
        ok = false;
        break;
      }
  }
  if (ok) r.cfg.sensor.comedi.channels = ch;
  return ok;
}

bool calibration_matrix(Reading& r, MapReader& m, const Key& k) {
  return m.mat6(k.leaf().c_str(), r.cfg.sensor.calibration.matrix);
}

void calibration(Reading& r, MapReader& m, const Key& k) {
  if (r.got(k.path + ".matrix") == Got::bad) return;
  CalibrationConfig& x = r.cfg.sensor.calibration;
  Eigen::JacobiSVD<Mat6> svd(x.matrix);
  const auto& s = svd.singularValues();
  double cond = s(5) > 0.0 ? s(0) / s(5) : INFINITY;
  x.condition = cond;
  if (!(cond <= kMaxCalibrationCondition)) {
    const Node* n = m.find("matrix");
    r.diag.error(n ? n->mark : m.mark(), m.child("matrix"),
                 "calibration matrix is not invertible (2-norm condition number above " +
                     fmt_num(kMaxCalibrationCondition) + ")",
                 std::isfinite(cond) ? "condition number " + fmt_num(cond) : std::string("a singular matrix"));
    return;
  }
  x.matrix_inv = x.matrix.inverse();
}

// `sensor.bias`: auto, or the six gauge offsets in volts.
bool bias(Reading& r, MapReader& m, const Key& k) {
  const std::string leaf = k.leaf();
  const Node* n = m.get(leaf.c_str());
  if (!n) return true;
  SensorConfig& x = r.cfg.sensor;
  if (n->is_scalar() && n->plain && n->value == "auto") {
    x.bias_auto = true;
    return true;
  }
  if (n->is_sequence()) {
    if (!read_vec<6>(*n, m.child(leaf.c_str()), r.diag, x.bias_v, k.range)) return false;
    x.bias_auto = false;
    return true;
  }
  r.diag.error(n->mark, m.child(leaf.c_str()), "expected auto or a sequence of 6 numbers (volts)", n->describe());
  return false;
}

bool monitored_points(Reading& r, MapReader& m, const Key& k) {
  const std::string leaf = k.leaf();
  const Node* n = m.get(leaf.c_str());
  if (!n || n->is_null()) return true;  // absent, or an empty list
  const std::string p = m.child(leaf.c_str());
  if (!n->is_sequence() || n->items.size() > kMaxMonitoredPoints) {
    r.diag.error(n->mark, p, "expected a sequence of at most " + std::to_string(kMaxMonitoredPoints) + " points [x, y, z]",
                 n->describe());
    return false;
  }
  std::vector<Vec3> pts;
  bool ok = true;
  for (std::size_t i = 0; i < n->items.size(); ++i) {
    Vec3 v;
    if (read_vec<3>(n->items[i], index_path(p, i), r.diag, v, k.range)) pts.push_back(v);
    else ok = false;
  }
  if (ok) r.cfg.tool.monitored_points = pts;
  return ok;
}

// `walls`: each item's keys from the table (walls[].*), its normal normalised.
bool walls(Reading& r, MapReader& m, const Key& k) {
  const std::string leaf = k.leaf();
  const Node* n = m.get(leaf.c_str());
  std::vector<WallConfig>& out = r.cfg.walls;
  out.clear();
  if (!n || n->is_null()) return true;
  const std::string p = m.child(leaf.c_str());
  if (!n->is_sequence()) {
    r.diag.error(n->mark, p, "expected a sequence of walls", n->describe());
    return false;
  }
  if (n->items.size() > size_t(control::kMaxWalls)) {
    r.diag.error(n->mark, p, "at most " + std::to_string(control::kMaxWalls) + " walls", n->describe());
    return false;
  }
  const std::size_t before = r.diag.size();
  for (std::size_t i = 0; i < n->items.size(); ++i) {
    MapReader item(&n->items[i], index_path(p, i), r.diag);
    if (!item.ok()) continue;
    WallConfig w;
    r.item = &w;
    r.read_map(item, k.path + "[]");
    r.item = nullptr;
    const double len = w.normal.norm();
    if (r.got(k.path + "[].normal") == Got::ok && len > 1e-9) w.normal /= len;
    out.push_back(w);
  }
  return r.diag.size() == before;
}

// `guidance` (README "Guidance modes"): read after `safety`, whose
// max_tcp_speed is every mode's default max_speed.
bool guidance(Reading& r, MapReader& m, const Key& k) {
  GuidanceConfig& out = r.cfg.guidance;
  const double vmax = r.cfg.safety.max_tcp_speed;
  out.modes.assign(1, GuidanceModeConfig{});
  out.modes[0].max_speed = vmax;
  const std::string leaf = k.leaf();
  const Node* n = m.get(leaf.c_str());
  if (!n) return true;
  MapReader g(n, m.child(leaf.c_str()), r.diag);
  if (!g.ok()) return false;
  const Node* list = g.get("modes", Req::required);
  g.finish();
  if (!list) return false;
  const std::string lp = g.child("modes");
  if (!list->is_sequence() || list->items.empty() || list->items.size() > kMaxGuidanceModes) {
    r.diag.error(list->mark, lp, "expected a sequence of 1 to " + std::to_string(kMaxGuidanceModes) + " modes",
                 list->describe());
    return false;
  }
  out.modes.clear();
  const std::size_t before = r.diag.size();
  for (std::size_t i = 0; i < list->items.size(); ++i) {
    MapReader item(&list->items[i], index_path(lp, i), r.diag);
    if (!item.ok()) continue;
    GuidanceModeConfig mode;
    mode.max_speed = vmax;
    r.item = &mode;
    r.read_map(item, k.path + ".modes[]");
    r.item = nullptr;
    out.modes.push_back(mode);
  }
  return r.diag.size() == before;
}

// `guidance.modes[].free`: six flags, at least one free.
bool mode_free(Reading& r, MapReader& m, const Key& k) {
  const std::string leaf = k.leaf();
  const Node* f = m.get(leaf.c_str());
  if (!f) return true;
  GuidanceModeConfig& mode = *static_cast<GuidanceModeConfig*>(r.item);
  const std::string fp = m.child(leaf.c_str());
  if (!f->is_sequence() || f->items.size() != 6) {
    r.diag.error(f->mark, fp, "expected 6 flags [x, y, z, rx, ry, rz], each 1 (free) or 0 (locked)", f->describe());
    return false;
  }
  bool ok = true, any = false;
  for (std::size_t i = 0; i < 6; ++i) {
    int64_t v = 0;
    if (!read_int(f->items[i], index_path(fp, i), r.diag, v, k.ilo, k.ihi)) {
      ok = false;
      continue;
    }
    mode.free[i] = v == 1;
    any = any || v == 1;
  }
  if (ok && !any) {
    r.diag.error(f->mark, fp, "at least one axis must be free", f->describe());
    return false;
  }
  return ok;
}

// The derived coefficients of eqs (8)-(9), when every friction key passed: the control module's formulas.
void virtual_tool(Reading& r, MapReader&, const Key& k) {
  const std::string vd = k.path + ".variable_damping";
  if (!(r.section_ok(k.path + ".damping") && r.section_ok(vd) && r.section_ok(k.path + ".speed_limit"))) return;
  VirtualToolConfig& x = r.cfg.virtual_tool;
  x.friction = control::make_friction(x.friction_spec());
  if (x.variable_damping.enabled && (!std::isfinite(x.friction.a2) || x.friction.a2 < 0.0)) {
    const Node* n = r.node(vd);
    r.diag.error(n ? n->mark : Mark{}, r.shown(vd), "friction coefficient a2 is not finite and positive",
                 fmt_num(x.friction.a2));
  }
}

}  // namespace readers
}  // namespace keys

namespace {

// `before`: diag.size() before parsing; `complete`: the tree is whole (maybe with
// duplicate keys etc. already reported), so it is checked to report everything at once.
bool load_impl(const std::string& text, const std::string& name, Config& out, Diagnostics& diag, std::size_t before,
               bool complete, const Node& root) {
  if (!complete) return false;
  Config c;
  keys::Reading l(c, diag, name);
  l.document(root);
  if (diag.size() != before) return false;
  c.source = name;
  c.hash = config_hash(text);
  out = std::move(c);
  return true;
}

}  // namespace

bool load_config_string(const std::string& text, const std::string& name, Config& out, Diagnostics& diag) {
  return load_document(text, name, parse_limits(InputKind::config), diag, [&](const ParsedDocument& d) {
    return load_impl(text, d.name, out, diag, d.errors_before, d.complete, d.root);
  });
}

// ------------------------------------------------------------------ summary

namespace {
std::string v3(const Vec3& v) { return "[" + fmt_num(v.x()) + ", " + fmt_num(v.y()) + ", " + fmt_num(v.z()) + "]"; }
std::string v6(const Vec6& v) {
  std::string s = "[";
  for (int i = 0; i < 6; ++i) s += (i ? ", " : "") + fmt_num(v[i]);
  return s + "]";
}
std::string fmt_g4(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}
std::string xr(const XyzRpy& x) { return "xyz " + v3(x.xyz) + " m, rpy " + v3(x.rpy) + " rad"; }
}  // namespace

void print_config_summary(const Config& c, std::ostream& os) try {
  os << "config: " << c.source << " (hash " << c.hash << ")\n";
  os << "board: " << c.board.name << " (sensor " << to_string(c.board.sensor) << ", c4g " << to_string(c.board.c4g)
     << ", can " << to_string(c.board.can) << ")\n";
  os << "robot: " << c.robot.model << ", flange_to_sensor " << xr(c.robot.flange_to_sensor) << "\n";
  os << "c4g: bind " << c.c4g.bind << ":" << c.c4g.port << ", peer " << c.c4g.peer << ", missed_limit "
     << c.c4g.missed_limit << ", stall_fault "
     << (c.c4g.stall_fault == C4gConfig::StallFault::always  ? "always"
         : c.c4g.stall_fault == C4gConfig::StallFault::never ? "never"
                                                             : "auto")
     << ", simulated controller "
     << (c.c4g.sim_path.empty() ? std::string("built-in defaults") : c.c4g.sim_path) << "\n";
  os << "can: " << c.can.interface << ", node_id 0x" << std::hex << c.can.node_id << std::dec << ", heartbeat "
     << c.can.heartbeat_ms << " ms, pendant timeout " << c.can.pendant_timeout_ms << " ms\n";
  auto cob = [](int id) {
    if (id == 0) return std::string("off");
    char b[8];
    std::snprintf(b, sizeof b, "0x%03X", id);
    return std::string(b);
  };
  os << "  canopen: " << (c.can.auto_start ? "operational" : "pre-operational") << " after boot-up, SDO timeout "
     << c.can.sdo_timeout_ms << " ms, TPDO5-8 (torque, slots, bus, tool) " << cob(c.can.torque_cob_id)
     << ", " << cob(c.can.slot_cob_id) << ", " << cob(c.can.bus_cob_id) << ", " << cob(c.can.tool_cob_id) << "\n";
  const SensorConfig& s = c.sensor;
  os << "sensor: " << (s.calibration.serial.empty() ? std::string("(no serial)") : s.calibration.serial)
     << ", calibration condition number " << fmt_g4(s.calibration.condition) << ", bias "
     << (s.bias_auto ? std::string("auto over ") + fmt_num(s.bias_window_s) + " s" : v6(s.bias_v) + " V")
     << ", deadband " << fmt_num(s.deadband.force) << " N / " << fmt_num(s.deadband.torque) << " N m\n";
  os << "  limits: force " << v3(s.limits.force) << " N, torque " << v3(s.limits.torque) << " N m, saturation "
     << fmt_num(s.saturation_v) << " V; comedi " << s.comedi.device << " subdevice " << s.comedi.subdevice
     << " aref " << to_string(s.comedi.aref) << "\n";
  const ToolConfig& t = c.tool;
  os << "tool: mass " << fmt_num(t.mass) << " kg, com " << v3(t.com) << " m (S)\n";
  os << "  grasp P in S: " << xr(t.grasp) << "\n  tcp in P: " << xr(t.tcp) << "\n";
  os << "  monitored points: " << t.monitored_points.size() << "\n";
  const VirtualToolConfig& v = c.virtual_tool;
  os << "virtual tool: mass " << fmt_num(v.mass) << " kg, inertia " << v3(v.inertia) << " kg m^2, com " << v3(v.com)
     << " m, gravity " << (v.gravity ? "on" : "off") << "\n";
  os << "  damping: translational " << fmt_num(v.damping.translational) << " N s/m, rotational "
     << fmt_num(v.damping.rotational) << " N m s/rad\n";
  if (v.variable_damping.enabled) {
    const VariableDampingConfig& d = v.variable_damping;
    os << "  variable damping (eq 8): d " << fmt_num(d.d_min) << ".." << fmt_num(d.d_max) << " N s/m, v "
       << fmt_num(d.v_min) << ".." << fmt_num(d.v_max) << " m/s, fit " << to_string(d.fit) << "\n";
  } else {
    os << "  variable damping: off\n";
  }
  if (v.speed_limit.enabled)
    os << "  speed limit (eq 9): v_safe " << fmt_num(v.speed_limit.v_safe) << " m/s, d_safe "
       << fmt_num(v.speed_limit.d_safe) << " N s/m, dv_safe " << fmt_num(v.speed_limit.dv_safe) << " m/s\n";
  else
    os << "  speed limit: off\n";
  const control::StabilitySpec& so = v.stability;
  os << "  stability observer: " << (so.enabled ? "on" : "off") << ", band " << fmt_num(so.band_lo_hz) << ".."
     << fmt_num(so.band_hi_hz) << " Hz, window " << fmt_num(so.window_s) << " s, threshold "
     << fmt_num(so.threshold_w) << " W, adapt up to " << fmt_num(so.adapt_max) << "\n";
  const control::FrictionParams& f = v.friction;
  os << "  friction: a1 " << fmt_num(f.a1) << " a2 " << fmt_num(f.a2) << " a3 " << fmt_num(f.a3) << " a4 "
     << fmt_num(f.a4) << " b1 " << fmt_num(f.b1) << " b2 " << fmt_num(f.b2) << " b3 " << fmt_num(f.b3) << "\n";
  os << "walls: " << c.walls.size() << "\n";
  for (const WallConfig& w : c.walls)
    os << "  " << w.name << ": point " << v3(w.point) << " m, normal " << v3(w.normal) << ", K " << fmt_num(w.stiffness)
       << " N/m, D " << fmt_num(w.damping) << " N s/m, max " << fmt_num(w.max_force) << " N\n";
  const SafetyConfig& sf = c.safety;
  os << "limits: max speed " << fmt_num(sf.max_tcp_speed) << " m/s (P, flange, TCP), max penetration "
     << fmt_num(sf.max_penetration) << " m, stop time " << fmt_num(sf.stop_time_s) << " s, joint margin "
     << fmt_num(sf.joint_margin_deg) << " deg\n";
  os << "  max joint decel " << v6(sf.max_joint_decel) << " rad/s^2\n";
  const EdgesConfig& ed = sf.edges;
  os << "  edges: zones joint " << fmt_num(ed.joint_deg) << " deg, reach " << fmt_num(ed.reach_m) << " m, shoulder "
     << fmt_num(ed.shoulder_m) << " m, wrist " << fmt_num(ed.wrist_deg) << " deg; K " << fmt_num(ed.stiffness)
     << " N/m, D " << fmt_num(ed.damping) << " N s/m\n";
  os << "guidance modes: " << c.guidance.modes.size() << " (the first at boot; pendant `mode` selects the next)\n";
  for (std::size_t i = 0; i < c.guidance.modes.size(); ++i) {
    const GuidanceModeConfig& m = c.guidance.modes[i];
    static const char* const axis[6] = {"x", "y", "z", "rx", "ry", "rz"};
    static const char* const joint[6] = {"J1", "J2", "J3", "J4", "J5", "J6"};
    std::string fr, lk;
    for (int k = 0; k < 6; ++k) {
      std::string& t = m.free[size_t(k)] ? fr : lk;
      t += (t.empty() ? "" : " ") + std::string(m.joint_space ? joint[k] : axis[k]);
    }
    os << "  " << i << " " << m.name << ": free [" << fr << "], locked [" << (lk.empty() ? "-" : lk) << "] in "
       << (m.joint_space ? "joint space" : m.tool_frame ? "tool (TCP axes at entry)" : "world") << ", scale " << fmt_num(m.scale) << ", max speed "
       << fmt_num(m.max_speed) << " m/s\n";
  }
  os << "program: record " << fmt_num(c.program.record_rate_hz) << " Hz, playback speed "
     << fmt_num(c.program.playback_speed) << ", tolerance " << fmt_num(c.program.playback_tolerance_m) << " m\n";
  os << "  blend " << fmt_num(c.program.blend) << " m, move " << (c.program.move_linear ? "linear" : "joint")
     << ", contact stop " << fmt_num(c.program.contact_force) << " N / " << fmt_num(c.program.contact_torque)
     << " N m\n";
  os << "rt: enforce " << (c.rt.enforce ? "yes" : "no") << ", priority " << c.rt.priority << ", cpu " << c.rt.cpu
     << "; exec overrun_limit " << c.exec.overrun_limit << ", overrun_fault "
     << (c.exec.overrun_fault == ExecConfig::OverrunFault::always  ? "always"
         : c.exec.overrun_fault == ExecConfig::OverrunFault::never ? "never"
                                                                   : "auto")
     << "; log max " << c.log.max_bytes << " B x " << c.log.keep
     << "\n";
} catch (...) {
  os << "(summary unavailable: out of memory)\n";
}

}  // namespace wtp
