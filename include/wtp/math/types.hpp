// Layer 1: the names of states, enabling positions, buttons and faults,
// shared by the safety logic, the scenario/program files, the log and the
// CAN frames. Strings are exactly those of README.md ("Scenario files",
// "Run log", "CAN").
#pragma once
#include <cstdint>
#include <cstring>

namespace wtp {

/// Box state machine (log column `state`; README, "Run log").
enum class BoxState : uint8_t { boot = 0, drive_off, ready, guiding, stopping, fault, playback, identify };
constexpr int kBoxStateCount = 8;

/// Three-position enabling device (log column `enable`).
enum class Enable : uint8_t { released = 0, center = 1, panic = 2, unknown = 3 };

/// Pendant buttons: bit i of a ButtonMask. Buttons 0..5 are bits 0..5 of
/// byte 1 of the pendant frame, buttons 6..13 bits 0..7 of byte 2.
enum class Button : uint8_t {
  record_point = 0, record_toggle, play, stop, reset, bias,
  mode, step_fwd, step_back, speed_up, speed_down, identify, touch_up, delete_point
};
constexpr int kButtonCount = 14;
/// Buttons as bits (bit i = Button(i)).
using ButtonMask = uint16_t;
/// The bit of one button.
constexpr ButtonMask button_bit(Button b) { return ButtonMask(1u << static_cast<unsigned>(b)); }

/// Faults in priority order: the log shows the first active one (README,
/// "Run log"). New names are only ever appended: bit positions never move.
enum class Fault : uint8_t {
  none = 0,
  pendant_lost, pendant_invalid, c4g_link, c4g_drive_off, c4g_following_error,
  sensor_range, sensor_saturated, sensor_stuck, sensor_nan, sensor_read,
  speed_limit, penetration, joint_limit, ik, overrun, non_finite,
  contact, c4g_invalid,
  contact_lost,  ///< force-controlled playback: no contact within program.force_search beyond the taught pose
  sensor_drift   ///< the hands-off drift tracker's correction beyond its rate or total bound
};
constexpr int kFaultCount = 21;  ///< including `none`

/// Bit set of active faults (bit i = Fault(i)); bit 0 unused.
using FaultMask = uint32_t;
constexpr FaultMask fault_bit(Fault f) { return FaultMask(1) << static_cast<unsigned>(f); }
/// First active fault in priority order, or Fault::none.
inline Fault first_fault(FaultMask m) {
  for (int i = 1; i < kFaultCount; ++i)
    if (m & (FaultMask(1) << i)) return static_cast<Fault>(i);
  return Fault::none;
}

inline const char* to_string(BoxState s) {
  static const char* const n[] = {"boot", "drive_off", "ready", "guiding", "stopping", "fault", "playback",
                                  "identify"};
  unsigned i = static_cast<unsigned>(s);
  return i < 8 ? n[i] : "?";
}
inline const char* to_string(Enable e) {
  static const char* const n[] = {"released", "center", "panic", "unknown"};
  unsigned i = static_cast<unsigned>(e);
  return i < 4 ? n[i] : "unknown";
}
inline const char* to_string(Button b) {
  static const char* const n[] = {"record_point", "record_toggle", "play", "stop", "reset", "bias",
                                  "mode", "step_fwd", "step_back", "speed_up", "speed_down", "identify",
                                  "touch_up", "delete_point"};
  unsigned i = static_cast<unsigned>(b);
  return i < unsigned(kButtonCount) ? n[i] : "?";
}
inline const char* to_string(Fault f) {
  static const char* const n[] = {"none", "pendant_lost", "pendant_invalid", "c4g_link", "c4g_drive_off",
                                  "c4g_following_error", "sensor_range", "sensor_saturated", "sensor_stuck",
                                  "sensor_nan", "sensor_read", "speed_limit", "penetration", "joint_limit",
                                  "ik", "overrun", "non_finite", "contact", "c4g_invalid", "contact_lost",
                                  "sensor_drift"};
  static_assert(sizeof n / sizeof n[0] == kFaultCount, "one name per fault");
  unsigned i = static_cast<unsigned>(f);
  return i < unsigned(kFaultCount) ? n[i] : "?";
}

/// Parses a name of config/log.md; returns false if unknown.
template <typename E, int N>
inline bool parse_enum(const char* s, E& out) {
  for (int i = 0; i < N; ++i)
    if (std::strcmp(to_string(static_cast<E>(i)), s) == 0) { out = static_cast<E>(i); return true; }
  return false;
}
inline bool parse_enable(const char* s, Enable& e) { return parse_enum<Enable, 3>(s, e); }  // not `unknown`
inline bool parse_button(const char* s, Button& b) { return parse_enum<Button, kButtonCount>(s, b); }
inline bool parse_fault(const char* s, Fault& f) { return parse_enum<Fault, kFaultCount>(s, f); }

}  // namespace wtp
