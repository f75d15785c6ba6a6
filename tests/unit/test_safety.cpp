// Safety supervisor: every transition and every fault, on the virtual time.
#include <gtest/gtest.h>

#include <cmath>

#include "wtp/safety/safety.hpp"

using namespace wtp;

namespace {

constexpr double kDt = 0.002;

uint8_t btn(Button b) { return static_cast<uint8_t>(1u << static_cast<unsigned>(b)); }

struct Box {
  SafetyParams p;
  SafetyInputs in;
  SafetyState st;
  SafetyOutputs out;
  Box() {
    in.c4g_link_ok = true;
    in.c4g_drive_on = true;
    in.enable = Enable::released;
    in.q_actual_rad << 0.1, 0.2, -1.5, 0.3, 1.5, -0.2;
    in.q_ref_rad = in.q_actual_rad;
  }
  // One cycle; the references sent are fed back as next cycle's q_ref (the
  // admittance reference is kept when motion is allowed). Edges last one cycle.
  void step() {
    safety_step(p, in, st, out, kDt);
    in.button_edges = 0;
    if (!out.motion_allowed) {
      in.q_ref_rad = out.q_cmd_rad;
      in.dq_ref_rad = out.dq_cmd_rad;
    }
  }
  void steps(int n) {
    for (int i = 0; i < n; ++i) step();
  }
  void press(Button b) {
    in.button_edges = btn(b);
    step();
  }
  // Boot with drive on, bias window, bias done: ready.
  void to_ready() {
    while (!(st.state == BoxState::drive_off && st.bias_phase == BiasPhase::waiting) && st.cycles < 1000) step();
    in.bias_done = true;
    step();
    in.bias_done = false;
  }
  void to_guiding() {
    to_ready();
    in.enable = Enable::released;
    step();
    in.enable = Enable::center;
    step();
  }
  // Run until not stopping (at most n cycles); returns the cycles run.
  int finish_stop(int n = 200) {
    int k = 0;
    while (st.state == BoxState::stopping && k < n) {
      step();
      ++k;
    }
    return k;
  }
};

}  // namespace

TEST(SafetyStates, BootUntilLinkThenDriveOffUntilDriveOn) {
  Box b;
  b.in.c4g_link_ok = false;
  b.in.c4g_drive_on = false;
  b.steps(5);
  EXPECT_EQ(b.out.state, BoxState::boot);
  EXPECT_TRUE(b.out.hold);
  EXPECT_FALSE(b.out.motion_allowed);
  EXPECT_EQ(b.out.faults_active, 0u);
  b.in.c4g_link_ok = true;
  b.steps(100);  // drive off before the first drive on is not a fault
  EXPECT_EQ(b.out.state, BoxState::drive_off);
  EXPECT_EQ(b.out.faults_latched, 0u);
  EXPECT_FALSE(b.out.take_bias);
}

TEST(SafetyStates, BiasWindowIsTakenOnDriveOnAndGuidingRefusedUntilDone) {
  Box b;
  b.in.c4g_drive_on = false;
  b.step();
  b.in.c4g_drive_on = true;
  int window = 0;
  for (int i = 0; i < 200; ++i) {
    // operator at center during the bias: never guiding
    b.in.enable = (i % 2) ? Enable::center : Enable::released;
    b.step();
    if (b.out.take_bias) ++window;
    EXPECT_EQ(b.out.state, BoxState::drive_off);
    EXPECT_FALSE(b.out.motion_allowed);
    EXPECT_TRUE(b.out.biasing);
  }
  EXPECT_EQ(window, 50);  // 0.1 s / 2 ms
  b.in.enable = Enable::center;
  b.in.bias_done = true;
  b.step();
  EXPECT_EQ(b.out.state, BoxState::ready);
  EXPECT_FALSE(b.out.biasing);
  b.in.bias_done = false;
  b.steps(10);  // device already at center when ready is reached: no guiding
  EXPECT_EQ(b.out.state, BoxState::ready);
}

TEST(SafetyStates, BiasWindowStartsInTheCycleOfDriveOn) {
  Box b;  // link up and drive on at the first cycle (scenario drive_on_at: 0)
  b.step();
  EXPECT_EQ(b.out.state, BoxState::drive_off);
  EXPECT_TRUE(b.out.take_bias);
}

TEST(SafetyStates, FixedBiasGoesReadyAtDriveOn) {
  Box b;
  b.p.auto_bias = false;
  b.step();
  EXPECT_EQ(b.out.state, BoxState::ready);
  EXPECT_FALSE(b.out.take_bias);
}

TEST(SafetyStates, DeviceAlreadyAtCenterMustBeReleasedFirst) {
  Box b;
  b.in.enable = Enable::center;
  b.to_ready();
  b.steps(100);
  EXPECT_EQ(b.out.state, BoxState::ready);
  EXPECT_FALSE(b.out.motion_allowed);
  b.in.enable = Enable::released;
  b.step();
  EXPECT_EQ(b.out.state, BoxState::ready);
  b.in.enable = Enable::center;
  b.step();
  EXPECT_EQ(b.out.state, BoxState::guiding);
  EXPECT_TRUE(b.out.motion_allowed);
  EXPECT_FALSE(b.out.hold);
}

