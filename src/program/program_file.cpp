// Program file: loader and serializer (config/program.md).
#include "wtp/program/program_file.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "wtp/kin/kin.hpp"
#include "wtp/program/recorder.hpp"
#include "wtp/program/trajectory.hpp"

namespace wtp {

static_assert(kMaxProgramFilePoints == static_cast<std::size_t>(kMaxProgramPoints),
              "a program file holds what the playback holds");
static_assert(kMinPointSpeed_mps == kMinLegSpeed_mps && kMinBlend_m == kMinLegBlend_m && kMinDwell_s == kMinLegDwell_s,
              "the loader refuses what the trajectory generator refuses");

const char* to_string(MoveKind m) { return m == MoveKind::linear ? "linear" : "joint"; }

namespace {

// --------------------------------------------------------------------- loader

constexpr double kRadToDeg = 180.0 / kPi;

// Reads `points` / `path` item by item while parsing (see StreamedList).
class PointReader {
 public:
  // A field that is 0 (off) or at least `min`: anything between is refused at the field.
  bool zero_or_at_least(MapReader& r, const std::string& p, const char* key, double v, double min, const char* unit) {
    if (v == 0.0 || v >= min) return true;
    d_.error(r.mark_of(key), join_path(p, key), std::string("must be 0 or at least ") + fmt_num(min) + " " + unit,
             r.get(key)->describe());
    return false;
  }

  PointReader(Diagnostics& d, std::vector<ProgramPoint>& out, const Pose* flange_T_tcp)
      : d_(d), out_(out), tool_(flange_T_tcp) {}

  void on_item(const Node& item, const std::string& p) {
    MapReader r(&item, p, d_);
    if (!r.ok()) return;
    ProgramPoint pt;
    const bool tok = r.num("t", pt.t_s, Range::ge(0.0), Req::required) && r.get("t");
    const bool jok = r.vec<6>("joints", pt.joints, Range::closed(-100.0, 100.0), Req::required) && r.get("joints");
    const bool pok = r.vec<3>("tcp", pt.tcp, Range::closed(-100.0, 100.0), Req::required) && r.get("tcp");
    bool qok = false;
    Eigen::Matrix<double, 4, 1> q;
    if (r.vec<4>("quat", q, Range::closed(-1.0 - kProgramQuatTolerance, 1.0 + kProgramQuatTolerance), Req::required) &&
        r.get("quat")) {
      double norm = q.norm();
      if (!(std::fabs(norm - 1.0) <= kProgramQuatTolerance)) {
        d_.error(r.mark_of("quat"), join_path(p, "quat"),
                 "must be a unit quaternion [w, x, y, z] (norm within 1e-6 of 1, norm is " + fmt_num(norm) + ")",
                 r.get("quat")->describe());
      } else {
        pt.quat = Quat(q[0], q[1], q[2], q[3]);  // kept as written (no renormalisation: exact round trip)
        qok = true;
      }
    }
    // config/program.md optional fields; absent = the defaults.
    int mv = 0;
    if (r.get("move") && r.choice("move", std::vector<std::string>{"joint", "linear"}, mv))
      pt.move = static_cast<MoveKind>(mv);
    double v = 0.0;
    if (r.get("speed") && r.num("speed", v, Range::closed(kMinPointSpeed_mps, kMaxPointSpeed_mps))) pt.speed_mps = v;
    if (r.get("blend") && r.num("blend", v, Range::closed(0.0, kMaxBlend_m)) && zero_or_at_least(r, p, "blend", v, kMinBlend_m, "m"))
      pt.blend_m = v;
    if (r.get("dwell") && r.num("dwell", v, Range::closed(0.0, kMaxDwell_s)) && zero_or_at_least(r, p, "dwell", v, kMinDwell_s, "s"))
      pt.dwell_s = v;
    if (r.get("force") && r.num("force", v, Range::closed(0.0, kMaxPointForce_n))) {
      pt.force_n = v;
      pt.force_mark = r.mark_of("force");
    }
    pt.mark = item.mark;
    r.finish();
    if (jok) check_limits(*r.get("joints"), join_path(p, "joints"), pt.joints);
    if (jok && tool_) check_fk(r, p, pt, pok, qok);
    if (tok) {
      if (have_prev_ && pt.t_s < prev_)
        d_.error(r.mark_of("t"), join_path(p, "t"), "times must not decrease, previous t = " + fmt_num(prev_),
                 r.get("t")->describe());
      prev_ = std::max(prev_, pt.t_s);
      have_prev_ = true;
    }
    out_.push_back(pt);
  }

