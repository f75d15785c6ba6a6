// CANopen EMCY codes of the box's faults (CiA 301 classes, CiA 402 where one
// fits; the low byte refines the class where CiA 301 defines only the class),
// and the error register (object 0x1001) of a latched fault mask. The frame
// itself: include/wtp/can/can.hpp, encode_emcy; board/can.md.
//
// | fault               | code   | class                                     | error register bits |
// |---------------------|--------|-------------------------------------------|---------------------|
// | (reset / no error)  | 0x0000 | error reset                               | 0x00                |
// | pendant_lost        | 0x8130 | life guard / heartbeat error              | 0x11 generic+comm   |
// | pendant_invalid     | 0x8100 | communication, generic                    | 0x11 generic+comm   |
// | c4g_link            | 0x7500 | additional modules: communication         | 0x11 generic+comm   |
// | c4g_drive_off       | 0x9000 | external error (power off outside the box)| 0x81 generic+manuf  |
// | c4g_following_error | 0x8611 | CiA 402 following error                   | 0x21 generic+profile|
// | sensor_range        | 0x7301 | sensor: out of measuring range            | 0x81 generic+manuf  |
// | sensor_saturated    | 0x7302 | sensor: channel saturated                 | 0x81 generic+manuf  |
// | sensor_stuck        | 0x7303 | sensor: channel stuck                     | 0x81 generic+manuf  |
// | sensor_nan          | 0x7304 | sensor: non-finite value                  | 0x81 generic+manuf  |
// | sensor_read         | 0x7200 | measurement circuit (DAQ read)            | 0x81 generic+manuf  |
// | speed_limit         | 0x8400 | velocity controller (speed > 1.02 limit)  | 0x21 generic+profile|
// | penetration         | 0x8600 | positioning (beyond hard containment)     | 0x21 generic+profile|
// | joint_limit         | 0x8612 | CiA 402 reference limit                   | 0x21 generic+profile|
// | ik                  | 0x6100 | internal software (no IK solution)        | 0x21 generic+profile|
// | overrun             | 0x6000 | device software (slot over budget)        | 0x81 generic+manuf  |
// | non_finite          | 0xFF00 | device specific (non-finite reference)    | 0x81 generic+manuf  |
// | contact             | 0xFF02 | device specific (contact stop in playback)| 0x81 generic+manuf  |
// | c4g_invalid         | 0x7510 | additional modules: implausible C4G data  | 0x11 generic+comm   |
// | contact_lost        | 0xFF03 | device specific (force point: no contact) | 0x81 generic+manuf  |
// | sensor_drift        | 0x7305 | sensor: zero drift beyond its bound       | 0x81 generic+manuf  |
// | (process died)      | 0xFF01 | device specific: sent by board/wtp-supervise when `wtp run` exits, not by the box |
//
// The error register of an EMCY frame is the OR over every latched fault
// (CiA 301 object 0x1001: bit 0 generic, bit 4 communication, bit 5 device
// profile, bit 7 manufacturer specific).
#pragma once
#include <cstdint>

#include "wtp/safety/safety.hpp"

namespace wtp {

/// CANopen EMCY error code of a fault (table above); 0x0000 for Fault::none.
uint16_t emcy_code(Fault f);
/// CiA 301 error register bits contributed by a fault (bit 0 included).
uint8_t error_register_bits(Fault f);
/// Error register of a latched mask (OR over its faults; 0 when empty).
uint8_t error_register(FaultMask latched);

}  // namespace wtp