TEST(SafetyStates, ReleaseStopsThenReady) {
  Box b;
  b.to_guiding();
  ASSERT_EQ(b.out.state, BoxState::guiding);
  b.in.enable = Enable::released;
  b.step();
  EXPECT_EQ(b.out.state, BoxState::stopping);
  EXPECT_TRUE(b.out.stopping);
  EXPECT_FALSE(b.out.motion_allowed);
  b.finish_stop();
  EXPECT_EQ(b.out.state, BoxState::ready);
  EXPECT_TRUE(b.out.hold);
  EXPECT_EQ(b.out.faults_latched, 0u);
}

TEST(SafetyStates, StopButtonStopsAndCenterHeldDoesNotRestart) {
  Box b;
  b.to_guiding();
  b.press(Button::stop);
  EXPECT_EQ(b.out.state, BoxState::stopping);
  b.finish_stop();
  EXPECT_EQ(b.out.state, BoxState::ready);
  b.steps(50);  // still at center: stays ready
  EXPECT_EQ(b.out.state, BoxState::ready);
  b.in.enable = Enable::released;
  b.step();
  b.in.enable = Enable::center;
  b.step();
  EXPECT_EQ(b.out.state, BoxState::guiding);
}

TEST(SafetyStates, PanicThenCenterWithoutReleaseNeverResumes) {
  Box b;
  b.in.program_loaded = true;
  b.to_guiding();
  b.in.enable = Enable::panic;
  b.step();
  EXPECT_EQ(b.out.state, BoxState::stopping);
  b.finish_stop();
  EXPECT_EQ(b.out.state, BoxState::ready);
  b.in.enable = Enable::center;  // position 3 -> 2
  for (int i = 0; i < 1000; ++i) {
    if (i % 100 == 50) b.in.button_edges = btn(Button::play);
    b.step();
    ASSERT_FALSE(b.out.motion_allowed) << i;
    ASSERT_EQ(b.out.state, BoxState::ready) << i;
  }
  b.in.enable = Enable::panic;
  b.steps(3);
  b.in.enable = Enable::center;
  b.steps(3);
  EXPECT_EQ(b.out.state, BoxState::ready);
  b.in.enable = Enable::released;
  b.step();
  b.in.enable = Enable::center;
  b.step();
  EXPECT_EQ(b.out.state, BoxState::guiding);
}

// While the channels disagree (enable unknown, enable_held the last agreed
// position) nothing moves and nothing is reset, and the edge rules go by the
// held position: it neither arms nor disarms.
TEST(SafetyStates, DisagreementIsNoPositionButKeepsTheEdgeMemory) {
  Box b;
  b.in.program_loaded = true;
  b.to_ready();
  b.in.enable = Enable::released;
  b.step();
  b.in.enable = Enable::unknown;  // A center, B released: held released
  b.in.enable_held = Enable::released;
  b.steps(5);
  EXPECT_EQ(b.out.state, BoxState::ready);
  EXPECT_FALSE(b.out.motion_allowed);
  b.in.enable_held = Enable::unknown;
  b.in.enable = Enable::center;
  b.step();
  EXPECT_EQ(b.out.state, BoxState::guiding);  // released -> (disagreement) -> center
  // in guiding a disagreement stops
  b.in.enable = Enable::unknown;
  b.in.enable_held = Enable::center;
  b.step();
  EXPECT_EQ(b.out.state, BoxState::stopping);
  b.finish_stop();
  ASSERT_EQ(b.out.state, BoxState::ready);
  // center (held since the stop) -> disagreement -> center: no edge, no guiding, no play
  b.in.enable = Enable::center;
  b.steps(3);
  b.in.enable = Enable::unknown;
  b.steps(3);
  b.in.enable = Enable::center;
  b.in.enable_held = Enable::unknown;
  b.steps(3);
  b.press(Button::play);
  b.press(Button::identify);
  b.steps(10);
  EXPECT_EQ(b.out.state, BoxState::ready);
  // released -> a disagreement held at panic -> center: disarmed
  b.in.enable = Enable::released;
  b.step();
  b.in.enable = Enable::unknown;
  b.in.enable_held = Enable::panic;
  b.steps(3);
  b.in.enable = Enable::center;
  b.in.enable_held = Enable::unknown;
  b.steps(3);
  b.press(Button::play);
  b.steps(10);
  EXPECT_EQ(b.out.state, BoxState::ready);
  EXPECT_EQ(b.out.faults_latched, 0u);
}

// A held position is no position for reset and bias, and counts for nothing
// with a pendant fault in the same cycle.
TEST(SafetyStates, HeldPositionNeverResetsBiasesOrBridgesAFault) {
  Box b;
  b.to_ready();
  b.in.enable = Enable::unknown;
  b.in.enable_held = Enable::released;
  b.press(Button::bias);
  EXPECT_FALSE(b.out.biasing);
  b.in.pendant_invalid = true;  // beyond can.channel_disagree_ms
  b.step();
  b.in.pendant_invalid = false;
  b.finish_stop();
  ASSERT_EQ(b.out.state, BoxState::fault);
  b.press(Button::reset);
  EXPECT_EQ(b.out.state, BoxState::fault);
  b.in.enable = Enable::released;
  b.in.enable_held = Enable::unknown;
  b.press(Button::reset);
  EXPECT_EQ(b.out.state, BoxState::ready);
  // released -> pendant fault with held released -> the stop clears the arming
  b.in.enable = Enable::unknown;
  b.in.enable_held = Enable::released;
  b.in.pendant_lost = true;
  b.step();
  b.in.pendant_lost = false;
  b.finish_stop();
  EXPECT_EQ(b.out.state, BoxState::fault);
  EXPECT_FALSE(b.st.armed);
}

