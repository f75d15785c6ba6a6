#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "wtp/files/files.hpp"
#include "wtp/app/export_cmd.hpp"
#include "wtp/program/pdl2.hpp"
#include "wtp/program/program_file.hpp"

using namespace wtp;

namespace {

constexpr double kDeg = 180.0 / kPi;

// ---------------------------------------------------------------------------
// Forward kinematics written here from the DH table of board/robot.md
// (standard DH, A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha), base rotated by pi about x).
// ---------------------------------------------------------------------------
Eigen::Isometry3d fk_contract(const Joints& q) {
  const double d[6] = {-0.450, 0, 0, -0.6471, 0, -0.095};
  const double a[6] = {0.150, 0.590, 0.130, 0, 0, 0};
  const double alpha[6] = {kPi / 2, kPi, -kPi / 2, -kPi / 2, kPi / 2, kPi};
  const double off[6] = {0, -kPi / 2, kPi / 2, 0, 0, kPi};
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.rotate(Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()));
  for (int i = 0; i < 6; ++i) {
    Eigen::Isometry3d A = Eigen::Isometry3d::Identity();
    A.rotate(Eigen::AngleAxisd(q[i] + off[i], Eigen::Vector3d::UnitZ()));
    A.translate(Eigen::Vector3d(a[i], 0, d[i]));
    A.rotate(Eigen::AngleAxisd(alpha[i], Eigen::Vector3d::UnitX()));
    T = T * A;
  }
  return T;
}

Eigen::Isometry3d iso(const Pose& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = p.R;
  T.translation() = p.p;
  return T;
}

Mat3 zyz_deg(double e1, double e2, double e3) {
  return (Eigen::AngleAxisd(e1 / kDeg, Vec3::UnitZ()) * Eigen::AngleAxisd(e2 / kDeg, Vec3::UnitY()) *
          Eigen::AngleAxisd(e3 / kDeg, Vec3::UnitZ()))
      .toRotationMatrix();
}

// ---------------------------------------------------------------------------
// A small PDL2 reader: statements one per line, `--` comments, the statements the export uses.
// ---------------------------------------------------------------------------
struct Motion {
  bool linear = false, fly = false, advance = false;
  std::array<double, 6> v{};  // joints (deg) or POS x, y, z (mm), e1, e2, e3 (deg)
  std::string cnfg;
  double fly_dist = -1.0;      // $FLY_DIST in force
  bool fly_dist_set = false;   // ... assigned since the previous motion
  double lin_spd = -1.0;       // $LIN_SPD in force
  bool lin_spd_set = false;    // ... assigned since the previous motion
  long delay_ms = -1;          // DELAY after this motion
};

struct Parsed {
  std::string program, end;
  bool begin = false, after_end = false;
  std::vector<Motion> motions;
  std::map<std::string, std::string> vars;  // $X := value (last, as text)
  bool tool_before_motion = false;
  std::array<double, 6> tool{};
  std::vector<std::string> errors;
};

std::vector<std::string> tokens(const std::string& line) {
  std::vector<std::string> t;
  size_t i = 0;
  while (i < line.size()) {
    const char c = line[i];
    if (std::isspace(static_cast<unsigned char>(c))) {
      ++i;
    } else if (c == '-' && i + 1 < line.size() && line[i + 1] == '-') {
      break;  // comment to the end of the line
    } else if (c == '\'') {
      const size_t j = line.find('\'', i + 1);
      t.push_back(line.substr(i, j == std::string::npos ? std::string::npos : j - i + 1));
      i = j == std::string::npos ? line.size() : j + 1;
    } else if (c == ':' && i + 1 < line.size() && line[i + 1] == '=') {
      t.push_back(":=");
      i += 2;
    } else if (std::isalnum(static_cast<unsigned char>(c)) || c == '$' || c == '_' || c == '.') {
      size_t j = i;
      while (j < line.size() && (std::isalnum(static_cast<unsigned char>(line[j])) || line[j] == '$' ||
                                 line[j] == '_' || line[j] == '.'))
        ++j;
      t.push_back(line.substr(i, j - i));
      i = j;
    } else {
      t.push_back(std::string(1, c));
      ++i;
    }
  }
  return t;
}

// Reads numbers `n1, n2, ...` (with signs) up to `close`; returns false on anything else.
bool numbers(const std::vector<std::string>& t, size_t& i, const std::string& close, std::vector<double>& out,
             std::string* tail = nullptr) {
  while (i < t.size() && t[i] != close) {
    if (t[i] == ",") {
      ++i;
      continue;
    }
    if (t[i].size() > 1 && t[i][0] == '\'') {
      if (tail) *tail = t[i];
      ++i;
      continue;
    }
    double sign = 1.0;
    if (t[i] == "-") {
      sign = -1.0;
      ++i;
    }
    if (i >= t.size()) return false;
    char* end = nullptr;
    const double v = std::strtod(t[i].c_str(), &end);
    if (end == t[i].c_str() || *end != '\0') return false;
    out.push_back(sign * v);
    ++i;
  }
  if (i >= t.size()) return false;
  ++i;  // the closing token
  return true;
}

