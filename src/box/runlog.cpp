#include "wtp/box/runlog.hpp"

#include <charconv>
#include <cmath>
#include <cstring>

namespace wtp {

std::string csv_header() {
  std::string h = "t,state,fault,enable,fh_x,fh_y,fh_z,th_x,th_y,th_z,fw_x,fw_y,fw_z,"
                  "p_x,p_y,p_z,q_w,q_x,q_y,q_z,v_x,v_y,v_z,w_x,w_y,w_z,"
                  "tcp_x,tcp_y,tcp_z,tcp_speed,flange_speed,damping,wall_mu";
  for (int i = 1; i <= 6; ++i) h += ",q" + std::to_string(i);
  for (int i = 1; i <= 6; ++i) h += ",dq" + std::to_string(i);
  for (int i = 1; i <= 6; ++i) h += ",qa" + std::to_string(i);
  h += ",tcp_vx,tcp_vy,tcp_vz,gov_scale,xp_x,xp_y,xp_z,exact_err,exact_err_rot";
  for (int i = 1; i <= 6; ++i) h += ",adc" + std::to_string(i);
  h += ",faults,c4g_missed,c4g_late,recording,points,segment";
  h += ",mode,override,stability,adapt,identify";
  h += ",c4g_answered,c4g_early,c4g_foreign,c4g_malformed,c4g_implausible,c4g_restarts";
  h += ",drift_f";
  h += ",edge,edge_depth,edge_force";
  h += ",f_contact";
  return h;
}

namespace {
struct Out {
  char* p;
  char* end;
  bool ok = true;
  void ch(char c) {
    if (p < end) *p++ = c; else ok = false;
  }
  void str(const char* s) {
    size_t n = std::strlen(s);
    if (size_t(end - p) < n) { ok = false; return; }
    std::memcpy(p, s, n);
    p += n;
  }
  // Nine significant digits. Values in [1e-4, 1e9) are printed in fixed
  // notation with integer arithmetic (several times faster than to_chars
  // with a precision); others, and non-finite values, through to_chars.
  void num(double v) {
    ch(',');
    if (v == 0.0) { ch('0'); return; }  // also folds -0
    const double a = std::fabs(v);
    if (std::isfinite(v) && a >= 1e-4 && a < 1e9 && end - p > 32) {
      static constexpr double kPow10[] = {1, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13};
      static constexpr uint64_t kIPow10[] = {1ull, 10ull, 100ull, 1000ull, 10000ull, 100000ull, 1000000ull,
                                             10000000ull, 100000000ull, 1000000000ull, 10000000000ull,
                                             100000000000ull, 1000000000000ull, 10000000000000ull};
      int int_digits = 1;  // digits before the point (a >= 1), or -(leading zeros after it) + 1
      if (a >= 1.0) {
        while (int_digits < 9 && a >= kPow10[int_digits]) ++int_digits;
      } else {
        static constexpr double kNeg[] = {0.1, 0.01, 0.001};
        int_digits = 0;
        while (int_digits > -3 && a < kNeg[-int_digits]) --int_digits;
      }
      const int dec = 9 - int_digits;  // 0..13
      uint64_t scaled = uint64_t(std::llround(a * kPow10[dec]));
      uint64_t ip = scaled / kIPow10[dec], fp = scaled % kIPow10[dec];
      if (v < 0) *p++ = '-';
      auto r = std::to_chars(p, end, ip);
      p = r.ptr;
      if (fp != 0) {
        int d = dec;
        while (fp % 10 == 0) { fp /= 10; --d; }  // strip trailing zeros
        *p++ = '.';
        char digits[16];
        for (int i = d - 1; i >= 0; --i) { digits[i] = char('0' + fp % 10); fp /= 10; }
        std::memcpy(p, digits, size_t(d));
        p += d;
      }
      return;
    }
    auto r = std::to_chars(p, end, v, std::chars_format::general, 9);
    if (r.ec != std::errc()) { ok = false; return; }
    p = r.ptr;
  }
  void uint(uint64_t v) {
    ch(',');
    auto r = std::to_chars(p, end, v);
    if (r.ec != std::errc()) { ok = false; return; }
    p = r.ptr;
  }
  void sint(int64_t v) {
    ch(',');
    auto r = std::to_chars(p, end, v);
    if (r.ec != std::errc()) { ok = false; return; }
    p = r.ptr;
  }
  void arr(const double* a, int n) {
    for (int i = 0; i < n; ++i) num(a[i]);
  }
};
}  // namespace

size_t csv_row(const CycleRecord& r, char* buf, size_t cap) {
  Out o{buf, buf + cap};
  {
    auto res = std::to_chars(o.p, o.end, r.t, std::chars_format::fixed, 4);
    if (res.ec != std::errc()) return 0;
    o.p = res.ptr;
  }
  o.ch(',');
  o.str(to_string(r.state));
  o.ch(',');
  o.str(to_string(r.fault));
  o.ch(',');
  o.str(to_string(r.enable));
  o.arr(r.fh, 3); o.arr(r.th, 3); o.arr(r.fw, 3);
  o.arr(r.p, 3); o.arr(r.q, 4); o.arr(r.v, 3); o.arr(r.w, 3);
  o.arr(r.tcp, 3);
  o.num(r.tcp_speed); o.num(r.flange_speed); o.num(r.damping); o.num(r.wall_mu);
  o.arr(r.qref, 6); o.arr(r.dqref, 6); o.arr(r.qact, 6);
  o.arr(r.tcp_v, 3); o.num(r.gov_scale); o.arr(r.xp, 3); o.num(r.exact_err); o.num(r.exact_err_rot);
  o.arr(r.volts, 6);
  o.uint(r.faults); o.uint(r.c4g_missed); o.uint(r.c4g_late); o.uint(r.recording); o.uint(r.points);
  o.sint(r.segment);
  o.ch(',');
  o.str(r.mode != nullptr ? r.mode : "");
  o.num(r.override_pct); o.num(r.stability); o.num(r.adapt); o.uint(r.identify);
  o.uint(r.c4g_answered); o.uint(r.c4g_early); o.uint(r.c4g_foreign); o.uint(r.c4g_malformed);
  o.uint(r.c4g_implausible); o.uint(r.c4g_restarts);
  o.num(r.drift_f);
  o.ch(',');
  o.str(r.edge != nullptr ? r.edge : "none");
  o.num(r.edge_depth); o.num(r.edge_force);
  o.num(r.f_contact);
  o.ch('\n');
  if (!o.ok) return 0;
  return size_t(o.p - buf);
}

}  // namespace wtp