 private:
  // Every joint within its limit (board/robot.md, kin::KinParams), at the joint's own position.
  void check_limits(const Node& n, const std::string& path, const Vec6& q) {
    for (int i = 0; i < 6; ++i) {
      const double lo = kin_.q_min_rad[i], hi = kin_.q_max_rad[i];
      if (q[i] >= lo - 1e-9 && q[i] <= hi + 1e-9) continue;
      char what[160];
      std::snprintf(what, sizeof what, "outside the joint limits of J%d, %.0f..%.0f deg (%.4f..%.4f rad); it is %.2f deg",
                    i + 1, lo * kRadToDeg, hi * kRadToDeg, lo, hi, q[i] * kRadToDeg);
      const Node& item = n.items[static_cast<std::size_t>(i)];
      d_.error(item.mark, index_path(path, static_cast<std::size_t>(i)), what, item.describe());
    }
  }
  // tcp and quat against the forward kinematics of the joints with the configured tool.
  void check_fk(MapReader& r, const std::string& p, const ProgramPoint& pt, bool pok, bool qok) {
    const Pose T = kin::fk(kin_, pt.joints, *tool_);
    if (pok) {
      const double e = (T.p - pt.tcp).norm();
      if (!(e <= kProgramTcpTolerance_m)) {
        char what[200];
        std::snprintf(what, sizeof what,
                      "disagrees with the forward kinematics of its joints and the configured tool by %.3f mm "
                      "(more than %.0f mm; they give [%.6f, %.6f, %.6f])",
                      e * 1e3, kProgramTcpTolerance_m * 1e3, T.p.x(), T.p.y(), T.p.z());
        d_.error(r.mark_of("tcp"), join_path(p, "tcp"), what, r.get("tcp")->describe());
      }
    }
    if (qok) {
      const Quat qf(T.R);
      const double dot = std::min(1.0, std::fabs(qf.normalized().dot(pt.quat.normalized())));
      const double ang = 2.0 * std::acos(dot);
      if (!(ang <= kProgramQuatAngleTolerance_rad)) {
        char what[200];
        std::snprintf(what, sizeof what,
                      "disagrees with the orientation of the forward kinematics of its joints and the configured tool "
                      "by %.3f deg (more than %.3f deg)",
                      ang * kRadToDeg, kProgramQuatAngleTolerance_rad * kRadToDeg);
        d_.error(r.mark_of("quat"), join_path(p, "quat"), what, r.get("quat")->describe());
      }
    }
  }