TEST(SafetyStates, UnknownEnableStopsGuiding) {
  Box b;
  b.to_guiding();
  b.in.enable = Enable::unknown;
  b.step();
  EXPECT_EQ(b.out.state, BoxState::stopping);
}

TEST(SafetyStates, PlaybackFromReadyWithCenterHeldSinceRelease) {
  Box b;
  b.to_guiding();
  b.press(Button::stop);  // guiding -> stopping -> ready, device held at center
  b.finish_stop();
  ASSERT_EQ(b.out.state, BoxState::ready);
  b.press(Button::play);  // no program loaded
  EXPECT_EQ(b.out.state, BoxState::ready);
  b.in.program_loaded = true;
  b.press(Button::play);
  EXPECT_EQ(b.out.state, BoxState::playback);
  EXPECT_TRUE(b.out.motion_allowed);
  b.in.program_done = true;  // last point reached
  b.step();
  EXPECT_EQ(b.out.state, BoxState::stopping);
  b.in.program_done = false;
  b.finish_stop();
  EXPECT_EQ(b.out.state, BoxState::ready);
}

TEST(SafetyStates, PlayWithDeviceReleasedIsRefused) {
  Box b;
  b.in.program_loaded = true;
  b.to_ready();
  b.press(Button::play);
  EXPECT_EQ(b.out.state, BoxState::ready);
}

TEST(SafetyStates, PlayInGuidingStopsThenPlaysFromRest) {
  Box b;
  b.in.program_loaded = true;
  b.to_guiding();
  b.in.dq_ref_rad << 0.1, 0, 0, 0, 0, 0;
  b.press(Button::play);
  EXPECT_EQ(b.out.state, BoxState::stopping);
  b.finish_stop();
  EXPECT_EQ(b.out.state, BoxState::playback);
  b.in.enable = Enable::released;  // left like guiding
  b.step();
  EXPECT_EQ(b.out.state, BoxState::stopping);
  b.finish_stop();
  EXPECT_EQ(b.out.state, BoxState::ready);
}

TEST(SafetyStates, PlaybackLeftByPanicAndStop) {
  for (int variant = 0; variant < 2; ++variant) {
    Box b;
    b.in.program_loaded = true;
    b.to_guiding();
    b.press(Button::stop);
    b.finish_stop();
    b.press(Button::play);
    ASSERT_EQ(b.out.state, BoxState::playback);
    if (variant == 0) {
      b.in.enable = Enable::panic;
      b.step();
    } else {
      b.press(Button::stop);
    }
    EXPECT_EQ(b.out.state, BoxState::stopping) << variant;
  }
}

TEST(SafetyStates, BiasButtonOnlyInReadyWithDeviceReleased) {
  Box b;
  b.to_ready();
  b.in.enable = Enable::center;
  b.press(Button::bias);
  EXPECT_FALSE(b.out.take_bias);
  b.in.enable = Enable::released;
  b.step();
  b.press(Button::bias);
  EXPECT_TRUE(b.out.take_bias);
  EXPECT_EQ(b.out.state, BoxState::ready);
  int window = 1;
  for (int i = 0; i < 100; ++i) {
    b.in.enable = (i % 3) ? Enable::center : Enable::released;  // guiding refused meanwhile
    b.step();
    if (b.out.take_bias) ++window;
    ASSERT_EQ(b.out.state, BoxState::ready);
  }
  EXPECT_EQ(window, 50);
  b.in.enable = Enable::center;
  b.in.bias_done = true;
  b.step();
  b.in.bias_done = false;
  EXPECT_FALSE(b.out.biasing);
  b.steps(5);  // a center seen during the bias does not count
  EXPECT_EQ(b.out.state, BoxState::ready);
  // Never taken silently: in guiding the button does nothing.
  b.in.enable = Enable::released;
  b.step();
  b.in.enable = Enable::center;
  b.step();
  ASSERT_EQ(b.out.state, BoxState::guiding);
  b.press(Button::bias);
  EXPECT_FALSE(b.out.take_bias);
  EXPECT_EQ(b.out.state, BoxState::guiding);
}

// ---------------------------------------------------------------- faults