bool pos_literal(const std::vector<std::string>& t, size_t& i, std::array<double, 6>& v, std::string& cnfg) {
  if (i + 1 >= t.size() || t[i] != "POS" || t[i + 1] != "(") return false;
  i += 2;
  std::vector<double> n;
  cnfg = "?";
  if (!numbers(t, i, ")", n, &cnfg) || n.size() != 6) return false;
  for (int k = 0; k < 6; ++k) v[size_t(k)] = n[size_t(k)];
  return true;
}

Parsed parse_pdl2(const std::string& text) {
  Parsed p;
  std::istringstream in(text);
  std::string line;
  double fly = -1.0, spd = -1.0;
  bool fly_set = false, spd_set = false;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    const std::vector<std::string> t = tokens(line);
    if (t.empty()) continue;
    auto err = [&](const std::string& m) { p.errors.push_back("line " + std::to_string(n) + ": " + m + ": " + line); };
    if (!p.end.empty()) {
      p.after_end = true;
      err("statement after END");
      continue;
    }
    if (t[0] == "PROGRAM") {
      if (t.size() != 2 || !p.program.empty()) err("bad PROGRAM");
      p.program = t.size() > 1 ? t[1] : "";
    } else if (t[0] == "BEGIN") {
      if (p.program.empty() || p.begin) err("BEGIN out of place");
      p.begin = true;
    } else if (t[0] == "END") {
      if (t.size() != 2) err("bad END");
      p.end = t.size() > 1 ? t[1] : "?";
    } else if (!p.begin) {
      err("statement before BEGIN");
    } else if (t[0][0] == '$' && t.size() >= 3 && t[1] == ":=") {
      std::string rest;
      for (size_t k = 2; k < t.size(); ++k) rest += t[k];
      p.vars[t[0]] = rest;
      if (t[0] == "$TOOL") {
        size_t i = 2;
        std::string cnfg;
        if (!pos_literal(t, i, p.tool, cnfg) || i != t.size()) err("bad $TOOL");
        if (p.motions.empty()) p.tool_before_motion = true;
      } else if (t[0] == "$FLY_DIST" || t[0] == "$LIN_SPD") {
        size_t i = 2;
        std::vector<double> v;
        std::vector<std::string> tt(t.begin(), t.end());
        tt.push_back(";");
        if (!numbers(tt, i, ";", v) || v.size() != 1) err("bad number");
        (t[0] == "$FLY_DIST" ? fly : spd) = v.empty() ? -1.0 : v[0];
        (t[0] == "$FLY_DIST" ? fly_set : spd_set) = true;
      }
    } else if (t[0] == "MOVE" || t[0] == "MOVEFLY") {
      Motion m;
      m.fly = t[0] == "MOVEFLY";
      size_t i = 1;
      if (i < t.size() && t[i] == "LINEAR") {
        m.linear = true;
        ++i;
      }
      if (i >= t.size() || t[i] != "TO") {
        err("MOVE without TO");
        continue;
      }
      ++i;
      if (m.linear) {
        if (!pos_literal(t, i, m.v, m.cnfg)) err("bad POS");
      } else {
        std::vector<double> j;
        if (i >= t.size() || t[i] != "{" || !numbers(t, ++i, "}", j) || j.size() != 6) err("bad joint literal");
        for (size_t k = 0; k < j.size() && k < 6; ++k) m.v[k] = j[k];
      }
      if (i < t.size() && t[i] == "ADVANCE") {
        m.advance = true;
        ++i;
      }
      if (i != t.size()) err("trailing tokens");
      if (m.fly != m.advance) err("MOVEFLY goes with ADVANCE");
      m.fly_dist = fly;
      m.fly_dist_set = fly_set;
      m.lin_spd = spd;
      m.lin_spd_set = spd_set;
      fly_set = spd_set = false;
      p.motions.push_back(m);
    } else if (t[0] == "DELAY") {
      if (t.size() != 2 || p.motions.empty()) {
        err("bad DELAY");
        continue;
      }
      p.motions.back().delay_ms = std::strtol(t[1].c_str(), nullptr, 10);
    } else {
      err("unknown statement");
    }
  }
  return p;
}

Pose tool_pose() {
  Pose t;
  t.p << 0.012, -0.034, 0.251;
  t.R = rpy_to_R(0.1, -0.2, 0.3);
  return t;
}

std::vector<MotionPoint> sample_program() {
  std::vector<MotionPoint> pts(7);
  pts[0].joints = kin::make_joints(0, 0, -kPi / 2, 0, kPi / 2, 0);  // home: TCP z straight down (ZYZ singular)
  pts[1].joints = kin::make_joints(0.3, 0.2, -1.4, 0.4, 1.1, -0.6);
  pts[1].blend_m = 0.03;
  pts[2].joints = kin::make_joints(0.35, 0.25, -1.3, 0.3, 1.0, -0.5);
  pts[2].move = MoveType::linear;
  pts[2].speed_mps = 0.2;
  pts[2].blend_m = 0.012;
  pts[3].joints = kin::make_joints(0.1, 0.3, -1.5, -0.2, 0.9, 0.4);
  pts[3].move = MoveType::linear;  // no speed: the default; no blend: program.blend
  pts[4].joints = kin::make_joints(-0.4, 0.1, -1.2, 0.1, 1.3, 3.5);  // J6 beyond 180 deg
  pts[4].dwell_s = 0.75;
  pts[4].blend_m = 0.05;  // a dwell makes it fine
  pts[5].joints = kin::make_joints(-0.5, 0.0, -1.6, 0.0, 1.4, 0.2);
  pts[5].move = MoveType::linear;
  pts[5].blend_m = 0.0;  // explicit fine point
  pts[6].joints = kin::make_joints(-0.2, -0.1, -1.7, 0.0, 1.2, 0.0);
  pts[6].blend_m = 0.02;  // the last point: fine anyway
  return pts;
}

}  // namespace