  Diagnostics& d_;
  std::vector<ProgramPoint>& out_;
  const Pose* tool_;
  kin::KinParams kin_{};
  bool have_prev_ = false;
  double prev_ = 0.0;
};

bool finish_load(Program& p, Diagnostics& d, std::size_t before, bool complete, const Node& root) {
  if (!complete) return false;
  if (root.is_null()) {
    d.error(root.mark, "(document)", "empty program file", "nothing");
    return false;
  }
  MapReader r(&root, "", d);
  if (r.ok()) {
    int m = 0;
    if (r.choice("robot", std::vector<std::string>{"comau_smart_six"}, m, Req::required)) p.robot = "comau_smart_six";
    r.str("created", p.created);
    for (const char* key : {"points", "path"}) {
      const Node* n = r.get(key, std::string(key) == "points" ? Req::required : Req::optional);
      if (n && !n->is_null() && !n->is_sequence())
        d.error(n->mark, key, "expected a sequence of points {t, joints, tcp, quat}", n->describe());
    }
    r.finish();
  }
  return d.size() == before;
}

// ------------------------------------------------------------------ serializer

void put_num(std::string& s, double v) {
  char buf[40];
  if (std::isnan(v)) std::snprintf(buf, sizeof buf, ".nan");
  else if (std::isinf(v)) std::snprintf(buf, sizeof buf, v > 0 ? ".inf" : "-.inf");
  else std::snprintf(buf, sizeof buf, "%.17g", v);
  s += buf;
}

template <typename V>
void put_list(std::string& s, const V& v, int n) {
  s += '[';
  for (int i = 0; i < n; ++i) {
    if (i) s += ", ";
    put_num(s, v[i]);
  }
  s += ']';
}

// Plain if it is a safe token (e.g. an ISO timestamp), else a double-quoted YAML string.
void put_str(std::string& s, const std::string& v) {
  auto alnum = [](char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9'); };
  bool plain = !v.empty() && (alnum(v[0]) || v[0] == '_') && v.back() != ':' && v != "null" && v != "Null" &&
               v != "NULL";
  for (char c : v)
    if (!(alnum(c) || c == '_' || c == '-' || c == ':' || c == '.' || c == '+')) plain = false;
  if (plain) {
    s += v;
    return;
  }
  s += '"';
  for (unsigned char c : v) {
    if (c == '"' || c == '\\') {
      s += '\\';
      s += static_cast<char>(c);
    } else if (c < 0x20 || c == 0x7f) {
      char b[8];
      std::snprintf(b, sizeof b, "\\x%02x", c);
      s += b;
    } else {
      s += static_cast<char>(c);
    }
  }
  s += '"';
}

void put_points(std::string& s, const char* name, const std::vector<ProgramPoint>& v) {
  s += name;
  if (v.empty()) {
    s += ": []\n";
    return;
  }
  s += ":\n";
  for (const ProgramPoint& p : v) {
    s += "  - {t: ";
    put_num(s, p.t_s);
    s += ", joints: ";
    put_list(s, p.joints, 6);
    s += ", tcp: ";
    put_list(s, p.tcp, 3);
    s += ", quat: ";
    const double q[4] = {p.quat.w(), p.quat.x(), p.quat.y(), p.quat.z()};
    put_list(s, q, 4);
    if (p.move) {
      s += ", move: ";
      s += to_string(*p.move);
    }
    if (p.speed_mps) {
      s += ", speed: ";
      put_num(s, *p.speed_mps);
    }
    if (p.blend_m) {
      s += ", blend: ";
      put_num(s, *p.blend_m);
    }
    if (p.dwell_s) {
      s += ", dwell: ";
      put_num(s, *p.dwell_s);
    }
    if (p.force_n) {
      s += ", force: ";
      put_num(s, *p.force_n);
    }
    s += "}\n";
  }
}

}  // namespace

bool load_program_string(const std::string& text, const std::string& name, Program& out, Diagnostics& diag,
                         const Pose* flange_T_tcp) {
  try {
    Program p;
    PointReader points(diag, p.points, flange_T_tcp), path(diag, p.path, flange_T_tcp);
    ParseLimits lim = parse_limits(InputKind::program);
    StreamedList lp;
    lp.path = "points";
    lp.max_items = kMaxProgramFilePoints;
    lp.noun = "points (the playback holds " + std::to_string(kMaxProgramFilePoints) + ")";
    lp.on_item = [&points](const Node& item, const std::string& ip, std::size_t) { points.on_item(item, ip); };
    StreamedList ls;
    ls.path = "path";
    ls.max_items = kMaxPathSamples;
    ls.noun = "path samples";
    ls.on_item = [&path](const Node& item, const std::string& ip, std::size_t) { path.on_item(item, ip); };
    lim.lists.push_back(std::move(lp));
    lim.lists.push_back(std::move(ls));
    return load_document(text, name, lim, diag, [&](const ParsedDocument& d) {
      if (!finish_load(p, diag, d.errors_before, d.complete, d.root)) return false;
      p.source = name;
      out = std::move(p);
      return true;
    });
  } catch (...) {
    diag.file = name;
    diag.error(Mark{1, 1}, "(document)", "out of memory while loading the program", "too large");
    return false;
  }
}

bool check_program_forces(const Program& p, double contact_force_n, Diagnostics& diag) {
  bool ok = true;
  diag.file = p.source;
  for (std::size_t i = 0; i < p.points.size(); ++i) {
    const ProgramPoint& pt = p.points[i];
    if (!pt.force_n || *pt.force_n <= 0.5 * contact_force_n) continue;
    diag.error(pt.force_mark, join_path(index_path("points", i), "force"),
               "must be at most " + fmt_num(0.5 * contact_force_n) + " N, half of program.contact_force",
               fmt_num(*pt.force_n));
    ok = false;
  }
  return ok;
}

std::string serialize_program(const Program& p) {
  std::string s;
  try {
    s.reserve(128 + 200 * (p.points.size() + p.path.size()));
    s += "# wtp taught program (config/program.md): t s, joints rad, tcp m (world), quat [w, x, y, z]\n";
    s += "robot: ";
    put_str(s, p.robot);
    s += "\ncreated: ";
    put_str(s, p.created);
    s += '\n';
    put_points(s, "points", p.points);
    put_points(s, "path", p.path);
  } catch (...) {
    s.clear();
  }
  return s;
}

}  // namespace wtp