namespace {
struct FaultCase {
  Fault f;
  void (*set)(SafetyInputs&);
  void (*clear)(SafetyInputs&);
};
const FaultCase kCases[] = {
    {Fault::pendant_lost, [](SafetyInputs& i) { i.pendant_lost = true; i.enable = Enable::unknown; },
     [](SafetyInputs& i) { i.pendant_lost = false; i.enable = Enable::released; }},
    {Fault::pendant_invalid, [](SafetyInputs& i) { i.pendant_invalid = true; }, [](SafetyInputs& i) { i.pendant_invalid = false; }},
    {Fault::c4g_link, [](SafetyInputs& i) { i.c4g_link_ok = false; }, [](SafetyInputs& i) { i.c4g_link_ok = true; }},
    {Fault::c4g_drive_off, [](SafetyInputs& i) { i.c4g_drive_on = false; }, [](SafetyInputs& i) { i.c4g_drive_on = true; }},
    {Fault::c4g_following_error, [](SafetyInputs& i) { i.c4g_following_error = true; },
     [](SafetyInputs& i) { i.c4g_following_error = false; }},
    {Fault::sensor_range, [](SafetyInputs& i) { i.sensor_faults = fault_bit(Fault::sensor_range); },
     [](SafetyInputs& i) { i.sensor_faults = 0; }},
    {Fault::sensor_saturated, [](SafetyInputs& i) { i.sensor_faults = fault_bit(Fault::sensor_saturated); },
     [](SafetyInputs& i) { i.sensor_faults = 0; }},
    {Fault::sensor_stuck, [](SafetyInputs& i) { i.sensor_faults = fault_bit(Fault::sensor_stuck); },
     [](SafetyInputs& i) { i.sensor_faults = 0; }},
    {Fault::sensor_nan, [](SafetyInputs& i) { i.sensor_faults = fault_bit(Fault::sensor_nan); },
     [](SafetyInputs& i) { i.sensor_faults = 0; }},
    {Fault::sensor_read, [](SafetyInputs& i) { i.sensor_faults = fault_bit(Fault::sensor_read); },
     [](SafetyInputs& i) { i.sensor_faults = 0; }},
    {Fault::speed_limit, [](SafetyInputs& i) { i.max_point_speed_mps = 0.26; },
     [](SafetyInputs& i) { i.max_point_speed_mps = 0.0; }},
    {Fault::penetration, [](SafetyInputs& i) { i.max_penetration_m = 0.021; },
     [](SafetyInputs& i) { i.max_penetration_m = 0.0; }},
    {Fault::joint_limit, [](SafetyInputs& i) { i.joint_limit = true; }, [](SafetyInputs& i) { i.joint_limit = false; }},
    {Fault::ik, [](SafetyInputs& i) { i.ik_failed = true; }, [](SafetyInputs& i) { i.ik_failed = false; }},
    {Fault::overrun, [](SafetyInputs& i) { i.overrun_streak = 3; i.overrun_slot = 4; },
     [](SafetyInputs& i) { i.overrun_streak = 0; }},
    {Fault::non_finite, [](SafetyInputs& i) { i.non_finite = true; }, [](SafetyInputs& i) { i.non_finite = false; }},
    {Fault::contact, [](SafetyInputs& i) { i.contact = true; }, [](SafetyInputs& i) { i.contact = false; }},
    {Fault::c4g_invalid, [](SafetyInputs& i) { i.c4g_invalid = true; }, [](SafetyInputs& i) { i.c4g_invalid = false; }},
    {Fault::contact_lost, [](SafetyInputs& i) { i.contact_lost = true; }, [](SafetyInputs& i) { i.contact_lost = false; }},
    {Fault::sensor_drift, [](SafetyInputs& i) { i.sensor_faults = fault_bit(Fault::sensor_drift); },
     [](SafetyInputs& i) { i.sensor_faults = 0; }},
};
}  // namespace

TEST(SafetyFaults, EveryFaultStopsInTheSameCycleThenFaultThenReset) {
  // Every fault but `none`.
  ASSERT_EQ(sizeof(kCases) / sizeof(kCases[0]), static_cast<size_t>(kFaultCount - 1));
  for (const FaultCase& c : kCases) {
    SCOPED_TRACE(to_string(c.f));
    Box b;
    b.to_guiding();
    ASSERT_EQ(b.out.state, BoxState::guiding);
    b.in.dq_ref_rad << 0.2, -0.1, 0.1, 0.3, -0.2, 0.2;
    c.set(b.in);
    b.step();
    // reaction in the cycle of the detection
    EXPECT_EQ(b.out.state, BoxState::stopping);
    EXPECT_FALSE(b.out.motion_allowed);
    EXPECT_TRUE(b.out.stopping);
    EXPECT_EQ(b.out.faults_active, fault_bit(c.f));
    EXPECT_EQ(b.out.new_faults, fault_bit(c.f));
    EXPECT_EQ(b.out.fault, c.f);
    b.step();
    EXPECT_EQ(b.out.new_faults, 0u);  // one entry event per entry
    b.finish_stop();
    EXPECT_EQ(b.out.state, BoxState::fault);
    EXPECT_TRUE(b.out.hold);
    EXPECT_EQ(b.out.fault, c.f);
    // reset refused while the cause is there
    b.in.enable = Enable::released;
    b.press(Button::reset);
    EXPECT_EQ(b.out.state, BoxState::fault);
    c.clear(b.in);
    b.step();
    EXPECT_EQ(b.out.faults_active, 0u);
    EXPECT_EQ(b.out.fault, c.f);  // still latched
    // reset refused with the device at center
    b.in.enable = Enable::center;
    b.press(Button::reset);
    EXPECT_EQ(b.out.state, BoxState::fault);
    b.in.enable = Enable::released;
    b.press(Button::reset);
    EXPECT_EQ(b.out.state, BoxState::ready);
    EXPECT_TRUE(b.out.reset_accepted);
    EXPECT_EQ(b.out.faults_latched, 0u);
    EXPECT_EQ(b.out.fault, Fault::none);
  }
}