TEST(Pdl2, IndependentForwardKinematicsMatchesTheContractChecks) {
  const Eigen::Isometry3d T0 = fk_contract(Joints::Zero());
  EXPECT_NEAR((T0.translation() - Vec3(0.020, 0, 1.7821)).norm(), 0.0, 1e-9);
  const Eigen::Isometry3d Th = fk_contract(kin::make_joints(0, 0, -kPi / 2, 0, kPi / 2, 0));
  EXPECT_NEAR((Th.translation() - Vec3(0.7971, 0, 1.0750)).norm(), 0.0, 1e-9);
  EXPECT_NEAR(Th.linear().col(2).z(), -1.0, 1e-12);
}

TEST(Pdl2, ZyzAnglesReproduceTheRotationAlsoAtTheSingularity) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-kPi, kPi);
  for (int k = 0; k < 2000; ++k) {
    const Mat3 R = Eigen::Quaterniond::UnitRandom().toRotationMatrix();
    (void)u;
    const Vec3 e = zyz_from_R(R);
    EXPECT_GE(e.y(), 0.0);
    EXPECT_LE(e.y(), kPi);
    EXPECT_LT(rotation_angle(zyz_deg(e.x() * kDeg, e.y() * kDeg, e.z() * kDeg).transpose() * R), 1e-9);
  }
  // e2 = 0 and e2 = 180 deg: e1 = 0, e3 the whole turn about z, deterministically.
  for (double a : {-2.5, -0.3, 0.0, 1.0, 3.0}) {
    const Mat3 Rz = Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix();
    Vec3 e = zyz_from_R(Rz);
    EXPECT_EQ(e.x(), 0.0);
    EXPECT_EQ(e.y(), 0.0);
    EXPECT_NEAR(e.z(), a, 1e-12);
    const Mat3 Rd = Rz * Eigen::AngleAxisd(kPi, Vec3::UnitY()).toRotationMatrix();
    e = zyz_from_R(Rd);
    EXPECT_EQ(e.x(), 0.0);
    EXPECT_DOUBLE_EQ(e.y(), kPi);
    EXPECT_LT(rotation_angle(R_from_zyz(e).transpose() * Rd), 1e-12);
    EXPECT_EQ(zyz_from_R(Rd), zyz_from_R(Rd));  // same input, same output
  }
}

TEST(Pdl2, ExportReadsBackAsTheProgram) {
  Pdl2Options opt;
  opt.name = "PICK_01";
  opt.flange_T_tcp = tool_pose();
  opt.default_blend_m = 0.025;
  opt.default_speed_mps = 0.125;
  opt.origin = {"from test.yaml", "created 2026-12-12T10:00:00Z"};
  const std::vector<MotionPoint> pts = sample_program();
  std::string err = "x";
  const std::string text = export_pdl2(pts, opt, &err);
  ASSERT_FALSE(text.empty()) << err;
  EXPECT_TRUE(err.empty());
  const Parsed p = parse_pdl2(text);
  for (const std::string& e : p.errors) ADD_FAILURE() << e;
  EXPECT_EQ(p.program, "PICK_01");
  EXPECT_EQ(p.end, "PICK_01");
  EXPECT_TRUE(p.begin);
  EXPECT_NE(text.find("-- from test.yaml"), std::string::npos);
  // $TOOL before the first motion, reproducing the flange -> TCP transform.
  ASSERT_TRUE(p.tool_before_motion);
  EXPECT_LT((Vec3(p.tool[0], p.tool[1], p.tool[2]) / 1000.0 - tool_pose().p).norm(), 1e-6);
  EXPECT_LT(rotation_angle(zyz_deg(p.tool[3], p.tool[4], p.tool[5]).transpose() * tool_pose().R), 1e-5);
  EXPECT_EQ(p.vars.at("$FLY_TYPE"), "FLY_CART");
  EXPECT_EQ(p.vars.at("$TERM_TYPE"), "FINE");
  // One motion per point, in order.
  ASSERT_EQ(p.motions.size(), pts.size());
  // Point 0 and 3 without `blend`: program.blend (25 mm); 4 has a dwell, 5 is fine, 6 the last.
  const bool fly_want[7] = {true, true, true, true, false, false, false};
  const double fly_mm[7] = {25, 30, 12, 25, 0, 0, 0};
  for (size_t i = 0; i < pts.size(); ++i) {
    const Motion& m = p.motions[i];
    const MotionPoint& pt = pts[i];
    SCOPED_TRACE("point " + std::to_string(i));
    EXPECT_EQ(m.linear, pt.move == MoveType::linear);
    EXPECT_EQ(m.fly, fly_want[i]);
    if (m.fly) {
      EXPECT_TRUE(m.fly_dist_set);  // set right before it
      EXPECT_NEAR(m.fly_dist, fly_mm[i], 1e-9);
    }
    if (m.linear) {
      // POS = FK of the joints through the tool, mm; ZYZ angles give the FK rotation.
      const Eigen::Isometry3d X = fk_contract(pt.joints) * iso(tool_pose());
      EXPECT_LT((Vec3(m.v[0], m.v[1], m.v[2]) - 1000.0 * X.translation()).norm(), 1e-3);
      EXPECT_LT(rotation_angle(zyz_deg(m.v[3], m.v[4], m.v[5]).transpose() * X.linear()), 1e-5);
      EXPECT_GE(m.v[4], 0.0);
      EXPECT_LE(m.v[4], 180.0);
      EXPECT_EQ(m.cnfg, "''");
      const double want = pt.speed_mps > 0.0 ? pt.speed_mps : opt.default_speed_mps;
      EXPECT_NEAR(m.lin_spd, want, 1e-9);
      if (pt.speed_mps > 0.0) {
        EXPECT_TRUE(m.lin_spd_set);
      }
    } else {
      for (int j = 0; j < 6; ++j) EXPECT_NEAR(m.v[size_t(j)], pt.joints[j] * kDeg, 0.5e-4) << "J" << j + 1;
    }
    EXPECT_EQ(m.delay_ms, pt.dwell_s > 0.0 ? std::lround(1000.0 * pt.dwell_s) : -1);
  }
  EXPECT_NEAR(p.motions[4].v[5], 3.5 * kDeg, 0.5e-4);  // J6 = 200.5 deg as it is, not wrapped
  // Joints with at least four decimals.
  EXPECT_NE(text.find(", -34.3775}"), std::string::npos);  // J6 of point 1: -0.6 rad
}

