#include "wtp/runlog.hpp"

#include <charconv>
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
  void num(double v) {
    ch(',');
    if (v == 0.0) { ch('0'); return; }  // also folds -0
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
  o.ch('\n');
  if (!o.ok) return 0;
  return size_t(o.p - buf);
}

}  // namespace wtp