TEST(SafetyFaults, FaultInReadyShowsStoppingThenFault) {
  Box b;
  b.to_ready();
  b.in.joint_limit = true;
  b.step();
  EXPECT_EQ(b.out.state, BoxState::stopping);
  b.step();
  EXPECT_EQ(b.out.state, BoxState::fault);
}

TEST(SafetyFaults, DriveOffOnlyAfterFirstDriveOn) {
  Box b;
  b.in.c4g_drive_on = false;
  b.steps(10);
  EXPECT_EQ(b.out.faults_latched, 0u);
  b.in.c4g_drive_on = true;
  b.step();
  b.in.c4g_drive_on = false;  // during the bias window
  b.step();
  EXPECT_EQ(b.out.new_faults, fault_bit(Fault::c4g_drive_off));
  EXPECT_EQ(b.out.state, BoxState::stopping);
  b.step();
  EXPECT_EQ(b.out.state, BoxState::fault);
  // drive back on, reset: the interrupted bias is taken again
  b.in.c4g_drive_on = true;
  b.step();
  b.press(Button::reset);
  EXPECT_TRUE(b.out.reset_accepted);
  EXPECT_EQ(b.out.state, BoxState::drive_off);
  b.step();
  EXPECT_TRUE(b.out.take_bias);
}

TEST(SafetyFaults, LinkLossOnlyAfterLinkSeen) {
  Box b;
  b.in.c4g_link_ok = false;
  b.steps(10);
  EXPECT_EQ(b.out.faults_latched, 0u);
  EXPECT_EQ(b.out.state, BoxState::boot);
  b.in.c4g_link_ok = true;
  b.step();
  b.in.c4g_link_ok = false;
  b.step();
  EXPECT_EQ(b.out.new_faults, fault_bit(Fault::c4g_link));  // not also c4g_drive_off
}

TEST(SafetyFaults, SpeedAndPenetrationThresholdsAre102Percent) {
  Box b;
  b.to_ready();
  b.in.max_point_speed_mps = 0.2549;  // 1.02 x 0.25 = 0.255
  b.in.max_penetration_m = 0.02039;   // 1.02 x 0.02 = 0.0204
  b.step();
  EXPECT_EQ(b.out.faults_active, 0u);
  b.in.max_point_speed_mps = 0.2551;
  b.step();
  EXPECT_EQ(b.out.faults_active, fault_bit(Fault::speed_limit));
  EXPECT_EQ(b.out.detail[static_cast<int>(Fault::speed_limit)], 255);  // mm/s
  b.in.max_point_speed_mps = 0.0;
  b.in.max_penetration_m = 0.02041;
  b.step();
  EXPECT_EQ(b.out.faults_active, fault_bit(Fault::penetration));
  EXPECT_EQ(b.out.detail[static_cast<int>(Fault::penetration)], 2041);  // 0.01 mm
}

TEST(SafetyFaults, OverrunNeedsTheConfiguredStreak) {
  Box b;
  b.p.overrun_limit = 5;
  b.to_ready();
  b.in.overrun_streak = 4;
  b.step();
  EXPECT_EQ(b.out.faults_active, 0u);
  b.in.overrun_streak = 5;
  b.in.overrun_slot = 7;
  b.step();
  EXPECT_EQ(b.out.faults_active, fault_bit(Fault::overrun));
  EXPECT_EQ(b.out.detail[static_cast<int>(Fault::overrun)], 7);
}

TEST(SafetyFaults, NonFiniteInputsAreFaults) {
  Box b;
  b.to_guiding();
  b.in.max_point_speed_mps = std::nan("");
  b.step();
  EXPECT_EQ(b.out.faults_active, fault_bit(Fault::non_finite));
  EXPECT_TRUE(all_finite(b.out.q_cmd_rad));
  Box c;
  c.to_guiding();
  Joints q0 = c.in.q_ref_rad;
  c.in.q_ref_rad[2] = INFINITY;
  c.step();
  EXPECT_EQ(c.out.faults_active, fault_bit(Fault::non_finite));
  EXPECT_TRUE(all_finite(c.out.q_cmd_rad));  // falls back to the actual joints
  EXPECT_NEAR((c.out.q_cmd_rad - q0).norm(), 0.0, 1e-12);
}

TEST(SafetyFaults, FaultEntryAgainAfterClearingGivesANewEvent) {
  Box b;
  b.to_ready();
  int entries = 0;
  for (int k = 0; k < 3; ++k) {
    b.in.ik_failed = true;
    b.step();
    if (b.out.new_faults & fault_bit(Fault::ik)) ++entries;
    b.steps(3);
    b.in.ik_failed = false;
    b.steps(3);
  }
  EXPECT_EQ(entries, 3);
  EXPECT_EQ(b.out.state, BoxState::fault);
}

TEST(SafetyFaults, SecondFaultWhileStoppingKeepsTheRamp) {
  Box b;
  b.to_guiding();
  b.in.dq_ref_rad << 0.2, 0, 0, 0, 0, 0;
  b.in.enable = Enable::released;
  b.step();
  const double t_stop = b.st.ramp.duration_s();
  b.steps(10);
  const double before = b.st.ramp.elapsed_s();
  b.in.sensor_faults = fault_bit(Fault::sensor_stuck);
  b.step();
  EXPECT_EQ(b.out.state, BoxState::stopping);
  EXPECT_DOUBLE_EQ(b.st.ramp.duration_s(), t_stop);
  EXPECT_NEAR(b.st.ramp.elapsed_s(), before + kDt, 1e-12);
  b.finish_stop();
  EXPECT_EQ(b.out.state, BoxState::fault);
  EXPECT_EQ(b.out.fault, Fault::sensor_stuck);
}