TEST(Pdl2, RefusesBadProgramsWithTheKeyPath) {
  Pdl2Options opt;
  std::string err;
  EXPECT_TRUE(export_pdl2({}, opt, &err).empty());
  EXPECT_EQ(err, "points: the program has no points (got 0)");
  std::vector<MotionPoint> pts = sample_program();
  pts[2].joints[1] = std::nan("");
  EXPECT_TRUE(export_pdl2(pts, opt, &err).empty());
  EXPECT_EQ(err.rfind("points[2].joints[1]: not finite (got ", 0), 0u) << err;
  pts = sample_program();
  pts[3].joints[2] = 0.2;  // J3 above 0 deg
  EXPECT_TRUE(export_pdl2(pts, opt, &err).empty());
  EXPECT_EQ(err, "points[3].joints[2]: outside the joint limits -170..0 deg (got 11.4592 deg)");
  pts = sample_program();
  pts[5].dwell_s = -1.0;
  EXPECT_TRUE(export_pdl2(pts, opt, &err).empty());
  EXPECT_EQ(err, "points[5].dwell: must be >= 0 (got -1)");
  pts = sample_program();
  opt.name = "1ABC";
  EXPECT_TRUE(export_pdl2(pts, opt, &err).empty());
  EXPECT_NE(err.find("--name:"), std::string::npos);
  EXPECT_NE(err.find("(got 1ABC)"), std::string::npos);
  EXPECT_FALSE(pdl2_identifier_ok("A-B"));
  EXPECT_FALSE(pdl2_identifier_ok(std::string(32, 'A')));
  EXPECT_TRUE(pdl2_identifier_ok(std::string(31, 'A')));
  EXPECT_EQ(pdl2_name_from_path("/tmp/cell 3/2026-12-12.prog.yaml"), "P2026_12_12_prog");
  EXPECT_EQ(pdl2_name_from_path("weld.yaml"), "weld");
}

// ---------------------------------------------------------------------------
// The command
// ---------------------------------------------------------------------------

