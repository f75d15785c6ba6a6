#include "wtp/program/pdl2.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>

#include "wtp/yaml/yaml.hpp"

namespace wtp {

namespace {

constexpr double kRadToDeg = 180.0 / kPi;
constexpr int kMaxIdentifier = 31;

/// printf into a std::string.
template <typename... A>
std::string fmt(const char* f, A... a) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a...);
  return buf;
}

/// A value as printed with `decimals` decimals, without a negative zero.
std::string num(double v, int decimals) {
  const double q = std::pow(10.0, -decimals) * 0.5;
  if (std::fabs(v) < q) v = 0.0;
  return fmt("%.*f", decimals, v);
}

/// POS(x, y, z, e1, e2, e3, ''): mm (3 decimals) and ZYZ degrees (4 decimals).
std::string pos_literal(const Pose& X) {
  const Vec3 e = zyz_from_R(X.R) * kRadToDeg;
  return "POS(" + num(1000.0 * X.p.x(), 3) + ", " + num(1000.0 * X.p.y(), 3) + ", " + num(1000.0 * X.p.z(), 3) +
         ", " + num(e.x(), 4) + ", " + num(e.y(), 4) + ", " + num(e.z(), 4) + ", '')";
}

/// {j1, ..., j6} in degrees (4 decimals).
std::string joint_literal(const Joints& q) {
  std::string s = "{";
  for (int i = 0; i < 6; ++i) s += (i ? ", " : "") + num(q[i] * kRadToDeg, 4);
  return s + "}";
}

std::string g17(double v) { return fmt("%.17g", v); }

// The words PDL2 reserves (config/program.md, "PDL2 export"): the statement
// and clause keywords, the declaration words and data types, the operators
// and the predefined constants the exported program itself uses. Upper case,
// sorted (binary search); identifiers compare without regard to case.
const char* const kReserved[] = {
    "ABORT",     "ABOUT",      "ACTIVATE",   "ACTIVATES", "ADVANCE",    "AFTER",     "ALARM",       "ALL",
    "ALONG",     "AND",        "ANY",        "ANYERROR",  "ARM",        "ARRAY",     "ASSERT",      "AT",
    "ATTACH",    "AWAY",       "BEFORE",     "BEGIN",     "BOOLEAN",    "BREAK",     "BY",          "BYPASS",
    "CALL",      "CALLS",      "CANCEL",     "CASE",      "CATCH",      "CIRCULAR",  "CLASS",       "CLOSE",
    "CONDITION", "CONNECT",    "CONST",      "CONTINUE",  "CURRENT",    "CYCLE",     "CYCLES",      "DEACTIVATE",
    "DEACTIVATES", "DECODE",   "DELAY",      "DETACH",    "DISABLE",    "DISTANCE",  "DIV",         "DO",
    "DOWNTO",    "ELSE",       "ENABLE",     "ENCODE",    "END",        "ENDCONDITION", "ENDFOR",   "ENDIF",
    "ENDMOVE",   "ENDNODEDEF", "ENDOPEN",    "ENDRECORD", "ENDSELECT",  "ENDTRY",    "ENDWHILE",    "ERRORCLASS",
    "ERRORNUM",  "EVENT",      "EXECS",      "EXIT",      "EXPORTED",   "FALSE",     "FILE",        "FINAL",
    "FINE",      "FLY",        "FLY_CART",   "FLY_FROM",  "FOR",        "FROM",      "GLOBAL",      "GOTO",
    "GOTOS",     "HAND",       "HOLD",       "IF",        "IMPORT",     "IN",        "INTEGER",     "INTERRUPT",
    "JOINT",     "JOINTPOS",   "LINEAR",     "LOCK",      "MOD",        "MOVE",      "MOVEFLY",     "NEAR",
    "NODATA",    "NODE",       "NODEDEF",    "NODISABLE", "NOHOLD",     "NOSAVE",    "NOT",         "NOTEACH",
    "OF",        "OFF",        "ON",         "OPEN",      "OR",         "PATH",      "PAUSE",       "PAUSES",
    "PLC",       "POS",        "POSITION",   "POWERUP",   "PRIORITY",   "PROGRAM",   "PULSE",       "PURGE",
    "RAISE",     "READ",       "REAL",       "RECORD",    "RELATIVE",   "RELAX",     "REPEAT",      "RESUME",
    "RETRY",     "RETURN",     "ROL",        "ROR",       "ROUTINE",    "SCAN",      "SEGMENT",     "SELECT",
    "SEMAPHORE", "SETJUMP",    "SHL",        "SHR",       "SIGNAL",     "SKIP",      "SPD_LIN",     "STACK",
    "START",     "STEP",       "STOP",       "STRING",    "SYNCMOVE",   "SYNCMOVEFLY", "THEN",      "TIL",
    "TIME",      "TO",         "TRUE",       "TRY",       "TYPE",       "UNLOCK",    "UNPAUSE",     "UNPAUSES",
    "UNTIL",     "VAR",        "VECTOR",     "VIA",       "VOID",       "WAIT",      "WHEN",        "WHILE",
    "WINDOW",    "WITH",       "WRITE",      "XOR",       "XTNDPOS",
};