TEST(SafetyFaults, HeldWithDriveOffFollowsActualJoints) {
  Box b;
  b.to_ready();
  b.in.c4g_drive_on = false;
  b.step();
  b.step();
  ASSERT_EQ(b.out.state, BoxState::fault);
  b.in.q_actual_rad[0] = 0.5;
  b.step();
  EXPECT_DOUBLE_EQ(b.out.q_cmd_rad[0], 0.5);
  EXPECT_DOUBLE_EQ(b.out.dq_cmd_rad.norm(), 0.0);
}

TEST(SafetyFaults, FirstFaultFollowsPriority) {
  Box b;
  b.to_ready();
  b.in.overrun_streak = 10;
  b.in.pendant_invalid = true;
  b.step();
  EXPECT_EQ(b.out.fault, Fault::pendant_invalid);
  EXPECT_EQ(b.out.new_faults, fault_bit(Fault::pendant_invalid) | fault_bit(Fault::overrun));
}

// ---------------------------------------------------------------- stopping

TEST(SafetyStopping, ReferencesContinuousAndAtRestWithin100ms) {
  Box b;
  b.to_guiding();
  Joints q0 = b.in.q_ref_rad;
  Joints v0;
  v0 << 1.0, -0.8, 1.2, 2.0, -2.5, 3.0;  // each <= a_max * 0.1 s
  b.in.dq_ref_rad = v0;
  b.in.enable = Enable::released;
  Joints q_prev = q0, v_prev = v0;
  double t = 0.0;
  bool at_rest = false;
  for (int k = 1; k <= 60; ++k) {
    b.step();
    t += kDt;
    if (b.out.state != BoxState::stopping) break;
    const Joints& q = b.out.q_cmd_rad;
    const Joints& v = b.out.dq_cmd_rad;
    for (int i = 0; i < 6; ++i) {
      // closed form: q0 + v0 (t - t^2 / 0.2), v0 (1 - t / 0.1)
      const double tt = std::fmin(t, 0.1);
      EXPECT_NEAR(q[i], q0[i] + v0[i] * (tt - tt * tt / 0.2), 1e-12);
      EXPECT_NEAR(v[i], v0[i] * (1.0 - tt / 0.1), 1e-9);
      // no step: the position moves by at most the previous speed x dt
      EXPECT_LE(std::fabs(q[i] - q_prev[i]), std::fabs(v_prev[i]) * kDt + 1e-12);
      // deceleration within the limit
      EXPECT_LE(std::fabs(v[i] - v_prev[i]) / kDt, b.p.max_joint_decel[i] + 1e-6);
    }
    if (!at_rest && v.norm() == 0.0) {
      at_rest = true;
      EXPECT_LE(t, 0.1 + 1e-9);
    }
    q_prev = q;
    v_prev = v;
  }
  EXPECT_TRUE(at_rest);
  EXPECT_EQ(b.out.state, BoxState::ready);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(b.out.q_cmd_rad[i], q0[i] + v0[i] * 0.05, 1e-12);
}

// ------------------------------------------------------------ last line and shutdown

namespace {
ReferenceLimits smart_six_limits() {
  ReferenceLimits l;
  l.q_min_rad << -170, -85, -170, -210, -130, -2700;
  l.q_max_rad << 170, 155, 0, 210, 130, 2700;
  l.dq_max_radps << 140, 160, 170, 450, 375, 550;
  l.q_min_rad *= kPi / 180;
  l.q_max_rad *= kPi / 180;
  l.dq_max_radps *= kPi / 180;
  return l;
}
}  // namespace

TEST(SafetyLastLine, CandidateOnlyWhileMovingAndNeverBadValues) {
  const ReferenceLimits lim = smart_six_limits();
  const Joints prev = (Joints() << 0, 0, -1.5, 0, 1.5, 0).finished();
  Joints cand = prev, dcand = Joints::Zero();
  cand[0] += 0.001;
  dcand[0] = 0.5;
  SafetyOutputs o;
  o.state = BoxState::guiding;
  o.motion_allowed = true;
  Joints q, dq;
  EXPECT_TRUE(select_references(o, cand, dcand, prev, lim, q, dq));
  EXPECT_EQ(q, cand);
  EXPECT_EQ(dq, dcand);
  // Held: the supervisor's command, not the candidate.
  o.state = BoxState::ready;
  o.motion_allowed = false;
  o.q_cmd_rad = prev;
  o.dq_cmd_rad.setZero();
  EXPECT_TRUE(select_references(o, cand, dcand, prev, lim, q, dq));
  EXPECT_EQ(q, prev);
  // Identify is a motion state too.
  o.state = BoxState::identify;
  o.motion_allowed = true;
  EXPECT_TRUE(select_references(o, cand, dcand, prev, lim, q, dq));
  EXPECT_EQ(q, cand);
  // NaN, a joint speed over its limit, a position beyond a limit: a hold at prev.
  o.state = BoxState::playback;
  for (int k = 0; k < 3; ++k) {
    Joints c2 = cand, d2 = dcand;
    if (k == 0) c2[3] = std::nan("");
    if (k == 1) d2[5] = lim.dq_max_radps[5] * 1.001;
    if (k == 2) c2[2] = 0.01;  // J3 above 0 deg
    EXPECT_FALSE(select_references(o, c2, d2, prev, lim, q, dq)) << k;
    EXPECT_EQ(q, prev) << k;
    EXPECT_EQ(dq, Joints::Zero()) << k;
  }
  // Already outside (a reference that entered the margin of a limit): moving on is accepted.
  Joints out = prev;
  out[2] = 0.02;
  Joints back = out;
  back[2] = 0.019;
  EXPECT_TRUE(select_references(o, back, Joints::Zero(), out, lim, q, dq));
  EXPECT_EQ(q, back);
}