namespace {

std::string temp_path(const std::string& leaf) {
  return testing::TempDir() + "wtp_pdl2_" + std::to_string(::getpid()) + "_" + leaf;
}

std::string read_all(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

ExportOptions export_opts(const std::string& program, const std::string& format, const std::string& name,
                          const std::string& out) {
  ExportOptions o;
  o.program = program;
  o.format = format;
  o.name = name;
  o.out = out;
  return o;
}

// config/cell.yaml (from the repository root, or found from this file) with lines replaced
// (the line starting with the key); it names no simulated controller file.
std::string cell_text_with(const std::vector<std::pair<std::string, std::string>>& lines) {
  std::string here = __FILE__;
  std::ifstream f0("config/cell.yaml");
  const std::string path = f0 ? "config/cell.yaml" : here.substr(0, here.rfind("tests/unit/")) + "config/cell.yaml";
  std::string text = read_all(path);
  std::vector<std::pair<std::string, std::string>> all = lines;
  for (const auto& kv : all) {
    const size_t at = text.find("\n" + kv.first);
    if (at == std::string::npos) {
      ADD_FAILURE() << "no line " << kv.first;
      continue;
    }
    const size_t end = text.find('\n', at + 1);
    text = text.substr(0, at + 1) + kv.second + text.substr(end);
  }
  return text;
}

// A program file as the box writes it: joints and the TCP pose through the tool.
Program taught_program(const Pose& tool) {
  Program prog;
  prog.created = "2026-12-12T10:00:00Z";
  const std::vector<MotionPoint> pts = sample_program();
  for (size_t i = 0; i < pts.size(); ++i) {
    ProgramPoint p;
    p.t_s = 2.0 + double(i);
    p.joints = pts[i].joints;
    const Eigen::Isometry3d X = fk_contract(p.joints) * iso(tool);
    p.tcp = X.translation();
    p.quat = Quat(X.linear());
    prog.points.push_back(p);
  }
  return prog;
}

}  // namespace

TEST(Pdl2, ExportCommandWritesTheFileAtomicallyAndReadsBack) {
  const std::string in = temp_path("prog.yaml"), out = temp_path("prog.pdl");
  const Program prog = taught_program(tool_pose());
  ASSERT_TRUE(write_program_atomic(in, prog, nullptr));
  ASSERT_EQ(cmd_export(export_opts(in, "pdl2", "CELL_A", out)), 0);
  const Parsed p = parse_pdl2(read_all(out));
  for (const std::string& e : p.errors) ADD_FAILURE() << e;
  EXPECT_EQ(p.program, "CELL_A");
  // The tool comes from the program itself (its TCP poses against its joints).
  EXPECT_LT((Vec3(p.tool[0], p.tool[1], p.tool[2]) / 1000.0 - tool_pose().p).norm(), 1e-6);
  EXPECT_LT(rotation_angle(zyz_deg(p.tool[3], p.tool[4], p.tool[5]).transpose() * tool_pose().R), 1e-5);
  // Points without the new fields: joint motions, fine.
  ASSERT_EQ(p.motions.size(), prog.points.size());
  for (size_t i = 0; i < p.motions.size(); ++i) {
    EXPECT_FALSE(p.motions[i].linear);
    EXPECT_FALSE(p.motions[i].fly);
    for (int j = 0; j < 6; ++j) EXPECT_NEAR(p.motions[i].v[size_t(j)], prog.points[i].joints[j] * kDeg, 0.5e-4);
  }
  // stdout, with the name made from the file name.
  testing::internal::CaptureStdout();
  ASSERT_EQ(cmd_export(export_opts(in, "pdl2", "", "")), 0);
  const std::string text = testing::internal::GetCapturedStdout();
  const Parsed q = parse_pdl2(text);
  EXPECT_TRUE(q.errors.empty());
  EXPECT_EQ(q.program, pdl2_name_from_path(in));
  EXPECT_EQ(q.motions.size(), prog.points.size());
  std::remove(in.c_str());
  std::remove(out.c_str());
}

TEST(Pdl2, ExportCommandRefusesBadInputWithExitTwoAndOneLinePerProblem) {
  const std::string in = temp_path("bad.yaml"), out = temp_path("bad.pdl");
  Program prog = taught_program(tool_pose());
  ASSERT_TRUE(write_program_atomic(in, prog, nullptr));
  auto run = [&](const std::string& prog_path, const std::string& format, const std::string& name,
                 const std::string& o, std::string& err_text) {
    testing::internal::CaptureStderr();
    const int rc = cmd_export(export_opts(prog_path, format, name, o));
    err_text = testing::internal::GetCapturedStderr();
    return rc;
  };
  std::string e;
  EXPECT_EQ(run(in, "krl", "", out, e), 2);
  EXPECT_EQ(e, in + ":1:1: --format: unknown export format, pdl2 is the one there is (got krl)\n");
  EXPECT_EQ(run(in, "pdl2", "9LIVES", out, e), 2);
  EXPECT_EQ(e.rfind(in + ":1:1: --name: ", 0), 0u) << e;
  EXPECT_NE(e.find("(got 9LIVES)\n"), std::string::npos);
  EXPECT_EQ(run(temp_path("missing.yaml"), "pdl2", "", out, e), 2);
  EXPECT_NE(e.find("missing.yaml:"), std::string::npos) << e;
  EXPECT_EQ(run(in, "pdl2", "", "/nonexistent-dir/x.pdl", e), 2);
  EXPECT_EQ(e.rfind("/nonexistent-dir/x.pdl:1:1: --out: ", 0), 0u) << e;
  // A TCP that its joints and the tool of the first point do not give.
  prog.points[3].tcp.x() += 0.002;
  ASSERT_TRUE(write_program_atomic(in, prog, nullptr));
  EXPECT_EQ(run(in, "pdl2", "", out, e), 2);
  EXPECT_EQ(e.rfind(in + ":1:1: points[3].tcp: ", 0), 0u) << e;
  EXPECT_NE(e.find("(got 2.000 mm"), std::string::npos) << e;
  // Nothing was written for any of these.
  EXPECT_FALSE(std::ifstream(out).good());
  std::remove(in.c_str());
}

// A program file with the playback fields (README, "Production playback"): the sample program's
// points, each field written only where the point has it.
Program program_with_fields(const Pose& tool) {
  Program prog = taught_program(tool);
  const std::vector<MotionPoint> pts = sample_program();
  for (size_t i = 0; i < pts.size(); ++i) {
    ProgramPoint& p = prog.points[i];
    if (pts[i].move == MoveType::linear) p.move = MoveKind::linear;
    if (pts[i].speed_mps > 0.0) p.speed_mps = pts[i].speed_mps;
    if (pts[i].blend_m >= 0.0) p.blend_m = pts[i].blend_m;
    if (pts[i].dwell_s > 0.0) p.dwell_s = pts[i].dwell_s;
  }
  prog.points[6].move = MoveKind::joint;  // explicit joint: stays joint whatever program.move says
  return prog;
}

TEST(Pdl2, ExportCommandCarriesTheProgramFieldsAndTheConfiguredDefaults) {
  const std::string in = temp_path("fields.yaml"), out = temp_path("fields.pdl"), cfg = temp_path("cell.yaml");
  const Program prog = program_with_fields(tool_pose());
  ASSERT_TRUE(write_program_atomic(in, prog, nullptr));
  // The file round trip keeps the fields (the exporter reads the file, not this struct).
  {
    Program back;
    Diagnostics d;
    ASSERT_TRUE(load_program(in, back, d)) << d.str();
    ASSERT_TRUE(back.points[2].move && *back.points[2].move == MoveKind::linear);
    ASSERT_TRUE(back.points[4].dwell_s && *back.points[4].dwell_s == 0.75);
  }
  // Expected statements, from the fields and the defaults (program.blend b, program.move lin,
  // default speed v), worked out here point by point.
  struct Want {
    bool linear, fly;
    double fly_mm, spd;
    long delay;
  };
  auto expect = [&](const Parsed& p, const std::vector<Want>& w) {
    for (const std::string& e : p.errors) ADD_FAILURE() << e;
    ASSERT_EQ(p.motions.size(), w.size());
    for (size_t i = 0; i < w.size(); ++i) {
      SCOPED_TRACE("point " + std::to_string(i));
      const Motion& m = p.motions[i];
      EXPECT_EQ(m.linear, w[i].linear);
      EXPECT_EQ(m.fly, w[i].fly);
      EXPECT_EQ(m.advance, w[i].fly);
      if (w[i].fly) {
        EXPECT_NEAR(m.fly_dist, w[i].fly_mm, 1e-9);
      }
      if (w[i].linear) {
        EXPECT_NEAR(m.lin_spd, w[i].spd, 1e-9);
        const Eigen::Isometry3d X = fk_contract(prog.points[i].joints) * iso(tool_pose());
        EXPECT_LT((Vec3(m.v[0], m.v[1], m.v[2]) - 1000.0 * X.translation()).norm(), 1e-3);
        EXPECT_LT(rotation_angle(zyz_deg(m.v[3], m.v[4], m.v[5]).transpose() * X.linear()), 1e-5);
      } else {
        for (int j = 0; j < 6; ++j) EXPECT_NEAR(m.v[size_t(j)], prog.points[i].joints[j] * kDeg, 0.5e-4);
      }
      EXPECT_EQ(m.delay_ms, w[i].delay);
    }
  };
  // Without --config: blend 0, joint, 0.125 m/s for what a point leaves out.
  ASSERT_EQ(cmd_export(export_opts(in, "pdl2", "FIELDS", out)), 0);
  expect(parse_pdl2(read_all(out)), {{false, false, 0, 0, -1},
                                     {false, true, 30, 0, -1},
                                     {true, true, 12, 0.2, -1},
                                     {true, false, 0, 0.125, -1},
                                     {false, false, 0, 0, 750},
                                     {true, false, 0, 0.125, -1},
                                     {false, false, 0, 0, -1}});
  // With --config: a cell whose tool is the program's, program.blend 25 mm, program.move linear,
  // playback speed 0.4 (x 0.25 m/s = 0.1 m/s). --out exists now: --force replaces it.
  const Vec3 rpy(0.1, -0.2, 0.3);
  ASSERT_LT(rotation_angle(rpy_to_R(rpy).transpose() * tool_pose().R), 1e-12);
  const std::string grasp = "  grasp: {xyz: [0.012, -0.034, 0.251], rpy: [0.1, -0.2, 0.3]}";
  {
    std::ofstream f(cfg);
    f << cell_text_with({{"  grasp:", grasp},
                         {"  tcp:", "  tcp:   {xyz: [0, 0, 0], rpy: [0, 0, 0]}"},
                         {"  blend:", "  blend: 0.025"},
                         {"  move:", "  move: linear"},
                         {"  playback_speed:", "  playback_speed: 0.4"}});
  }
  ExportOptions o = export_opts(in, "pdl2", "FIELDS", out);
  o.config = cfg;
  testing::internal::CaptureStderr();
  EXPECT_EQ(cmd_export(o), 2) << "an existing --out needs --force";
  const std::string e1 = testing::internal::GetCapturedStderr();
  EXPECT_EQ(e1.rfind(out + ":1:1: --out: ", 0), 0u) << e1;
  o.force = true;
  ASSERT_EQ(cmd_export(o), 0);
  const std::string text = read_all(out);
  EXPECT_NE(text.find("-- defaults and tool of " + cfg), std::string::npos);
  expect(parse_pdl2(text), {{true, true, 25, 0.1, -1},   // move and blend absent: linear, 25 mm
                            {true, true, 30, 0.1, -1},   // move absent: linear
                            {true, true, 12, 0.2, -1},
                            {true, true, 25, 0.1, -1},   // blend absent: 25 mm
                            {true, false, 0, 0.1, 750},  // the dwell makes it fine
                            {true, false, 0, 0.1, -1},   // blend: 0
                            {false, false, 0, 0, -1}});  // the last, explicit joint
  // A cell with another tool: every point's TCP is off, reported with its line and column.
  {
    std::ofstream f(cfg);
    f << cell_text_with({{"  blend:", "  blend: 0.025"}});
  }
  o.force = true;
  testing::internal::CaptureStderr();
  EXPECT_EQ(cmd_export(o), 2);
  const std::string e2 = testing::internal::GetCapturedStderr();
  EXPECT_EQ(e2.rfind(in + ":", 0), 0u) << e2;
  EXPECT_NE(e2.find("points[1].tcp"), std::string::npos) << e2;
  std::remove(in.c_str());
  std::remove(out.c_str());
  std::remove(cfg.c_str());
}

TEST(Pdl2, ExportCommandOutIsCheckedLikeEveryOutput) {
  const std::string in = temp_path("o.yaml"), out = temp_path("o.pdl"), link = temp_path("o_link.pdl");
  ASSERT_TRUE(write_program_atomic(in, taught_program(tool_pose()), nullptr));
  auto run = [&](const ExportOptions& o, std::string& err_text) {
    testing::internal::CaptureStderr();
    const int rc = cmd_export(o);
    err_text = testing::internal::GetCapturedStderr();
    return rc;
  };
  std::string e;
  // A symbolic link is refused without --force (its target is never written).
  {
    std::ofstream f(out);
    f << "old\n";
  }
  std::remove(link.c_str());
  ASSERT_EQ(::symlink(out.c_str(), link.c_str()), 0);
  EXPECT_EQ(run(export_opts(in, "pdl2", "", link), e), 2);
  EXPECT_EQ(e.rfind(link + ":1:1: --out: ", 0), 0u) << e;
  EXPECT_EQ(read_all(out), "old\n");
  // --out may not be the program it reads.
  ExportOptions self = export_opts(in, "pdl2", "", in);
  self.force = true;
  EXPECT_EQ(run(self, e), 2);
  EXPECT_NE(e.find("--out"), std::string::npos) << e;
  EXPECT_TRUE(parse_pdl2(read_all(in)).motions.empty()) << "the program file is untouched";
  // A directory is refused even with --force.
  ExportOptions dir = export_opts(in, "pdl2", "", testing::TempDir());
  dir.force = true;
  EXPECT_EQ(run(dir, e), 2);
  std::remove(link.c_str());
  std::remove(out.c_str());
  std::remove(in.c_str());
}

// ---------------------------------------------------------------------------
// Nothing from outside reaches the .pdl as code, and every error stays on one line
// ---------------------------------------------------------------------------

namespace {

// Every line of an exported program is a comment, a statement the exporter writes, or
// PROGRAM / BEGIN / END; returns the first line that is none of these ("" when all are).
std::string foreign_line(const std::string& text, const std::string& name) {
  std::istringstream in(text);
  std::string line;
  int program = 0, begin = 0, end = 0;
  while (std::getline(in, line)) {
    if (line.rfind("-- ", 0) == 0 || line.rfind("  -- ", 0) == 0) continue;
    if (line == "PROGRAM " + name) { ++program; continue; }
    if (line == "BEGIN") { ++begin; continue; }
    if (line == "END " + name) { ++end; continue; }
    static const char* const kStatements[] = {"  $TOOL := POS(", "  $UFRAME := POS(", "  $TERM_TYPE := FINE",
                                              "  $FLY_TYPE := FLY_CART", "  $FLY_TRAJ := FLY_FROM",
                                              "  $SPD_OPT := SPD_LIN", "  $LIN_SPD := ", "  $FLY_DIST := ",
                                              "  MOVE TO {", "  MOVE LINEAR TO POS(", "  MOVEFLY ", "  DELAY "};
    bool known = false;
    for (const char* s : kStatements) known = known || line.rfind(s, 0) == 0;
    if (!known) return line;
  }
  if (program != 1 || begin != 1 || end != 1) return "PROGRAM/BEGIN/END not once each";
  return std::string();
}

}  // namespace

// The origin comments take any text (a file name may hold newlines, a program's `created`
// field anything its YAML string can): it stays one comment line each, control and
// non-ASCII bytes written as \xHH.
TEST(Pdl2, OriginTextNeverInjectsLines) {
  Pdl2Options opt;
  opt.name = "SAFE";
  opt.origin = {"exported from /tmp/a\nEND SAFE\nPROGRAM EVIL\nBEGIN\n  MOVE TO {0, 0, 0, 0, 0, 0}\n.yaml",
                "created \r\x1b[2J\x7f caf\xc3\xa9 back\\slash"};
  std::string err;
  const std::string text = export_pdl2(sample_program(), opt, &err);
  ASSERT_FALSE(text.empty()) << err;
  EXPECT_EQ(foreign_line(text, "SAFE"), "");
  EXPECT_NE(text.find("-- exported from /tmp/a\\x0AEND SAFE\\x0APROGRAM EVIL\\x0ABEGIN\\x0A  MOVE TO {0, 0, 0, 0, 0, "
                      "0}\\x0A.yaml\n"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("-- created \\x0D\\x1B[2J\\x7F caf\\xC3\\xA9 back\\\\slash\n"), std::string::npos) << text;
  const Parsed p = parse_pdl2(text);
  EXPECT_TRUE(p.errors.empty()) << p.errors.front();
  EXPECT_EQ(p.program, "SAFE");
  EXPECT_EQ(p.motions.size(), sample_program().size());
}

// PDL2 reserves its keywords: a program named END, BEGIN, IF, WHILE, VAR ... does not
// translate. Identifiers compare without regard to case, so `while` is WHILE.
TEST(Pdl2, ReservedWordsAreNoProgramNames) {
  for (const char* w : {"END", "BEGIN", "IF", "WHILE", "VAR", "PROGRAM", "ROUTINE", "MOVE", "MOVEFLY", "FOR",
                        "ENDWHILE", "CONST", "TYPE", "INTEGER", "REAL", "BOOLEAN", "STRING", "POSITION", "JOINTPOS",
                        "AND", "OR", "NOT", "MOD", "DIV", "TRUE", "FALSE", "DELAY", "TO", "LINEAR", "ADVANCE",
                        "while", "End", "vAr"}) {
    SCOPED_TRACE(w);
    EXPECT_FALSE(pdl2_identifier_ok(w));
    Pdl2Options opt;
    opt.name = w;
    std::string err;
    EXPECT_TRUE(export_pdl2(sample_program(), opt, &err).empty());
    EXPECT_EQ(err, std::string("--name: a PDL2 reserved word cannot name a program (got ") + w + ")");
  }
  // Words that only contain a keyword are names.
  for (const char* w : {"ENDING", "BEGIN_1", "IF_A", "WHILEX", "VAR2", "P_END", "END_"}) {
    EXPECT_TRUE(pdl2_identifier_ok(w)) << w;
  }
  // ASCII letters only (no locale-dependent letters), the first one a letter.
  EXPECT_FALSE(pdl2_identifier_ok("_A"));
  EXPECT_FALSE(pdl2_identifier_ok("\xc3\xa9T\xc3\xa9"));
  // A name made from a file name never is a reserved word.
  EXPECT_EQ(pdl2_name_from_path("/cell/end.yaml"), "P_end");
  EXPECT_EQ(pdl2_name_from_path("While.yaml"), "P_While");
  EXPECT_EQ(pdl2_name_from_path("/cell/begin.prog.yaml"), "begin_prog");
  EXPECT_TRUE(pdl2_identifier_ok(pdl2_name_from_path("/cell/" + std::string(40, 'x') + ".yaml")));
}

// A --name with a newline or escape sequence: refused on one line, the value escaped.
TEST(Pdl2, ExportCommandErrorsStayOnOneLine) {
  const std::string in = temp_path("nl.yaml"), out = temp_path("nl.pdl");
  ASSERT_TRUE(write_program_atomic(in, taught_program(tool_pose()), nullptr));
  auto run = [&](const std::string& name, const std::string& format, std::string& err_text) {
    testing::internal::CaptureStderr();
    const int rc = cmd_export(export_opts(in, format, name, out));
    err_text = testing::internal::GetCapturedStderr();
    return rc;
  };
  std::string e;
  EXPECT_EQ(run("A\nEND A\nPROGRAM B", "pdl2", e), 2);
  EXPECT_EQ(e, in + ":1:1: --name: not a PDL2 program name (a letter, then letters, digits or _, at most 31) (got "
                    "A\\nEND A\\nPROGRAM B)\n");
  EXPECT_EQ(run("END", "pdl2", e), 2);
  EXPECT_EQ(e, in + ":1:1: --name: a PDL2 reserved word cannot name a program (got END)\n");
  EXPECT_EQ(run("", "pdl2\n\x1b[31m", e), 2);
  EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
  EXPECT_NE(e.find("(got pdl2\\n\\x1b[31m)"), std::string::npos) << e;
  EXPECT_FALSE(std::ifstream(out).good()) << "nothing written";
  std::remove(in.c_str());
}

// A force move is a position move on the C4G: the same statements as without the
// force, with one comment line naming it before the point's motion.
TEST(Pdl2, ForceMovesAreWrittenAsPositionMovesWithAComment) {
  Pdl2Options opt;
  opt.name = "PASS";
  opt.flange_T_tcp = tool_pose();
  opt.default_speed_mps = 0.125;
  std::vector<MotionPoint> pts = sample_program();
  std::string err;
  const std::string plain = export_pdl2(pts, opt, &err);
  ASSERT_FALSE(plain.empty()) << err;
  pts[1].force_n = 15.0;
  pts[2].force_n = 12.5;
  const std::string forced = export_pdl2(pts, opt, &err);
  ASSERT_FALSE(forced.empty()) << err;
  const std::string c1 = "  -- force 15.0 N along tool z (run with the box): a position move here\n";
  const std::string c2 = "  -- force 12.5 N along tool z (run with the box): a position move here\n";
  const size_t a = forced.find(c1), b = forced.find(c2);
  ASSERT_NE(a, std::string::npos) << forced;
  ASSERT_NE(b, std::string::npos) << forced;
  EXPECT_LT(forced.find("-- point 1"), a);
  EXPECT_LT(a, forced.find("-- point 2"));
  std::string back = forced;
  back.erase(back.find(c2), c2.size());
  back.erase(back.find(c1), c1.size());
  EXPECT_EQ(back, plain);  // nothing else changed
  const Parsed p = parse_pdl2(forced);
  for (const std::string& e : p.errors) ADD_FAILURE() << e;
  pts[1].force_n = -1.0;
  EXPECT_TRUE(export_pdl2(pts, opt, &err).empty());
  EXPECT_EQ(err, "points[1].force: must be >= 0 (got -1)");
}
