// The EMCY codes and error register of the box's faults (include/wtp/can/emcy.hpp).
#include "wtp/can/emcy.hpp"

namespace wtp {

uint16_t emcy_code(Fault f) {
  switch (f) {
    case Fault::none: return 0x0000;
    case Fault::pendant_lost: return 0x8130;
    case Fault::pendant_invalid: return 0x8100;
    case Fault::c4g_link: return 0x7500;
    case Fault::c4g_drive_off: return 0x9000;
    case Fault::c4g_following_error: return 0x8611;
    case Fault::sensor_range: return 0x7301;
    case Fault::sensor_saturated: return 0x7302;
    case Fault::sensor_stuck: return 0x7303;
    case Fault::sensor_nan: return 0x7304;
    case Fault::sensor_read: return 0x7200;
    case Fault::speed_limit: return 0x8400;
    case Fault::penetration: return 0x8600;
    case Fault::joint_limit: return 0x8612;
    case Fault::ik: return 0x6100;
    case Fault::overrun: return 0x6000;
    case Fault::non_finite: return 0xFF00;
    case Fault::contact: return 0xFF02;
    case Fault::c4g_invalid: return 0x7510;
    case Fault::contact_lost: return 0xFF03;
    case Fault::sensor_drift: return 0x7305;
  }
  return 0xFF00;
}

uint8_t error_register_bits(Fault f) {
  switch (f) {
    case Fault::none: return 0x00;
    case Fault::pendant_lost:
    case Fault::pendant_invalid:
    case Fault::c4g_link:
    case Fault::c4g_invalid: return 0x11;  // generic + communication
    case Fault::c4g_following_error:
    case Fault::speed_limit:
    case Fault::penetration:
    case Fault::joint_limit:
    case Fault::ik: return 0x21;  // generic + device profile
    default: return 0x81;        // generic + manufacturer specific
  }
}

uint8_t error_register(FaultMask latched) {
  uint8_t r = 0;
  for (int i = 1; i < kFaultCount; ++i)
    if (latched & (FaultMask(1) << i)) r |= error_register_bits(static_cast<Fault>(i));
  return r;
}

}  // namespace wtp