TEST(SafetyShutdown, OneStopEdgeDeviceReleasedExitAfterTwoCyclesAtRest) {
  ShutdownSequence s;
  EXPECT_EQ(s.edges(false, 0), 0);
  EXPECT_EQ(s.enable(false, Enable::center), Enable::center);
  EXPECT_EQ(s.edges(true, button_bit(Button::record_point)),
            ButtonMask(button_bit(Button::record_point) | button_bit(Button::stop)));
  EXPECT_EQ(s.edges(true, 0), 0);  // once
  EXPECT_EQ(s.enable(true, Enable::center), Enable::released);
  EXPECT_FALSE(s.after_step(true, BoxState::stopping));
  EXPECT_FALSE(s.after_step(true, BoxState::ready));
  EXPECT_TRUE(s.after_step(true, BoxState::ready));
  EXPECT_TRUE(s.done());
  ShutdownSequence t;
  EXPECT_FALSE(t.after_step(true, BoxState::ready));  // no stop edge sent yet: nothing
  EXPECT_FALSE(t.after_step(true, BoxState::ready));
  EXPECT_FALSE(t.done());
}

// ---- the pendant awaited at boot (README "CAN")

TEST(SafetyPendantWait, BeforeTheFirstFrameTheBoxWaitsWithoutAFault) {
  Box b;
  b.in.enable = Enable::unknown;
  b.in.pendant_lost = true;  // the monitor's timeout ran out with no frame at all
  b.in.pendant_waiting = true;
  b.to_ready();  // link up, drive on, the bias taken: it would be ready
  b.steps(500);  // a whole second more
  EXPECT_EQ(b.out.state, BoxState::drive_off);
  EXPECT_TRUE(b.out.waiting_pendant);
  EXPECT_EQ(b.out.faults_active, 0u);
  EXPECT_EQ(b.out.faults_latched, 0u);
  EXPECT_EQ(b.out.fault, Fault::none);
  EXPECT_TRUE(b.out.hold);
  EXPECT_FALSE(b.out.motion_allowed);
  EXPECT_TRUE(b.st.bias_valid);  // the bias was taken meanwhile
  // Center alone (no valid frame yet would give unknown; say the device is
  // held at center when it first speaks): still no guiding without a release.
  b.in.pendant_waiting = false;
  b.in.pendant_lost = false;
  b.in.enable = Enable::center;
  b.step();
  EXPECT_EQ(b.out.state, BoxState::ready);
  EXPECT_FALSE(b.out.waiting_pendant);
  b.steps(5);
  EXPECT_EQ(b.out.state, BoxState::ready);
  b.in.enable = Enable::released;
  b.step();
  b.in.enable = Enable::center;
  b.step();
  EXPECT_EQ(b.out.state, BoxState::guiding);
}

TEST(SafetyPendantWait, APendantLostAfterItWasSeenIsAFault) {
  Box b;
  b.to_guiding();
  ASSERT_EQ(b.out.state, BoxState::guiding);
  b.in.pendant_lost = true;  // pendant_waiting stays false: it has been seen
  b.in.enable = Enable::unknown;
  b.step();
  EXPECT_EQ(b.out.faults_active, fault_bit(Fault::pendant_lost));
  EXPECT_EQ(b.out.new_faults, fault_bit(Fault::pendant_lost));
  EXPECT_EQ(b.out.state, BoxState::stopping);
  EXPECT_FALSE(b.out.waiting_pendant);
}

TEST(SafetyPendantWait, OtherFaultsStillActWhileWaiting) {
  Box b;
  b.in.pendant_waiting = true;
  b.in.pendant_lost = true;
  b.in.enable = Enable::unknown;
  b.to_ready();
  b.in.sensor_faults = fault_bit(Fault::sensor_nan);
  b.step();
  EXPECT_EQ(b.out.faults_active, fault_bit(Fault::sensor_nan));
  b.finish_stop();
  EXPECT_EQ(b.out.state, BoxState::fault);
  EXPECT_TRUE(b.out.waiting_pendant);
}

TEST(SafetyFaults, OverrunsAreNoFaultWhenThePolicySaysSo) {
  Box b;
  b.p.overrun_limit = 3;
  b.p.overrun_fault = false;  // exec.overrun_fault resolved to "counted only"
  b.to_guiding();
  b.in.overrun_streak = 1000;
  b.in.overrun_slot = 2;
  b.steps(10);
  EXPECT_EQ(b.out.faults_active, 0u);
  EXPECT_EQ(b.out.state, BoxState::guiding);
  b.p.overrun_fault = true;
  b.step();
  EXPECT_EQ(b.out.faults_active, fault_bit(Fault::overrun));
}