std::string upper(const std::string& s) {
  std::string u = s;
  for (char& c : u) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return u;
}

/// `s` for a PDL2 comment or message: printable ASCII kept, a backslash doubled,
/// every other byte (control characters, newlines, non-ASCII) as \xHH.
std::string pdl2_safe_text(const std::string& s) {
  static const char hex[] = "0123456789ABCDEF";
  std::string o;
  for (const char ch : s) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (c == '\\') o += "\\\\";
    else if (c >= 0x20 && c < 0x7F) o += ch;
    else o += std::string("\\x") + hex[c >> 4] + hex[c & 15];
  }
  return o;
}

}  // namespace

bool pdl2_reserved_word(const std::string& s) {
  const std::string u = upper(s);
  return std::binary_search(std::begin(kReserved), std::end(kReserved), u,
                            [](const std::string& a, const std::string& b) { return a < b; });
}

std::string pdl2_comment_text(const std::string& s) { return pdl2_safe_text(s); }

Vec3 zyz_from_R(const Mat3& R) {
  const double s2 = std::hypot(R(0, 2), R(1, 2));
  if (s2 < 1e-9) {
    // Singular: only e1 + e3 (e2 = 0) or e3 - e1 (e2 = pi) is defined; take e1 = 0.
    if (R(2, 2) > 0.0) return Vec3(0.0, 0.0, std::atan2(R(1, 0), R(0, 0)));
    return Vec3(0.0, kPi, std::atan2(R(1, 0), R(1, 1)));
  }
  return Vec3(std::atan2(R(1, 2), R(0, 2)), std::atan2(s2, R(2, 2)), std::atan2(R(2, 1), -R(2, 0)));
}

Mat3 R_from_zyz(const Vec3& e) {
  return (Eigen::AngleAxisd(e.x(), Vec3::UnitZ()) * Eigen::AngleAxisd(e.y(), Vec3::UnitY()) *
          Eigen::AngleAxisd(e.z(), Vec3::UnitZ()))
      .toRotationMatrix();
}

