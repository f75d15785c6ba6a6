// Layer 4: the per-cycle run record and its CSV form (config/log.md).
// The record is a plain struct pushed by the `record` slot into a lock-free
// ring; the non-real-time drain thread formats and writes it.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

#include "wtp/math/types.hpp"

namespace wtp {

/// One row of the run log: every 2 ms control cycle.
struct CycleRecord {
  double t = 0;                       ///< s since boot
  BoxState state = BoxState::boot;
  Fault fault = Fault::none;          ///< first active fault
  Enable enable = Enable::unknown;
  double fh[3] = {}, th[3] = {};      ///< operator wrench at P, world, N / N m
  double fw[3] = {};                  ///< total wall force, world, N
  double p[3] = {}, q[4] = {1, 0, 0, 0};  ///< P position (m), orientation (w,x,y,z)
  double v[3] = {}, w[3] = {};        ///< P twist, world, m/s, rad/s
  double tcp[3] = {};                 ///< TCP position from the references, m
  double tcp_speed = 0, flange_speed = 0;  ///< m/s, from the references
  double damping = 0;                 ///< D(|v_P|) in use, N s/m
  double wall_mu = 0;                 ///< largest TCP penetration, m
  double qref[6] = {}, dqref[6] = {}; ///< joint references sent, rad, rad/s
  double qact[6] = {};                ///< actual joints reported by the C4G, rad
  // Beyond the first columns of config/log.md:
  double tcp_v[3] = {};               ///< TCP velocity, world, m/s
  double gov_scale = 1;               ///< speed governor scale applied, 0..1
  double xp[3] = {};                  ///< exact nonlinear model: P position, m (sim)
  double exact_err = 0;               ///< |p - xp|, m
  double exact_err_rot = 0;           ///< orientation difference, rad
  double volts[6] = {};               ///< filtered gauge volts
  uint32_t faults = 0;                ///< active fault mask (bit i = Fault(i))
  uint32_t c4g_missed = 0, c4g_late = 0;  ///< C4G link counters
  uint8_t recording = 0;              ///< continuous recording on
  uint16_t points = 0;                ///< taught points so far
  int16_t segment = -1;               ///< playback: index of the point approached, -1 none
  // The second round's columns (README, "Run log"):
  const char* mode = "free";          ///< active guidance mode's name (static storage: the configuration's)
  double override_pct = 100;          ///< playback speed override, percent (10, 25, 50, 75, 100 or between while it changes)
  double stability = 0;               ///< the stability observer's index (0 = no oscillation)
  double adapt = 1;                   ///< factor >= 1 on the virtual tool's mass and damping (1 when idle)
  uint8_t identify = 0;               ///< pose index of a running tool identification, 0 none
  uint32_t c4g_answered = 0;          ///< C4G cycle packets answered (cumulative)
  uint32_t c4g_early = 0;             ///< cycle packets that came early beyond the jitter tolerance
  uint32_t c4g_foreign = 0;           ///< datagrams from anyone but the session's peer
  uint32_t c4g_malformed = 0;         ///< datagrams of a wrong size, sequence or phase
  uint32_t c4g_implausible = 0;       ///< cycle packets with implausible data
  uint32_t c4g_restarts = 0;          ///< controller start-ups after the first
  double drift_f = 0;                 ///< |force part of the learned zero drift| subtracted in S, N
  // The third round's columns:
  const char* edge = "none";          ///< nearest edge in whose zone the arm is while guiding (static storage)
  double edge_depth = 0;              ///< its depth into the zone, m (rotations count 0.1 m per rad)
  double edge_force = 0;              ///< the largest resisting force of the edges, N
  double f_contact = 0;               ///< measured force along the TCP's z axis, N, pressing positive
};

/// The CSV header line (no newline).
std::string csv_header();
/// Formats one row (with newline) into buf; returns the length, 0 if cap is too small.
size_t csv_row(const CycleRecord& r, char* buf, size_t cap);

}  // namespace wtp