// ------------------------------------------------ drive-off, link loss, packet pacing

// The drives switch off while guiding at speed: the controller brakes the
// robot where it is, a few mrad behind the reference. The stop takes the
// measured joints at once, at rest (no ramp on a braked robot), and the
// fault state holds them (no snap when a ramp would have ended).
TEST(SafetyDriveOff, WhileGuidingTheReferenceTakesTheMeasuredJointsAtOnce) {
  Box b;
  b.to_guiding();
  ASSERT_EQ(b.out.state, BoxState::guiding);
  b.in.dq_ref_rad << 0.5, -0.3, 0.4, 0.8, -0.6, 1.0;
  b.in.q_ref_rad = b.in.q_actual_rad + b.in.dq_ref_rad * 0.03;  // 30 ms of servo lag
  const Joints braked = b.in.q_actual_rad;
  b.in.c4g_drive_on = false;
  b.step();
  EXPECT_EQ(b.out.new_faults, fault_bit(Fault::c4g_drive_off));
  EXPECT_EQ(b.out.state, BoxState::stopping);
  EXPECT_EQ(b.out.q_cmd_rad, braked);
  EXPECT_EQ(b.out.dq_cmd_rad, Joints::Zero());
  for (int k = 0; k < 100; ++k) {  // 0.2 s: the reference never leaves the measured joints
    b.step();
    EXPECT_EQ(b.out.q_cmd_rad, braked) << k;
    EXPECT_EQ(b.out.dq_cmd_rad, Joints::Zero()) << k;
  }
  EXPECT_EQ(b.out.state, BoxState::fault);
}

// A fault stop is ramping when the drives switch off: the ramp ends there, at
// the measured joints.
TEST(SafetyDriveOff, DuringAStopTheRampEndsAtTheMeasuredJoints) {
  Box b;
  b.to_guiding();
  b.in.dq_ref_rad << 0.5, 0, 0, 0, 0, 0;
  b.in.enable = Enable::released;
  b.steps(10);
  ASSERT_EQ(b.out.state, BoxState::stopping);
  ASSERT_GT(b.out.dq_cmd_rad[0], 0.0);
  b.in.q_actual_rad[0] = b.out.q_cmd_rad[0] - 0.01;
  b.in.c4g_drive_on = false;
  b.step();
  EXPECT_DOUBLE_EQ(b.out.q_cmd_rad[0], b.in.q_actual_rad[0]);
  EXPECT_EQ(b.out.dq_cmd_rad, Joints::Zero());
  b.steps(60);
  EXPECT_EQ(b.out.state, BoxState::fault);
  EXPECT_DOUBLE_EQ(b.out.q_cmd_rad[0], b.in.q_actual_rad[0]);
}

// The link is lost while guiding: nobody follows a ramp, the reference stays
// where the controller last had it, at rest.
TEST(SafetyLinkLoss, TheReferenceStaysWhereTheControllerLastHadIt) {
  Box b;
  b.to_guiding();
  b.in.dq_ref_rad << 0.5, -0.3, 0.4, 0.8, -0.6, 1.0;
  b.in.q_ref_rad = b.in.q_actual_rad + Joints::Constant(0.01);
  const Joints last = b.in.q_ref_rad;
  b.in.c4g_link_ok = false;
  b.step();
  EXPECT_EQ(b.out.new_faults, fault_bit(Fault::c4g_link));
  EXPECT_EQ(b.out.q_cmd_rad, last);
  EXPECT_EQ(b.out.dq_cmd_rad, Joints::Zero());
  b.step();
  EXPECT_EQ(b.out.state, BoxState::fault);
  EXPECT_EQ(b.out.q_cmd_rad, last);
}

// The stopping ramp advances one control cycle per C4G packet answered: a
// control cycle without one (the packet late or lost) repeats the reference,
// and the next packet's cycle moves one cycle from there (closed form
// q0 + v0 (t - t^2 / 2T), T = 0.1 s, t counting answered packets only).
TEST(SafetyStopping, TheRampAdvancesOnlyWithAPacketAnswered) {
  Box b;
  b.to_guiding();
  const Joints q0 = b.in.q_ref_rad;
  Joints v0;
  v0 << 1.0, -0.8, 1.2, 2.0, -2.5, 3.0;
  b.in.dq_ref_rad = v0;
  b.in.enable = Enable::released;
  int answered = 0;
  for (int k = 0; k < 30; ++k) {
    b.in.packet_answered = k % 3 != 1;  // every third cycle without a packet
    b.step();
    ASSERT_EQ(b.out.state, BoxState::stopping);
    answered += b.in.packet_answered ? 1 : 0;
    const double t = answered * kDt;
    for (int i = 0; i < 6; ++i) {
      EXPECT_NEAR(b.out.q_cmd_rad[i], q0[i] + v0[i] * (t - t * t / 0.2), 1e-12) << k;
      EXPECT_NEAR(b.out.dq_cmd_rad[i], v0[i] * (1.0 - t / 0.1), 1e-9) << k;
    }
  }
}