namespace {
bool ascii_alpha(char c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z'); }
bool ascii_alnum(char c) { return ascii_alpha(c) || (c >= '0' && c <= '9'); }
}  // namespace

bool pdl2_identifier_ok(const std::string& s) {
  if (s.empty() || s.size() > size_t(kMaxIdentifier) || !ascii_alpha(s[0])) return false;
  for (char c : s)
    if (!(ascii_alnum(c) || c == '_')) return false;
  return !pdl2_reserved_word(s);
}

std::string pdl2_name_from_path(const std::string& path) {
  std::string base = path;
  const size_t slash = base.find_last_of('/');
  if (slash != std::string::npos) base = base.substr(slash + 1);
  const size_t dot = base.find_last_of('.');
  if (dot != std::string::npos && dot > 0) base = base.substr(0, dot);
  std::string out;
  for (char c : base) out += (ascii_alnum(c) || c == '_') ? c : '_';
  if (out.empty() || !ascii_alpha(out[0])) out = "P" + out;
  if (pdl2_reserved_word(out)) out = "P_" + out;  // end.yaml -> P_end
  if (out.size() > size_t(kMaxIdentifier)) out.resize(size_t(kMaxIdentifier));
  return out;
}

std::string export_pdl2(const std::vector<MotionPoint>& pts, const Pdl2Options& opt, std::string* err) {
  auto fail = [&](const std::string& m) {
    if (err) *err = m;
    return std::string();
  };
  if (pdl2_reserved_word(opt.name))
    return fail("--name: a PDL2 reserved word cannot name a program (got " + escape_one_line(opt.name) + ")");
  if (!pdl2_identifier_ok(opt.name))
    return fail("--name: not a PDL2 program name (a letter, then letters, digits or _, at most 31) (got " +
                escape_one_line(opt.name) + ")");
  if (!all_finite(opt.flange_T_tcp.p) || !all_finite(opt.flange_T_tcp.R))
    return fail("tool: the flange -> TCP transform is not finite (got " + g17(opt.flange_T_tcp.p.norm()) + ")");
  if (!(std::isfinite(opt.default_blend_m) && opt.default_blend_m >= 0.0))
    return fail("program.blend: must be >= 0 (got " + g17(opt.default_blend_m) + ")");
  if (!(std::isfinite(opt.default_speed_mps) && opt.default_speed_mps > 0.0))
    return fail("program.playback_speed: the default linear speed must be > 0 (got " + g17(opt.default_speed_mps) +
                ")");
  if (pts.empty()) return fail("points: the program has no points (got 0)");
  for (size_t i = 0; i < pts.size(); ++i) {
    const MotionPoint& m = pts[i];
    const std::string key = "points[" + std::to_string(i) + "]";
    for (int j = 0; j < 6; ++j) {
      const double q = m.joints[j];
      if (!std::isfinite(q)) return fail(key + ".joints[" + std::to_string(j) + "]: not finite (got " + g17(q) + ")");
      if (q < opt.kin.q_min_rad[j] - 1e-9 || q > opt.kin.q_max_rad[j] + 1e-9)
        return fail(key + ".joints[" + std::to_string(j) + "]: outside the joint limits " +
                    num(opt.kin.q_min_rad[j] * kRadToDeg, 0) + ".." + num(opt.kin.q_max_rad[j] * kRadToDeg, 0) +
                    " deg (got " + num(q * kRadToDeg, 4) + " deg)");
    }
    if (!(std::isfinite(m.speed_mps) && m.speed_mps >= 0.0))
      return fail(key + ".speed: must be > 0 (got " + g17(m.speed_mps) + ")");
    if (!std::isfinite(m.blend_m)) return fail(key + ".blend: not finite (got " + g17(m.blend_m) + ")");
    if (!(std::isfinite(m.dwell_s) && m.dwell_s >= 0.0))
      return fail(key + ".dwell: must be >= 0 (got " + g17(m.dwell_s) + ")");
    if (!(std::isfinite(m.force_n) && m.force_n >= 0.0))
      return fail(key + ".force: must be >= 0 (got " + g17(m.force_n) + ")");
  }

  std::string o;
  auto line = [&](const std::string& s) { o += s + "\n"; };
  for (const std::string& c : opt.origin) line("-- " + pdl2_safe_text(c));  // never more than one comment line
  line("-- " + std::to_string(pts.size()) + " points, one motion each. Joints in degrees; POS in mm with ZYZ Euler");
  line("-- angles in degrees, R = Rz(e1) Ry(e2) Rz(e3), w.r.t. the robot's base frame.");
  line("PROGRAM " + opt.name);
  line("BEGIN");
  const Pose& T = opt.flange_T_tcp;
  line("  $TOOL := " + pos_literal(T) + "  -- flange -> TCP");
  line("  $UFRAME := POS(0, 0, 0, 0, 0, 0, '')");
  line("  $TERM_TYPE := FINE");
  line("  $FLY_TYPE := FLY_CART");
  line("  $FLY_TRAJ := FLY_FROM");
  line("  $SPD_OPT := SPD_LIN");
  double lin_spd = -1.0;  // $LIN_SPD as last set (-1: not yet)
  for (size_t i = 0; i < pts.size(); ++i) {
    const MotionPoint& m = pts[i];
    const bool last = i + 1 == pts.size();
    const double r = m.blend_m < 0.0 ? opt.default_blend_m : m.blend_m;
    const bool fly = !last && r > 0.0 && m.dwell_s <= 0.0;  // a rest or the end needs a stop
    const bool lin = m.move == MoveType::linear;
    std::string head = "  -- point " + std::to_string(i);
    if (m.speed_mps > 0.0 && !lin) head += " (speed " + num(m.speed_mps, 4) + " m/s: a TCP cap of the box)";
    line(head);
    // The C4G has no force loop of the box: a force move runs as the position move to the taught pose.
    if (m.force_n > 0.0)
      line("  -- force " + num(m.force_n, 1) + " N along tool z (run with the box): a position move here");
    if (lin) {
      const double v = m.speed_mps > 0.0 ? m.speed_mps : opt.default_speed_mps;
      if (m.speed_mps > 0.0 || v != lin_spd) line("  $LIN_SPD := " + num(v, 4));
      lin_spd = v;
    }
    if (fly) line("  $FLY_DIST := " + num(1000.0 * r, 3));
    const std::string target =
        lin ? "LINEAR TO " + pos_literal(kin::fk(opt.kin, m.joints, T)) : "TO " + joint_literal(m.joints);
    line(fly ? "  MOVEFLY " + target + " ADVANCE" : "  MOVE " + target);
    if (m.dwell_s > 0.0) line("  DELAY " + std::to_string(std::max(1L, std::lround(1000.0 * m.dwell_s))));
  }
  line("END " + opt.name);
  if (err) err->clear();
  return o;
}

}  // namespace wtp
